"""Collisions along a pick: every posture checked, and the motion between two checks proven clear.

This is the one place the pick uses the project's collision checking.

**At a posture** (:meth:`PickCollisions.contacts`): :meth:`planner.collision.CollisionChecker.check`
(the robot's real collision geometry against the box, between the arms, against the table
and the obstacles; with the box where the stage has it), plus what a pick adds: in the
reach the palm disks against the box (which the grasp check exempts: there they touch it),
and while the box is carried, the box against the table and the obstacle boxes.

**Between two checked postures** (:meth:`PickCollisions.certify`), a proof rather than a
hope. Over a stretch of the trajectory, joint ``j`` travels at most ``L_j`` (the exact
largest speed of the cubic segment times its duration). A point rigidly attached after
joint ``j`` of a chain lies at most ``R_j`` from that joint's origin in every posture
(``R_j`` = the lengths of the joint placements from ``j`` to the part's joint plus the
part's radius about that joint's origin), so it moves at most ``sum_j L_j R_j`` (``L_j`` for
a prismatic joint): the *step bound* ``delta`` of the part. Distance is 1-Lipschitz in the
motion of either body, so if two parts are ``d_a`` and ``d_b`` apart at the stretch's two
ends and ``d_a + d_b > delta_1 + delta_2``, they are apart all along it
(``d(t) >= (d_a + d_b - delta_1 - delta_2) / 2 > 0``). For the carried box and a part of
arm ``k``, the bound is that of their relative motion: the box moves rigidly with palm
``k`` up to a drift ``e`` (what the verification allows of the palms relative to the box), so
only the joints between the part and the palm count, plus a slack of ``4 e`` for the pair (the
distance can change by ``2 e`` in each half of the stretch). Distances are lower-bounded
first by bounding spheres (vectorised), and only pairs that those do not clear go to coal's
exact distance; a stretch that is still not proven is split in two, up to :data:`MAX_SPLITS`
times.

The pairs are those of the posture check (the robot against the box, arm against arm, an
arm against itself and against the fixed body as the robot's SRDF pairs say, arms and palms
against the obstacles and the table) and the pick's own; a box resting on
the table (the lift's start, the place's end) is checked by its height instead: its
lowest corner never below the table.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from ..box import Box
from ..candidates import TABLE_TOLERANCE_M
from ..collision import CollisionChecker
from ..spheres import cover_geometry

if TYPE_CHECKING:
    from ..problem import GraspProblem
    from ..robot_model import RobotModel

MAX_SPLITS = 8
"""How many times a stretch between two checks may be halved before it counts as unproven."""
RESTING_M = TABLE_TOLERANCE_M
"""A box whose lowest corner is within this of the table [m] rests on it (checked by height): the grasp
planner's table tolerance, so that both agree on a box resting on the table."""
DRIFT_M = 1e-6
"""Default largest drift of the carried box relative to a palm [m] (:meth:`PickCollisions.scene`: the
verification passes its own tolerances)."""


def _tf(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(T[:3, :3], T[:3, 3])


@dataclass(frozen=True)
class Carried:
    """The box as the palms carry it: rigidly attached to both palm frames.

    Attributes:
        T_palm_box: Per arm, the box pose in that palm's frame (constant while carried).
        resting_on_table: The box touches the table at some instant of the stage.
    """

    T_palm_box: dict[str, np.ndarray]
    resting_on_table: bool


@dataclass(frozen=True)
class _Part:
    """A rigid body of a stage's scene: its shape, where it hangs, how far it can move.

    ``frame`` says where it is at a posture: ``("geometry", gid, None)`` (a collision
    geometry), ``("palm", arm, offset)``, ``("carried", arm, T_palm_box)`` or
    ``("fixed", None, T_world)``; ``lever`` (nv,): its motion over a stretch is at most
    ``lever @ travel`` [m].
    """

    name: str
    kind: str                      # "body", "palm", "box" or "environment"
    shape: coal.CollisionGeometry
    frame: tuple
    arm: str | None
    lever: np.ndarray
    centre: np.ndarray             # bounding sphere centre in the part's own frame
    radius: float
    cover: tuple[np.ndarray, np.ndarray] | None = None  # spheres holding it: centres (k, 3) in its frame, radii


@dataclass(frozen=True)
class StageScene:
    """What a stage's stretches are proven against (built once per stage, :meth:`PickCollisions.scene`).

    Attributes:
        parts: Every part.
        first, second: (P,) the part indices of each pair kept apart.
        bounds: (P, nv) the pairs' combined step-bound coefficients (``bounds @ travel`` [m]).
        slack: (P,) what a pair's distance may change besides the step bound [m] (the carried
            box's drift relative to the palms; 0 elsewhere).
        table: (P,) the pair's second part is the table plane.
        radii: (parts,) the parts' bounding-sphere radii [m].
    """

    parts: tuple[_Part, ...]
    first: np.ndarray
    second: np.ndarray
    bounds: np.ndarray
    slack: np.ndarray
    table: np.ndarray
    radii: np.ndarray


@dataclass(frozen=True)
class Snapshot:
    """The scene at one posture: every part's pose and bounding-sphere centre."""

    poses: tuple[np.ndarray, ...]
    centres: np.ndarray


class PickCollisions:
    """Collision queries of a pick for one robot (build once).

    Args:
        robot: The robot model.
        checker: Its collision checker (a grasp planner's, :attr:`GraspPlanner.collisions`; built when None).
    """

    def __init__(self, robot: RobotModel, checker: CollisionChecker | None = None) -> None:
        self.robot = robot
        self.checker = checker if checker is not None else CollisionChecker(robot)
        model, geom = robot.model, robot.collision_model
        self._data, self._gdata = model.createData(), pin.GeometryData(geom)
        palm_names = {p.frame for p in robot.palms.values()}
        joint_arm = {j: arm for arm in robot.arms for j in robot.arm_chain[arm]}
        self._body = []
        for gid, obj in enumerate(geom.geometryObjects):
            if obj.name in palm_names:
                continue
            obj.geometry.computeLocalAABB()
            centre = np.asarray(obj.geometry.aabb_center, dtype=float).copy()
            joint, arm = int(obj.parentJoint), joint_arm.get(int(obj.parentJoint))
            rho = float(np.linalg.norm(obj.placement.act(centre)) + obj.geometry.aabb_radius)
            lever = self._lever(joint, rho) if arm is not None else np.zeros(robot.nv)
            spheres = cover_geometry(obj.geometry)  # spheres holding it, in its own frame
            cover = (np.array([c for c, _ in spheres]), np.array([r for _, r in spheres]))
            self._body.append((_Part(obj.name, "body", obj.geometry, ("geometry", gid, None), arm, lever, centre,
                                     float(obj.geometry.aabb_radius), cover), joint))

    # ----------------------------------------------------------------------------------
    # Postures

    def contacts(self, theta: np.ndarray, problem: GraspProblem, *, box_pose: np.ndarray | None = None,
                 palms_vs_box: bool = False, palm_poses: dict[str, np.ndarray] | None = None) -> tuple[str, ...]:
        """What touches what at ``theta`` ("" pairs as ``"a/b"``); empty when the posture is clear.

        Args:
            theta: Joint vector.
            problem: The problem (box, palm radius, table, obstacles).
            box_pose: Where the box is (default: the problem's pose); a carried box is also
                checked against the table and the obstacle boxes.
            palms_vs_box: Also check the palm disks against the box (the reach).
            palm_poses: The palms' poses at ``theta``, if known.
        """
        problem = problem.for_robot(self.robot)  # no-op for a planner's problem: its palm radius is resolved
        robot = self.robot
        scene = problem if box_pose is None else dataclasses.replace(problem, box=Box(problem.box.size, box_pose))
        poses = robot.palm_poses(theta) if palm_poses is None else palm_poses
        report = self.checker.check(theta, scene, poses)
        out = [f"{name}/box" for name in report.box_contacts]
        # every checked pair of the robot's own: arm against arm, against itself, against the fixed body
        out += [f"{c.pair.first}/{c.pair.second}" for c in report.robot_contacts]
        out += [f"{a}/{b}" for a, b in report.obstacle_contacts]
        box = scene.box
        request = coal.CollisionRequest()
        if palms_vs_box:
            for arm in robot.arms:
                shape, T = self._palm(arm, poses[arm], problem.palm_radius)
                if coal.collide(shape, _tf(T), coal.Box(*box.size), _tf(box.pose), request, coal.CollisionResult()):
                    out.append(f"{robot.palms[arm].frame}/box")
        if box_pose is not None:
            for i, ob in enumerate(problem.obstacles.boxes):
                if coal.collide(coal.Box(*box.size), _tf(box.pose), coal.Box(*ob.size), _tf(ob.pose), request,
                                coal.CollisionResult()):
                    out.append(f"box/obstacle {i}")
            table = problem.obstacles.table_height_m
            if table is not None and box.lowest_z < table - DRIFT_M:
                out.append("box/table")
        return tuple(out)

    def _palm(self, arm: str, T_world_palm: np.ndarray, radius: float) -> tuple[coal.CollisionGeometry, np.ndarray]:
        """The palm disk at the problem's radius: contact face on the palm frame's z = 0, body behind it."""
        thickness = self.robot.palms[arm].thickness_m
        offset = np.eye(4)
        offset[2, 3] = -0.5 * thickness
        return coal.Cylinder(radius, thickness), T_world_palm @ offset


    # ----------------------------------------------------------------------------------
    # Between postures

    def scene(self, problem: GraspProblem, *, carried: Carried | None = None,
              palms_vs_box: bool = False, drift_m: float = DRIFT_M) -> StageScene:
        """The parts and pairs of a stage (see the module docstring).

        Args:
            problem: The problem (the box where the problem has it, unless carried).
            carried: The carried box, if any (its pose follows the palms).
            palms_vs_box: The reach: the palm disks against the box too.
            drift_m: How far the carried box may drift relative to the palms [m].
        """
        problem = problem.for_robot(self.robot)  # no-op for a planner's problem: its palm radius is resolved
        robot, model = self.robot, self.robot.model
        parts = [part for part, _ in self._body]
        joints = {k: joint for k, (_, joint) in enumerate(self._body)}
        relative = {}
        for arm in robot.arms:
            palm = robot.palms[arm]
            thickness = palm.thickness_m
            offset = np.eye(4)
            offset[2, 3] = -0.5 * thickness
            radius = float(np.hypot(problem.palm_radius, 0.5 * thickness))
            # the palm frame is rigid in its joint's frame: its distance from that joint's origin is fixed
            M = model.frames[palm.frame_id].placement.homogeneous @ offset
            a = problem.palm_radius  # seven spheres hold the disk (centre, six at a sqrt(3)/2: the thinnest cover)
            ring = np.array([[0.0, 0.0, 0.0]] + [[0.5 * np.sqrt(3) * a * np.cos(k * np.pi / 3),
                                                  0.5 * np.sqrt(3) * a * np.sin(k * np.pi / 3), 0.0] for k in range(6)])
            parts.append(_Part(palm.frame, "palm", coal.Cylinder(a, thickness), ("palm", arm, offset), arm,
                               self._lever(palm.joint_id, float(np.linalg.norm(M[:3, 3])) + radius), np.zeros(3),
                               radius, (ring, np.full(7, float(np.hypot(0.5 * a, 0.5 * thickness))))))
        box, half = problem.box, float(np.linalg.norm(problem.box.half_size))
        if carried is None:
            parts.append(_Part("box", "box", coal.Box(*box.size), ("fixed", None, box.pose), None,
                               np.zeros(robot.nv), np.zeros(3), half))
        else:
            def box_lever(arm: str, only: set[int] | None = None) -> np.ndarray:
                palm = robot.palms[arm]
                M = model.frames[palm.frame_id].placement.homogeneous @ carried.T_palm_box[arm]
                return self._lever(palm.joint_id, float(np.linalg.norm(M[:3, 3])) + half, only)

            first = robot.arms[0]
            for k, part in enumerate(parts):  # an arm part moves against the box by the joints after it only
                if part.kind == "body" and part.arm is not None:
                    distal = set(self._chain(robot.palms[part.arm].joint_id)) - set(self._chain(joints[k]))
                    relative[k] = box_lever(part.arm, distal)
            parts.append(_Part("box", "box", coal.Box(*box.size), ("carried", first, carried.T_palm_box[first]), first,
                               box_lever(first), np.zeros(3), half))
        for i, ob in enumerate(problem.obstacles.boxes):
            parts.append(_Part(f"obstacle {i}", "environment", coal.Box(*ob.size), ("fixed", None, ob.pose), None,
                               np.zeros(robot.nv), np.zeros(3), float(np.linalg.norm(ob.half_size))))
        if problem.obstacles.table_height_m is not None:
            h = problem.obstacles.table_height_m
            parts.append(_Part("table", "environment", coal.Halfspace(np.array([0.0, 0.0, 1.0]), h),
                               ("fixed", None, np.eye(4)), None, np.zeros(robot.nv), np.array([0.0, 0.0, h]), 0.0))
        # Two parts that do not move against each other keep their distance: the posture checks see it.
        pairs = [(i, j, b) for i, j, b in self._pairs(parts, relative, carried, palms_vs_box) if np.any(b > 0.0)]
        first = np.array([i for i, _, _ in pairs], dtype=int)
        second = np.array([j for _, j, _ in pairs], dtype=int)
        bounds = np.array([b for _, _, b in pairs]).reshape(len(pairs), robot.nv)
        box = {part.name: k for k, part in enumerate(parts)}["box"]  # as _pairs finds it
        slack = np.array([4.0 * drift_m if j == box and i in relative else 0.0 for i, j, _ in pairs])
        table = np.array([parts[j].name == "table" for j in second], dtype=bool)
        return StageScene(tuple(parts), first, second, bounds, slack, table, np.array([p.radius for p in parts]))

    def snapshot(self, scene: StageScene, theta: np.ndarray) -> Snapshot:
        """Every part of ``scene`` at ``theta`` (one per checked posture)."""
        robot, model = self.robot, self.robot.model
        pin.updateGeometryPlacements(model, self._data, robot.collision_model, self._gdata, configuration(robot, theta))
        pin.updateFramePlacements(model, self._data)
        oMf = self._data.oMf
        palms = {arm: oMf[robot.palms[arm].frame_id].homogeneous for arm in robot.arms}
        poses = []
        for part in scene.parts:
            kind, key, M = part.frame
            if kind == "geometry":
                poses.append(self._gdata.oMg[key].homogeneous)
            elif kind in ("palm", "carried"):
                poses.append(palms[key] @ M)
            else:
                poses.append(M)
        centres = np.array([T[:3, :3] @ p.centre + T[:3, 3] for T, p in zip(poses, scene.parts, strict=True)])
        return Snapshot(tuple(poses), centres)

    def certify(self, scene: StageScene, a: Snapshot, b: Snapshot, travel: np.ndarray) -> tuple[bool, str]:
        """Whether the motion between two checked postures is proven clear (see the module docstring).

        Args:
            scene: The stage's scene.
            a, b: :meth:`snapshot` of the postures at the stretch's ends.
            travel: (nv,) ``L_j``: how far each joint can travel over the stretch [rad] / [m].

        Returns:
            ``(proven, detail)``; the detail names the closest unproven pair.
        """
        bound = scene.bounds @ travel + scene.slack
        radii, i, j = scene.radii, scene.first, scene.second

        def gaps(snap: Snapshot) -> np.ndarray:
            sphere = np.linalg.norm(snap.centres[i] - snap.centres[j], axis=1) - radii[i] - radii[j]
            plane = snap.centres[i, 2] - radii[i] - snap.centres[j, 2]
            return np.where(scene.table, plane, sphere)

        open_pairs = np.flatnonzero(gaps(a) + gaps(b) <= bound)
        worst = None
        for k in open_pairs:
            p, q = scene.parts[i[k]], scene.parts[j[k]]
            if p.cover is not None and sum(_cover_gap(p, s.poses[i[k]], q, s.poses[j[k]]) for s in (a, b)) > bound[k]:
                continue  # the covering spheres prove it (much cheaper than coal's distance to a mesh)
            d = sum(_distance(p.shape, s.poses[i[k]], q.shape, s.poses[j[k]]) for s in (a, b))
            if d <= bound[k] and (worst is None or d - bound[k] < worst[0]):
                worst = (d - bound[k], f"{p.name}/{q.name}: {1000 * d / 2:.1f} mm apart on average, step "
                                       f"bound {1000 * bound[k]:.1f} mm")
        return worst is None, "" if worst is None else worst[1]

    def _pairs(self, parts: list[_Part], relative: dict[int, np.ndarray], carried: Carried | None,
               palms_vs_box: bool) -> list[tuple[int, int, np.ndarray]]:
        """``(i, j, coefficients)``: the part pairs to keep apart and their combined step bound's coefficients."""
        robot = self.robot
        index = {p.name: k for k, p in enumerate(parts)}
        box = index["box"]
        palms = {arm: index[robot.palms[arm].frame] for arm in robot.arms}
        env = [k for k, p in enumerate(parts) if p.kind == "environment"]
        body = [k for k, p in enumerate(parts) if p.kind == "body"]
        arms = {arm: [k for k in body if parts[k].arm == arm] + [palms[arm]] for arm in robot.arms}
        lever = [p.lever for p in parts]
        pairs = []
        for k in body:  # the robot against the box: by their relative motion when the box is carried
            pairs.append((k, box, relative[k] if k in relative else lever[k] + lever[box]))
        if palms_vs_box:
            pairs += [(palms[arm], box, lever[palms[arm]] + lever[box]) for arm in robot.arms]
        first, second = robot.arms
        pairs += [(i, j, lever[i] + lever[j]) for i in arms[first] for j in arms[second]]
        # The robot's own pairs that the posture check checks (its SRDF's, planner.collision_pairs): an arm
        # against itself and against the fixed body; arm against arm is all in the line above.
        # Their distance changes only by the joints that move one of them against the other: a joint on both
        # chains turns both rigidly (distance is invariant), so its coefficients drop out.
        across = {frozenset((i, j)) for i in arms[first] for j in arms[second]}
        joint_of = {part.name: joint for part, joint in self._body}
        joint_of.update({robot.palms[arm].frame: robot.palms[arm].joint_id for arm in robot.arms})
        for pair in robot.collision_pairs.checked:
            i, j = index.get(pair.first), index.get(pair.second)
            if i is None or j is None or frozenset((i, j)) in across:
                continue
            common = set(self._chain(joint_of[pair.first])) & set(self._chain(joint_of[pair.second]))
            coefficients = lever[i] + lever[j]
            coefficients[[model_v for joint in common for model_v in self._dofs(joint)]] = 0.0
            pairs.append((i, j, coefficients))
        for e in env:
            pairs += [(k, e, lever[k]) for k in arms[first] + arms[second]]
            resting = parts[e].name == "table" and carried is not None and carried.resting_on_table
            if carried is not None and not resting:  # a resting box is checked by its height
                pairs.append((box, e, lever[box]))
        return pairs

    def _dofs(self, joint: int) -> list[int]:
        """The joint vector's entries of a pinocchio joint."""
        j = self.robot.model.joints[joint]
        return list(range(j.idx_v, j.idx_v + j.nv))

    def _chain(self, joint: int) -> list[int]:
        """The joints from the base to ``joint`` (inclusive), base first."""
        out = []
        model = self.robot.model
        while joint > 0:
            out.append(joint)
            joint = int(model.parents[joint])
        return out[::-1]

    def _lever(self, joint: int, rho: float, only: set[int] | None = None) -> np.ndarray:
        """(nv,) the step bound's coefficients of a part within ``rho`` [m] of the origin of ``joint``:
        its motion is at most ``lever @ travel`` (only the joints in ``only`` moving, if given)."""
        model = self.robot.model
        lever = np.zeros(model.nv)
        reach = rho
        for j in reversed(self._chain(joint)):  # from the part's joint back to the base, the lever growing
            if only is None or j in only:
                prismatic = model.joints[j].shortname().startswith("JointModelP")
                lever[model.joints[j].idx_v] = 1.0 if prismatic else reach
            reach += float(np.linalg.norm(model.jointPlacements[j].translation))
        return lever

def configuration(robot: RobotModel, theta: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of ``theta``: ``theta`` itself when no joint is continuous (the common
    case, and a hot path here), else :meth:`planner.robot_model.RobotModel.configuration`."""
    if robot.model.nq == robot.model.nv:
        return np.asarray(theta, dtype=float)
    return robot.configuration(theta)


def palm_poses(robot: RobotModel, data: pin.Data, theta: np.ndarray) -> dict[str, np.ndarray]:
    """The palms' world poses at ``theta`` by pinocchio's forward kinematics (into ``data``)."""
    pin.framesForwardKinematics(robot.model, data, configuration(robot, theta))
    return {arm: data.oMf[robot.palms[arm].frame_id].homogeneous for arm in robot.arms}


def _cover_gap(p: _Part, Tp: np.ndarray, q: _Part, Tq: np.ndarray) -> float:
    """A lower bound [m] of the distance from ``p`` (by its covering spheres) to ``q`` (by its covering
    spheres, its box shape or its plane); -inf when ``q`` is none of those."""
    centres, radii = p.cover
    world = centres @ Tp[:3, :3].T + Tp[:3, 3]
    if q.cover is not None:
        other = q.cover[0] @ Tq[:3, :3].T + Tq[:3, 3]
        gaps = np.linalg.norm(world[:, None, :] - other[None, :, :], axis=2) - radii[:, None] - q.cover[1][None, :]
        return float(gaps.min())
    if isinstance(q.shape, coal.Halfspace):
        return float(np.min(world[:, 2] - radii) - q.centre[2])
    if isinstance(q.shape, coal.Box):
        local = (world - Tq[:3, 3]) @ Tq[:3, :3]
        outside = np.linalg.norm(np.maximum(np.abs(local) - np.asarray(q.shape.halfSide), 0.0), axis=1)
        return float(np.min(outside - radii))
    return -np.inf


def _distance(g1: coal.CollisionGeometry, T1: np.ndarray, g2: coal.CollisionGeometry, T2: np.ndarray) -> float:
    """coal's distance [m] between two shapes (<= 0 when they touch)."""
    return float(coal.distance(g1, _tf(T1), g2, _tf(T2), coal.DistanceRequest(), coal.DistanceResult()))
