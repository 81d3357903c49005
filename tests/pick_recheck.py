"""An independent dense re-check of a pick, for the tests: pinocchio + coal at 5 mm palm steps.

Written apart from planner.pick.verification (and without its helpers): the cubic Hermite
curve between two trajectory points is written out here again; the palm poses come from
the benchmark's auditor (one pinocchio model per arm built from its URDF, the setup's mount
and base) and must agree with the robot model's own forward kinematics; collisions are coal
calls on the robot model's collision geometry, made here pair by pair. Each segment is cut
until consecutive samples are at most 5 mm of palm travel apart. What is checked, at every
sample of every stage:

- joint positions within the limits (1e-9 rad) and speeds within the URDF velocity limits;
- no contact of the robot with itself: an arm against itself and against the fixed body, by
  the pairs of the setup's URDF and SRDF as pinocchio reads them
  (:class:`custom_robots.IndependentSelfCollision`, which shares nothing with the project's
  collision pairs), the palm disks at the problem's radius;
- no contact: every non-palm robot geometry against the box (where the box is: at rest, or
  carried with the first palm from the lift's start), each arm (palm disk at the problem's
  radius included) against the other, the arms and palms against the obstacles and the
  table, the palms against the box in the reach, the carried box against the obstacles and
  (its lowest corner) the table;
- approach, squeeze, retreat: both palms on the lines along their contact normals (1e-6 m)
  with their contact orientation (1e-6, as the largest difference of rotation-matrix
  entries);
- lift, hold, place: the second palm fixed relative to the carried box (1e-6) and the
  closure margin of the contacts (palms moved back by the squeeze) positive, from 2000 rim
  points of each palm in the other's cone (the ERRATA margin, written out again).
"""

from __future__ import annotations

import itertools
import math

import coal
import numpy as np
import pinocchio as pin
from custom_robots import IndependentSelfCollision

from planner.benchmarks.audit import Auditor

PALM_STEP_M = 0.005
RIM_POINTS = 2000


def _hermite(q0, v0, q1, v1, dt, u):
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    d00, d10, d01, d11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
    q = h00 * q0 + h10 * dt * v0 + h01 * q1 + h11 * dt * v1
    v = (d00 * q0 + d10 * dt * v0 + d01 * q1 + d11 * dt * v1) / dt
    return q, v


def _tf(T):
    return coal.Transform3s(T[:3, :3], T[:3, 3])


def _margin(T1, T2, a, mu):
    """Smallest ERRATA point margin of each rim in the other palm's cone (sampled)."""
    t = np.linspace(0.0, 2 * math.pi, RIM_POINTS, endpoint=False)
    out = math.inf
    for A, B in ((T1, T2), (T2, T1)):
        apex, axis = A[:3, 3] + (a / mu) * A[:3, 2], A[:3, 2]
        rim = B[:3, 3] + a * (np.cos(t)[:, None] * B[:3, 0] + np.sin(t)[:, None] * B[:3, 1])
        d = rim - apex
        dn = d @ axis
        perp = np.linalg.norm(d - dn[:, None] * axis, axis=1)
        out = min(out, float(np.min((mu * dn - perp) / math.sqrt(1 + mu * mu))))
    return out


class Recheck:
    """Re-checks saved or planned picks of one robot."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.auditor = Auditor(robot.setup)
        self.self_collision = IndependentSelfCollision(robot.setup.file)
        self.data = robot.model.createData()
        self.gdata = pin.GeometryData(robot.collision_model)
        palms = {p.frame for p in robot.palms.values()}
        arm_of = {j: arm for arm in robot.arms for j in robot.arm_chain[arm]}
        self.body = [(g, o.name, arm_of.get(int(o.parentJoint))) for g, o in
                     enumerate(robot.collision_model.geometryObjects) if o.name not in palms]

    def palm_poses(self, theta):
        targets = dict(zip(self.robot.joint_names, (float(x) for x in theta), strict=True))
        poses, failures = self.auditor.palm_poses(targets)
        assert not failures, failures
        return poses

    def samples(self, traj):
        """(q, v) at every trajectory point and between them, 5 mm of palm travel apart at most."""
        out = [(traj.positions[0], traj.velocities[0])]
        times = traj.times_ns / 1e9
        for i in range(len(traj) - 1):
            q0, v0, q1, v1 = traj.positions[i], traj.velocities[i], traj.positions[i + 1], traj.velocities[i + 1]
            dt = times[i + 1] - times[i]
            n = 1
            while True:
                u = np.linspace(0.0, 1.0, n + 1)
                pts = [_hermite(q0, v0, q1, v1, dt, x) for x in u]
                centres = [np.array([T[:3, 3] for T in self.palm_poses(q).values()]) for q, _ in pts]
                step = max(np.max(np.linalg.norm(b - a, axis=1)) for a, b in itertools.pairwise(centres))
                if step <= PALM_STEP_M:
                    break
                n *= 2
            out += pts[1:]
        return out

    def check(self, saved) -> list[str]:
        """Every violation found in a :class:`planner.pick.SavedPick`-like record (empty: none)."""
        robot, problem = self.robot, saved.problem
        problems = []
        contact = T_palm_box = None
        for stage, traj in saved.stages:
            name = str(stage)
            if name == "lift":
                start = self.palm_poses(traj.positions[0])
                T_palm_box = {arm: np.linalg.inv(start[arm]) @ problem.box.pose for arm in robot.arms}
            if name == "approach":
                contact = self.palm_poses(traj.positions[-1])
            carried = name in ("lift", "hold", "place")
            for q, v in self.samples(traj):
                poses = self.palm_poses(q)
                model_poses = robot.palm_poses(q)
                for arm in robot.arms:
                    if np.max(np.abs(poses[arm] - model_poses[arm])) > 1e-9:
                        problems.append(f"{name}: the model's palm pose differs from the URDF's")
                if np.any(q < robot.lower - 1e-9) or np.any(q > robot.upper + 1e-9):
                    problems.append(f"{name}: joint limits")
                if np.any(np.abs(v) > robot.velocity_limits * (1 + 1e-9)):
                    problems.append(f"{name}: velocity limits")
                box_pose = poses[robot.arms[0]] @ T_palm_box[robot.arms[0]] if carried else problem.box.pose
                problems += [f"{name}: {c}" for c in self._contacts(q, poses, problem, box_pose, name, carried)]
                targets = dict(zip(robot.joint_names, (float(x) for x in q), strict=True))
                problems += [f"{name}: {c}" for c in self.self_collision.collisions(targets, problem.palm_radius)]
                if name in ("approach", "squeeze", "retreat") and contact is not None:
                    for arm in robot.arms:
                        d = poses[arm][:3, 3] - contact[arm][:3, 3]
                        n = contact[arm][:3, 2]
                        if np.linalg.norm(d - (d @ n) * n) > 1e-6:
                            problems.append(f"{name}: {arm} palm off its line")
                        if np.max(np.abs(poses[arm][:3, :3] - contact[arm][:3, :3])) > 1e-6:
                            problems.append(f"{name}: {arm} palm turned")
                if carried:
                    second = robot.arms[1]
                    if np.max(np.abs(poses[second] @ T_palm_box[second] - box_pose)) > 1e-6:
                        problems.append(f"{name}: palm-to-box pose changed")
                    back = [poses[a].copy() for a in robot.arms]
                    for T in back:
                        T[:3, 3] -= saved.parameters.squeeze_m * T[:3, 2]
                    if _margin(*back, problem.palm_radius, problem.mu) <= 1e-6:
                        problems.append(f"{name}: closure margin not positive")
        return sorted(set(problems))

    def _contacts(self, q, poses, problem, box_pose, stage, carried):
        robot = self.robot
        pin.updateGeometryPlacements(robot.model, self.data, robot.collision_model, self.gdata,
                                     robot.configuration(q))
        req = coal.CollisionRequest()

        def hit(g1, T1, g2, T2):
            return coal.collide(g1, _tf(T1), g2, _tf(T2), req, coal.CollisionResult()) > 0

        objects = robot.collision_model.geometryObjects
        box = coal.Box(*problem.box.size)
        parts = {arm: [] for arm in robot.arms}
        out = []
        for g, name, arm in self.body:
            T = self.gdata.oMg[g].homogeneous
            if hit(objects[g].geometry, T, box, box_pose):
                out.append(f"{name}/box")
            if arm is not None:
                parts[arm].append((name, objects[g].geometry, T))
        for arm in robot.arms:
            offset = np.eye(4)
            offset[2, 3] = -0.5 * robot.palms[arm].thickness_m
            disk = coal.Cylinder(problem.palm_radius, robot.palms[arm].thickness_m)
            parts[arm].append((f"{arm} palm", disk, poses[arm] @ offset))
            if stage == "reach" and hit(disk, poses[arm] @ offset, box, box_pose):
                out.append(f"{arm} palm/box")
        first, second = robot.arms
        out += [f"{a}/{b}" for a, g1, T1 in parts[first] for b, g2, T2 in parts[second] if hit(g1, T1, g2, T2)]
        env = [(f"obstacle {i}", coal.Box(*b.size), b.pose) for i, b in enumerate(problem.obstacles.boxes)]
        h = problem.obstacles.table_height_m
        if h is not None:
            env.append(("table", coal.Halfspace(np.array([0.0, 0.0, 1.0]), h), np.eye(4)))
        for label, shape, T in env:
            out += [f"{n}/{label}" for arm in robot.arms for n, g, Tg in parts[arm] if hit(g, Tg, shape, T)]
            if carried and label != "table" and hit(box, box_pose, shape, T):
                out.append(f"box/{label}")
        if carried and h is not None:
            lowest = box_pose[2, 3] - np.abs(box_pose[2, :3]) @ (0.5 * np.asarray(problem.box.size))
            if lowest < h - 1e-6:
                out.append("box/table")
        return out
