"""Collision check of a grasp posture: the box, the robot against itself, and the obstacles (coal).

Used by the verification post-step, on the robot's real collision geometry (pinocchio
``GeometryModel`` with coal shapes and meshes):

- every robot geometry (arms, torso, base, ...) against the box, except the two palm
  disks, whose contact with their faces is the grasp itself;
- the robot against itself: every checked pair of :attr:`RobotModel.collision_pairs
  <planner.robot_model.RobotModel.collision_pairs>` (the setup's SRDF, or the rule without
  one: :mod:`planner.collision_pairs`), i.e. one arm against the other, an arm against
  itself, and an arm against the robot's fixed body (torso, pelvis, legs, head, pedestal);
- every arm geometry, the palms included, against the obstacles: a table (the
  half-space below its plane) and obstacle boxes (the fixed base is not checked against
  them: the robot stands where it stands).

Every pair is checked in one call of pinocchio's ``computeCollisions`` on a copy of the
collision model (one per thread, :class:`_Scene`) that holds the robot's geometry and, as
coal shapes given each problem's sizes and poses, the box, the palm disks and the
obstacles. The palm disks are drawn at the problem's palm radius and each arm's own palm
thickness (the collision model's own disks have the setup's radius), as ``coal.Cylinder``
whose contact face is the palm frame's z = 0 plane and whose body lies behind it, at the
palm poses given. Only a posture where pinocchio reports a collision has its pairs read; a
pair found in collision is reported with its penetration (a negative distance, from coal's
contacts). The verdicts are tested against coal asked about every pair, one at a time.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from .box import Box
from .collision_pairs import GeometryPair, PairKind

if TYPE_CHECKING:
    from .problem import GraspProblem
    from .robot_model import RobotModel

_DEPTH_REQUEST_CONTACTS = 1000
"""Contacts asked of coal when measuring how deep a colliding pair interpenetrates."""


def fixed_body_contacts(robot: RobotModel, box: Box) -> tuple[str, ...]:
    """Names of the robot's fixed (non-arm) geometries that intersect ``box``: no posture helps."""
    fixed = robot.fixed_geometry
    if not fixed:
        return ()
    centres, radii = robot.fixed_geometry_balls
    near = box.distance(centres) <= radii + _BALL_SLACK_M  # coal is asked only where a ball reaches the box
    if not near.any():
        return ()
    shape, request = coal.Box(*box.size), coal.CollisionRequest()
    return tuple(name for (name, geometry, T), reaches in zip(fixed, near.tolist(), strict=True)
                 if reaches and _collide(geometry, T, shape, box.pose, request))


def _transform(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(T[:3, :3], T[:3, 3])


def _collide(g1: coal.CollisionGeometry, T1: np.ndarray, g2: coal.CollisionGeometry, T2: np.ndarray,
             request: coal.CollisionRequest) -> bool:
    return coal.collide(g1, _transform(T1), g2, _transform(T2), request, coal.CollisionResult()) > 0


def penetration_m(g1: coal.CollisionGeometry, T1: np.ndarray, g2: coal.CollisionGeometry, T2: np.ndarray) -> float:
    """How far two colliding geometries interpenetrate, as a signed distance [m] (<= 0; 0 if they do not).

    The deepest of coal's contact points (meshes: one per pair of intersecting triangles).
    """
    request = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, _DEPTH_REQUEST_CONTACTS)
    result = coal.CollisionResult()
    if not coal.collide(g1, _transform(T1), g2, _transform(T2), request, result):
        return 0.0
    return -max(abs(result.getContact(i).penetration_depth) for i in range(result.numContacts()))


@dataclass(frozen=True)
class PairContact:
    """A checked pair of the robot's geometry found in collision.

    Attributes:
        pair: The pair (its names and kind: arms, self or body).
        distance_m: Signed distance [m], <= 0: minus how deep the two interpenetrate.
    """

    pair: GeometryPair
    distance_m: float

    @property
    def label(self) -> str:
        """``"arm_right_5_link_0 / base_link_0, distance -0.004 m"``."""
        return f"{self.pair.label}, distance {self.distance_m:.3f} m"


@dataclass(frozen=True)
class CollisionReport:
    """Colliding pairs found by :meth:`CollisionChecker.check`.

    Attributes:
        box_contacts: Names of robot geometries that intersect the box.
        robot_contacts: Checked pairs of the robot's own geometry that intersect (arm
            against arm, against itself, against the fixed body).
        obstacle_contacts: Pairs (robot geometry, ``"table"`` or ``"obstacle <i>"``) that intersect.
    """

    box_contacts: tuple[str, ...]
    robot_contacts: tuple[PairContact, ...] = ()
    obstacle_contacts: tuple[tuple[str, str], ...] = ()

    def contacts(self, kind: PairKind) -> tuple[PairContact, ...]:
        """The robot's colliding pairs of one kind."""
        return tuple(c for c in self.robot_contacts if c.pair.kind is kind)

    @property
    def arm_contacts(self) -> tuple[tuple[str, str], ...]:
        """Pairs of geometry names, one per arm (the first arm's first), that intersect."""
        return tuple((c.pair.first, c.pair.second) for c in self.contacts(PairKind.ARMS))

    @property
    def collision_free(self) -> bool:
        """No contact with the box, none of the robot with itself, none with an obstacle or the table."""
        return not self.box_contacts and not self.robot_contacts and not self.obstacle_contacts


class CollisionChecker:
    """Collision queries for one robot model; build once, check many postures.

    Args:
        robot: The robot model (its ``collision_model`` holds a disk per palm, named
            ``robot.palms[arm].frame``; its ``collision_pairs`` say which pairs to check).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        geom = robot.collision_model
        self._objects = list(geom.geometryObjects)
        self._palm_of = {palm.frame: arm for arm, palm in robot.palms.items()}
        arm_of_joint = {j: arm for arm in robot.arms for j in robot.arm_chain[arm]}
        self._body = [gid for gid, obj in enumerate(self._objects) if obj.name not in self._palm_of]
        self._by_arm = {arm: [gid for gid in self._body if arm_of_joint.get(int(self._objects[gid].parentJoint)) == arm]
                        for arm in robot.arms}
        self._arm_of_name = {self._objects[gid].name: arm for arm, gids in self._by_arm.items() for gid in gids}
        self._arm_of_name.update({palm.frame: arm for arm, palm in robot.palms.items()})
        gid = {obj.name: k for k, obj in enumerate(self._objects)}
        self._palm_pairs: list[tuple[GeometryPair, str, int | str]] = []  # (pair, palm's arm, other gid or arm)
        self._pairs: list[GeometryPair] = []  # without a palm, in the order of the copy's collision pairs
        # The robot's own model without collision pairs: each thread's scenes (_Scene) add the box, the palm
        # disks and the obstacles to a copy, then every pair to check.
        self._geom_model = geom.copy()
        self._geom_model.removeAllCollisionPairs()
        self._robot_pairs: list[tuple[int, int]] = []
        for pair in robot.collision_pairs.checked:
            first, second = self._palm_of.get(pair.first), self._palm_of.get(pair.second)
            if first is not None:
                self._palm_pairs.append((pair, first, second if second is not None else gid[pair.second]))
            elif second is not None:
                self._palm_pairs.append((pair, second, gid[pair.first]))
            else:
                self._robot_pairs.append((gid[pair.first], gid[pair.second]))
                self._pairs.append(pair)
        self._local = threading.local()  # per-thread scenes (their shapes are set per check): a checker may be shared
        self._disk = {}  # per arm: the palm disk's centre frame in the palm frame (half its thickness behind)
        for arm, palm in robot.palms.items():
            self._disk[arm] = np.eye(4)
            self._disk[arm][2, 3] = -0.5 * palm.thickness_m

    def check(self, theta: np.ndarray, problem: GraspProblem, palm_poses: dict[str, np.ndarray]) -> CollisionReport:
        """Collisions of the posture ``theta`` with the problem's box, of the robot with itself, and with
        the problem's obstacles.

        Args:
            theta: Joint vector of both arms.
            problem: The box (every robot geometry but the palms is checked against it), the
                palm radius, and the table (the half-space below it) and obstacle boxes (checked
                against the arms, the palms included).
            palm_poses: World pose of each palm at ``theta`` (from pinocchio).
        """
        problem = problem.for_robot(self.robot)  # no-op for a planner's problem: its palm radius is resolved
        robot, obstacles = self.robot, problem.obstacles
        scene = self._scene(len(obstacles.boxes), obstacles.table_height_m is not None)
        scene.place(problem, {arm: palm_poses[arm] @ self._disk[arm] for arm in robot.arms})
        if not pin.computeCollisions(robot.model, robot.thread_data(), scene.model, scene.data,
                                     robot.configuration(theta), False):
            return _CLEAR
        return scene.report(self)

    def _scene(self, boxes: int, table: bool) -> _Scene:
        """This thread's :class:`_Scene` for problems with ``boxes`` obstacle boxes and a table or not."""
        scenes = getattr(self._local, "scenes", None)
        if scenes is None:
            scenes = self._local.scenes = {}
        scene = scenes.get((boxes, table))
        if scene is None:
            scene = scenes[boxes, table] = _Scene(self, boxes, table)
        return scene

    def arms_in_contact(self, report: CollisionReport) -> frozenset[str]:
        """The arms whose own geometry (links or palm) is in one of ``report``'s contacts with the box, with
        the arm itself, with the robot's fixed body, or with an obstacle or the table: a contact that moves
        with that arm's joints alone. A contact between the two arms names neither (it depends on both)."""
        names = [*report.box_contacts, *(name for name, _ in report.obstacle_contacts)]
        for contact in report.robot_contacts:
            if contact.pair.kind is not PairKind.ARMS:
                names += [contact.pair.first, contact.pair.second]
        return frozenset(arm for name in names if (arm := self._arm_of_name.get(name)) is not None)

_BALL_SLACK_M = 1e-6
"""How much nearer than its ball's radius a box must come before a fixed geometry is checked against it at all
[m] (:func:`fixed_body_contacts`; rounding: a ball that misses the box by less is checked by coal like any other)."""

_CLEAR = CollisionReport(box_contacts=())


class _Scene:
    """One thread's collision model of a problem's scene: the robot's geometry, the box, the palm disks at the
    problem's radius and, for problems with ``boxes`` obstacle boxes and ``table``, those, every pair the check asks
    about, and pinocchio's workspace for it.

    Each check gives the box, the disks and the obstacles their sizes and poses (:meth:`place`; coal shapes changed in
    place, placed on the world frame: the poses given, bit for bit), and one ``computeCollisions`` asks coal about
    every pair: the robot's own pairs without a palm (first, in the order of :attr:`CollisionChecker._pairs`), those
    with a palm, each robot geometry against the box, then each arm's geometry and palm against each obstacle and the
    table. The pairs that are not the robot's own ask coal what ``coal.collide`` with a default
    ``CollisionRequest`` does. Asked in one call, the verification's collision check took 0.11 instead of 0.27 ms on
    ``dual_panda_box``'s plan (a one-off timing; in Python, a ball around each geometry had spared coal the
    geometries far from the box).
    """

    def __init__(self, checker: CollisionChecker, boxes: int, table: bool) -> None:
        robot, objects = checker.robot, checker._objects
        model = checker._geom_model.copy()  # (the robot's shapes shared: read only)
        identity = pin.SE3.Identity()

        def add(name: str, shape: coal.CollisionGeometry) -> int:
            return model.addGeometryObject(pin.GeometryObject(f"palmgrasp::{name}", 0, identity, shape))

        self.box = coal.Box(1.0, 1.0, 1.0)
        self.box_id = add("box", self.box)
        self.disks = {arm: coal.Cylinder(1.0, robot.palms[arm].thickness_m) for arm in robot.arms}
        self.disk_ids = {arm: add(f"palm disk {arm}", self.disks[arm]) for arm in robot.arms}
        self.obstacles = [coal.Box(1.0, 1.0, 1.0) for _ in range(boxes)]
        self.obstacle_ids = [add(f"obstacle {i}", shape) for i, shape in enumerate(self.obstacles)]
        self.table = coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0) if table else None
        if self.table is not None:
            self.obstacle_ids.append(add("table", self.table))
        pairs: list[tuple[int, int]] = list(checker._robot_pairs)
        self.robot_pairs = slice(0, len(pairs))
        pairs += [(self.disk_ids[arm], self.disk_ids[other] if isinstance(other, str) else other)
                  for _, arm, other in checker._palm_pairs]
        self.palm_pairs = slice(self.robot_pairs.stop, len(pairs))
        pairs += [(gid, self.box_id) for gid in checker._body]
        self.box_pairs = slice(self.palm_pairs.stop, len(pairs))
        # per obstacle (the table last), each arm's geometries then its palm disk, the arms in order
        parts = [part for arm in robot.arms for part in
                 [(objects[g].name, g) for g in checker._by_arm[arm]] + [(robot.palms[arm].frame, self.disk_ids[arm])]]
        self.part_names = [name for name, _ in parts]
        pairs += [(g, ob) for ob in self.obstacle_ids for _, g in parts]
        self.obstacle_pairs = slice(self.box_pairs.stop, len(pairs))
        for first, second in pairs:
            model.addCollisionPair(pin.CollisionPair(first, second))
        self.model, self.data = model, pin.GeometryData(model)
        for k in range(self.robot_pairs.stop, len(pairs)):
            self.data.collisionRequests[k] = coal.CollisionRequest()
        self.pairs = pairs
        self._objects = model.geometryObjects

    def place(self, problem: GraspProblem, disks: dict[str, np.ndarray]) -> None:
        """The box, the palm disks (at ``disks``, their centre frames) and the obstacles of ``problem``."""
        box, objects = problem.box, self._objects
        self.box.halfSide = 0.5 * np.asarray(box.size, dtype=float)
        self.box.computeLocalAABB()
        objects[self.box_id].placement = pin.SE3(box.pose)
        for arm, shape in self.disks.items():
            shape.radius = problem.palm_radius
            shape.computeLocalAABB()
            objects[self.disk_ids[arm]].placement = pin.SE3(disks[arm])
        for i, (shape, obstacle) in enumerate(zip(self.obstacles, problem.obstacles.boxes, strict=True)):
            shape.halfSide = 0.5 * np.asarray(obstacle.size, dtype=float)
            shape.computeLocalAABB()
            objects[self.obstacle_ids[i]].placement = pin.SE3(obstacle.pose)
        if self.table is not None:
            self.table.d = problem.obstacles.table_height_m
            self.table.computeLocalAABB()

    def report(self, checker: CollisionChecker) -> CollisionReport:
        """The :class:`CollisionReport` of the last ``computeCollisions`` (which found a pair in collision)."""
        results, placed, objects = self.data.collisionResults, self.data.oMg, self.model.geometryObjects
        hits = [k for k in range(len(self.pairs)) if results[k].isCollision()]

        def found(pairs: slice) -> list[int]:
            return [k - pairs.start for k in hits if pairs.start <= k < pairs.stop]

        def depth(k: int) -> float:
            a, b = self.pairs[k]
            return penetration_m(objects[a].geometry, placed[a].homogeneous, objects[b].geometry,
                                 placed[b].homogeneous)

        contacts = [PairContact(checker._pairs[k], depth(self.robot_pairs.start + k)) for k in found(self.robot_pairs)]
        contacts += [PairContact(checker._palm_pairs[k][0], depth(self.palm_pairs.start + k))
                     for k in found(self.palm_pairs)]
        box_contacts = tuple(checker._objects[checker._body[k]].name for k in found(self.box_pairs))
        labels = [f"obstacle {i}" for i in range(len(self.obstacles))] + (["table"] if self.table is not None else [])
        parts = len(self.part_names)
        obstacle_contacts = tuple((self.part_names[k % parts], labels[k // parts]) for k in found(self.obstacle_pairs))
        return CollisionReport(box_contacts=box_contacts, robot_contacts=tuple(contacts),
                               obstacle_contacts=obstacle_contacts)


def bounding_balls(geometries: list[coal.CollisionGeometry]) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) centres (in each geometry's frame) and (n,) radii of balls holding the geometries: their
    local axis-aligned boxes' circumscribed balls (infinite for an unbounded one)."""
    centres, radii = np.zeros((len(geometries), 3)), np.full(len(geometries), np.inf)
    for k, g in enumerate(geometries):
        g.computeLocalAABB()
        lo, hi = np.asarray(g.aabb_local.min_, dtype=float), np.asarray(g.aabb_local.max_, dtype=float)
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            centres[k], radii[k] = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    return centres, radii
