"""Robots nobody here tuned for, as a new user writes them: setup files, random boxes, an independent checker.

``tests/robots/talos.toml`` (PAL Talos's two arms, its SRDF) and ``tests/robots/dual_kinova.toml``
(two Kinova Jaco 2 arms, no SRDF) are written from the README's "Add a robot" section.

:func:`boxes_in_front` draws boxes in front of a robot's palms from a fixed seed, and
:class:`IndependentSelfCollision` checks a plan's joint targets for self-collision without
the project's robot model or collision checker: pinocchio's own model, geometry and SRDF
reader on the URDF (``buildModelFromUrdf``, ``buildGeomFromUrdf``, ``addAllCollisionPairs``,
``removeCollisionPairs``) and ``computeCollisions`` on the full, unreduced model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from planner.box import Box
from planner.problem import GraspProblem
from planner.robot_setup import RobotSetup, example_robot_data_dir, load_setup
from planner.transforms import pose_from_xyz_rpy

ROBOTS = Path(__file__).parent / "robots"
TALOS = ROBOTS / "talos.toml"
DUAL_KINOVA = ROBOTS / "dual_kinova.toml"


def boxes_in_front(robot: str | Path, n: int, seed: int, centre: tuple[float, float, float],
                   half_m: tuple[float, float, float] = (0.08, 0.08, 0.08)) -> list[GraspProblem]:
    """``n`` boxes around ``centre`` [m] (the palms' midpoint at rest): sizes 0.16-0.40 m per
    axis, yaw +-0.5 rad, roll and pitch +-0.15 rad, mu in {0.5, 0.8}, palm radius 4 or 5 cm."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        size = tuple(float(round(v, 3)) for v in rng.uniform(0.16, 0.40, size=3))
        xyz = [float(round(c + d, 3)) for c, d in zip(centre, rng.uniform(-1, 1, size=3) * half_m, strict=True)]
        rpy = [float(round(v, 3)) for v in (*rng.uniform(-0.15, 0.15, size=2), rng.uniform(-0.5, 0.5))]
        out.append(GraspProblem(box=Box(size, pose_from_xyz_rpy(xyz, rpy)), mu=float(rng.choice([0.5, 0.8])),
                                palm_radius=float(rng.choice([0.04, 0.05])), robot=str(robot),
                                name=f"{Path(robot).stem}-{i:03d}"))
    return out


@dataclass
class _Copy:
    """One URDF copy of the setup, as pinocchio parses it, with the pairs to check."""

    arms: tuple
    prefix: str
    T_world_root: np.ndarray
    model: pin.Model
    geom: pin.GeometryModel
    palms: frozenset[int]
    moving: list[bool]
    data: pin.Data = None
    gdata: pin.GeometryData = None

    def name(self, g: int) -> str:
        """Geometry ``g`` as the planner names it (prefixed; the palm disks are not)."""
        name = self.geom.geometryObjects[g].name
        return name if g in self.palms else self.prefix + name

    def world(self, g: int) -> coal.Transform3s:
        """Where geometry ``g`` is, in the setup's world frame, at the last posture placed."""
        T = pin.SE3(self.T_world_root) * self.gdata.oMg[g]
        return coal.Transform3s(T.rotation, T.translation)


class IndependentSelfCollision:
    """Self-collision of joint targets, from the setup's URDF and SRDF with pinocchio alone.

    The model is the URDF's (every joint, nothing reduced), placed at the setup's base; the
    locked joints take their setup values and the arm joints the plan's targets. The
    collision pairs are pinocchio's: ``addAllCollisionPairs`` then ``removeCollisionPairs``
    with the SRDF, less the geometry of the links the palms replace, pairs of geometry on one
    joint, and pairs between two geometries that no arm joint moves. Where no SRDF speaks
    (a copy without one, the palm disks, two copies against each other) the issue's rule:
    adjacent links (one joint apart) and pairs touching at the setup's rest posture are
    not checked. The palm disks are cylinders (the setup's radius, or a problem's, and the
    setup's thickness) on their parent links; which pairs a palm has is decided at the
    setup's. Two copies of one URDF each get their own model.
    """

    def __init__(self, setup_file: str | Path) -> None:
        self.setup: RobotSetup = load_setup(setup_file)
        copies = [self.setup.arms] if self.setup.shared_urdf else [(arm,) for arm in self.setup.arms]
        self.copies = [self._copy(tuple(arms)) for arms in copies]
        self.cross_pairs = self._cross_pairs() if len(self.copies) == 2 else []

    def rest_targets(self) -> dict[str, float]:
        """The rest posture, as joint targets."""
        return {arm.prefix + j: v for arm in self.setup.arms for j, v in zip(arm.joints, arm.rest, strict=True)}

    def _copy(self, arms: tuple) -> _Copy:
        first = arms[0]
        srdf = None if first.srdf is None else first.srdf.file
        urdf = str(first.urdf.file)
        model = pin.buildModelFromUrdf(urdf)
        share = example_robot_data_dir().parent.parent
        geom = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[str(share)])
        replaced = {link for arm in arms for link in arm.palm.replaces}
        for name in [o.name for o in geom.geometryObjects if model.frames[o.parentFrame].name in replaced]:
            geom.removeGeometryObject(name)
        geom.addAllCollisionPairs()
        if srdf is not None:
            pin.removeCollisionPairs(model, geom, str(srdf))
        # The palm disks after the SRDF: it knows nothing of them (pinocchio would give them their
        # parent link's pairs).
        palms = set()
        for arm in arms:
            fid = model.getFrameId(arm.palm.parent)
            frame = model.frames[fid]
            t = arm.palm.thickness_m
            behind = pin.SE3(np.eye(3), np.array([0.0, 0.0, -t / 2]))
            obj = pin.GeometryObject(f"{arm.name}_palm", frame.parentJoint, fid,
                                     frame.placement * pin.SE3(arm.palm.T_parent_palm) * behind,
                                     coal.Cylinder(arm.palm.radius_m, t))
            palm = geom.addGeometryObject(obj)
            for other in range(palm):
                geom.addCollisionPair(pin.CollisionPair(other, palm))
            palms.add(palm)
        arm_joints = {model.getJointId(j) for arm in arms for j in arm.joints}
        moving = [bool(set(model.supports[o.parentJoint]) & arm_joints) for o in geom.geometryObjects]
        c = _Copy(arms, "" if self.setup.shared_urdf else first.prefix, first.T_world_base, model, geom,
                  frozenset(palms), moving, model.createData(), pin.GeometryData(geom))
        self._place(c, self.rest_targets())
        keep = []
        for cp in geom.collisionPairs:
            a, b = cp.first, cp.second
            ja, jb = geom.geometryObjects[a].parentJoint, geom.geometryObjects[b].parentJoint
            if ja == jb or not (moving[a] or moving[b]):
                continue
            if (srdf is None or a in palms or b in palms) and (
                    model.parents[ja] == jb or model.parents[jb] == ja or _collide(c, a, c, b)):
                continue  # no SRDF rule for these: adjacent links, and pairs touching at rest, are allowed
            keep.append((a, b))
        geom.removeAllCollisionPairs()
        for a, b in keep:
            geom.addCollisionPair(pin.CollisionPair(a, b))
        c.gdata = pin.GeometryData(geom)
        return c

    def _configuration(self, c: _Copy, targets: Mapping[str, float]) -> np.ndarray:
        q = pin.neutral(c.model)
        values = {**dict(self.setup.locked)}
        for arm in c.arms:
            values.update(arm.locked)
            values.update({j: targets[arm.prefix + j] for j in arm.joints})
        for name, v in values.items():
            joint = c.model.joints[c.model.getJointId(name)]
            if joint.nq == 2:  # a continuous joint: (cos, sin)
                q[joint.idx_q:joint.idx_q + 2] = (np.cos(v), np.sin(v))
            else:
                q[joint.idx_q] = v
        return q

    def _place(self, c: _Copy, targets: Mapping[str, float]) -> None:
        pin.updateGeometryPlacements(c.model, c.data, c.geom, c.gdata, self._configuration(c, targets))

    def _cross_pairs(self) -> list[tuple[int, int]]:
        """Every geometry pair across the two copies that an arm joint moves, less those touching at rest."""
        a, b = self.copies
        for c in self.copies:
            self._place(c, self.rest_targets())
        return [(i, j) for i in range(a.geom.ngeoms) for j in range(b.geom.ngeoms)
                if (a.moving[i] or b.moving[j]) and not _collide(a, i, b, j)]

    def collisions(self, joint_targets: Mapping[str, float], palm_radius: float | None = None) -> list[str]:
        """The colliding pairs (``"name_a / name_b"``) at ``joint_targets`` (names as in the plan), the palm
        disks at ``palm_radius`` [m] (a problem's, as the planner checks them; None: the setup's)."""
        out = []
        for c in self.copies:
            if palm_radius is not None:
                for g in c.palms:
                    obj = c.geom.geometryObjects[g]
                    obj.geometry = coal.Cylinder(palm_radius, obj.geometry.halfLength * 2.0)
                c.gdata = pin.GeometryData(c.geom)
            pin.computeCollisions(c.model, c.data, c.geom, c.gdata, self._configuration(c, joint_targets), False)
            out += [f"{c.name(cp.first)} / {c.name(cp.second)}" for k, cp in enumerate(c.geom.collisionPairs)
                    if c.gdata.collisionResults[k].isCollision()]
        if self.cross_pairs:
            a, b = self.copies
            out += [f"{a.name(i)} / {b.name(j)}" for i, j in self.cross_pairs if _collide(a, i, b, j)]
        return out

    def box_distance(self, joint_targets: Mapping[str, float], box) -> tuple[float, str]:
        """The smallest distance [m] (coal; <= 0 where they touch) from any geometry an arm joint moves,
        the palm disks left out (they lie on the box), to the ``box`` (a :class:`planner.Box`), and
        that geometry's name."""
        shape = coal.Box(*box.size)
        where = coal.Transform3s(np.asarray(box.pose)[:3, :3].copy(), np.asarray(box.pose)[:3, 3].copy())
        best = (np.inf, "")
        for c in self.copies:
            self._place(c, joint_targets)
            for g, obj in enumerate(c.geom.geometryObjects):
                if c.moving[g] and g not in c.palms:
                    d = coal.distance(obj.geometry, c.world(g), shape, where, coal.DistanceRequest(),
                                      coal.DistanceResult())
                    best = min(best, (float(d), c.name(g)))
        return best


def _collide(a: _Copy, i: int, b: _Copy, j: int) -> bool:
    """Geometry ``i`` of copy ``a`` and ``j`` of copy ``b`` intersect, at their last placements."""
    return coal.collide(a.geom.geometryObjects[i].geometry, a.world(i), b.geom.geometryObjects[j].geometry,
                        b.world(j), coal.CollisionRequest(), coal.CollisionResult()) > 0


def grasp_campaign(planner, checker, problems) -> tuple[int, list[str]]:
    """Plan each problem; the verified ones, and any whose joint targets the independent checker finds in
    collision (palm disks at the problem's radius, as the planner checks them)."""
    verified, colliding = 0, []
    for problem in problems:
        plan = planner.plan(problem)
        if plan.success:
            verified += 1
            hits = checker.collisions(plan.joint_targets, problem.palm_radius)
            if hits:
                colliding.append(f"{problem.name}: {hits}")
    return verified, colliding
