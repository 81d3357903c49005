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

The pairs without a palm are checked in one call of pinocchio's ``computeCollisions`` on
a copy of the collision model that holds exactly those pairs; the pairs with a palm, with
coal directly, because the palm disks are drawn at the problem's palm radius and each
arm's own palm thickness (the collision model's own disks have the setup's radius), as
``coal.Cylinder`` whose contact face is the palm frame's z = 0 plane and whose body lies
behind it, at the palm poses given. A pair found in collision is reported with its
penetration (a negative distance, from coal's contacts).

Coal is asked about a geometry only where it can touch: each body geometry has a ball that
holds it (its local bounding box's circumscribed ball), and a geometry whose ball does not
reach the box, an obstacle box or the table, or a palm's ball, is not checked against it
(most of an arm is far from what it holds; the verdicts are the same, tested against coal
asked about every pair). Of the pinocchio pairs, only a posture where pinocchio reports a
collision has its pairs read.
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
    shape, request = coal.Box(*box.size), coal.CollisionRequest()
    return tuple(name for (name, geometry, T), reaches in zip(fixed, near.tolist(), strict=True)
                 if reaches and _collide(geometry, T, shape, box.pose, request))


def _transform(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(T[:3, :3], T[:3, 3])


def _collide(g1: coal.CollisionGeometry, T1: np.ndarray, g2: coal.CollisionGeometry, T2: np.ndarray,
             request: coal.CollisionRequest) -> bool:
    return _hits(g1, _transform(T1), g2, _transform(T2), request)


def _hits(g1: coal.CollisionGeometry, placed1: coal.Transform3s, g2: coal.CollisionGeometry,
          placed2: coal.Transform3s, request: coal.CollisionRequest) -> bool:
    """:func:`_collide` of geometries already placed (a box asked about many geometries is placed once)."""
    return coal.collide(g1, placed1, g2, placed2, request, coal.CollisionResult()) > 0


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
        # The pairs without a palm go to pinocchio, on a copy of the model that holds exactly them.
        self._geom_model = geom.copy()
        self._geom_model.removeAllCollisionPairs()
        for pair in robot.collision_pairs.checked:
            first, second = self._palm_of.get(pair.first), self._palm_of.get(pair.second)
            if first is not None:
                self._palm_pairs.append((pair, first, second if second is not None else gid[pair.second]))
            elif second is not None:
                self._palm_pairs.append((pair, second, gid[pair.first]))
            else:
                self._geom_model.addCollisionPair(pin.CollisionPair(gid[pair.first], gid[pair.second]))
                self._pairs.append(pair)
        self._local = threading.local()  # per-thread pinocchio workspaces: a checker may be shared
        self._disk = {}  # per arm: the palm disk's centre frame in the palm frame (half its thickness behind)
        for arm, palm in robot.palms.items():
            self._disk[arm] = np.eye(4)
            self._disk[arm][2, 3] = -0.5 * palm.thickness_m
        self._request = coal.CollisionRequest()
        # A ball around each body geometry (its local AABB's): a box or table that ball does not reach
        # cannot touch the geometry, so coal is not asked (most of an arm is far from the box it holds).
        self._ball_centre, self._ball_radius = bounding_balls([self._objects[gid].geometry for gid in self._body])
        # each palm pair's two balls: rows of the body's balls, then one per palm (in robot.arms' order)
        row = {gid: k for k, gid in enumerate(self._body)}
        row.update({arm: len(self._body) + k for k, arm in enumerate(robot.arms)})
        self._ball_row = row
        self._palm_ball_pairs = np.array([(row[arm], row[other]) for _, arm, other in self._palm_pairs],
                                         dtype=int).reshape(-1, 2)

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
        robot, box, obstacles = self.robot, problem.box, problem.obstacles
        geom_data = getattr(self._local, "geom_data", None)
        if geom_data is None:
            geom_data = self._local.geom_data = pin.GeometryData(self._geom_model)
        gdata = geom_data
        any_pair = pin.computeCollisions(robot.model, robot.thread_data(), self._geom_model, gdata,
                                         robot.configuration(theta), False)
        objects = self._objects
        placed = gdata.oMg  # (read once: each attribute read of it is a pybind11 call)
        poses = np.array([placed[gid].homogeneous for gid in self._body]).reshape(-1, 4, 4)
        placements = dict(zip(self._body, poses, strict=True))
        balls = np.einsum("nij,nj->ni", poses[:, :3, :3], self._ball_centre) + poses[:, :3, 3]
        box_shape, box_placed = coal.Box(*box.size), _transform(box.pose)  # (placed once, for every geometry)
        box_contacts = tuple(
            objects[gid].name for gid in np.asarray(self._body)[self._reaches(balls, box)].tolist()
            if _hits(objects[gid].geometry, _transform(placements[gid]), box_shape, box_placed, self._request)
        )
        palms, palm_balls = {}, {}  # per arm: its disk and pose, its ball (centre, radius)
        for arm in robot.arms:
            # The palm disk at the problem's radius: contact face at z = 0, body behind it.
            palm = robot.palms[arm]
            palms[arm] = (coal.Cylinder(problem.palm_radius, palm.thickness_m), palm_poses[arm] @ self._disk[arm])
            palm_balls[arm] = (palms[arm][1][:3, 3], float(np.hypot(problem.palm_radius, 0.5 * palm.thickness_m)))
        contacts = []
        for k, pair in enumerate(self._pairs if any_pair else ()):  # (pinocchio says whether any pair collides)
            if gdata.collisionResults[k].isCollision():
                a, b = (self._geom_model.collisionPairs[k].first, self._geom_model.collisionPairs[k].second)
                depth = penetration_m(objects[a].geometry, placements[a], objects[b].geometry, placements[b])
                contacts.append(PairContact(pair, depth))
        # two balls apart cannot hold touching geometries: coal is asked only where they meet
        centres = np.vstack([balls, [palm_balls[arm][0] for arm in robot.arms]])
        radii = np.concatenate((self._ball_radius, [palm_balls[arm][1] for arm in robot.arms]))
        gap = centres[self._palm_ball_pairs[:, 0]] - centres[self._palm_ball_pairs[:, 1]]
        meet = np.sqrt(np.einsum("ni,ni->n", gap, gap)) <= radii[self._palm_ball_pairs].sum(axis=1) + _BALL_SLACK_M
        for k in np.flatnonzero(meet):
            pair, arm, other = self._palm_pairs[k]
            g1, T1 = palms[arm]
            g2, T2 = palms[other] if isinstance(other, str) else (objects[other].geometry, placements[other])
            if _collide(g1, T1, g2, T2, self._request):
                contacts.append(PairContact(pair, penetration_m(g1, T1, g2, T2)))
        obstacle_contacts: list[tuple[str, str]] = []
        if obstacles.boxes or obstacles.table_height_m is not None:
            shapes = [(f"obstacle {i}", coal.Box(*b.size), b.pose) for i, b in enumerate(obstacles.boxes)]
            if obstacles.table_height_m is not None:  # the half-space z <= height
                shapes.append(("table", coal.Halfspace(np.array([0.0, 0.0, 1.0]), obstacles.table_height_m),
                               np.eye(4)))
            # The arms and palms only: the robot's fixed base stands where it stands (a table
            # plane, being infinite, would otherwise cut through Baxter's pedestal).
            for i, (label, shape, T) in enumerate(shapes):
                if label == "table":
                    near = balls[:, 2] - self._ball_radius <= obstacles.table_height_m + _BALL_SLACK_M
                else:
                    near = self._reaches(balls, obstacles.boxes[i])
                parts = [part for arm in robot.arms for part in
                         [(objects[g].name, objects[g].geometry, placements[g]) for g in self._by_arm[arm]
                          if near[self._ball_row[g]]]
                         + [(robot.palms[arm].frame, *palms[arm])]]
                placed_shape = _transform(T)
                obstacle_contacts += [(name, label) for name, g, Tg in parts
                                      if _hits(g, _transform(Tg), shape, placed_shape, self._request)]
        return CollisionReport(box_contacts=box_contacts, robot_contacts=tuple(contacts),
                               obstacle_contacts=tuple(obstacle_contacts))

    def arms_in_contact(self, report: CollisionReport) -> frozenset[str]:
        """The arms whose own geometry (links or palm) is in one of ``report``'s contacts with the box, with
        the arm itself, with the robot's fixed body, or with an obstacle or the table: a contact that moves
        with that arm's joints alone. A contact between the two arms names neither (it depends on both)."""
        names = [*report.box_contacts, *(name for name, _ in report.obstacle_contacts)]
        for contact in report.robot_contacts:
            if contact.pair.kind is not PairKind.ARMS:
                names += [contact.pair.first, contact.pair.second]
        return frozenset(arm for name in names if (arm := self._arm_of_name.get(name)) is not None)

    def _reaches(self, balls: np.ndarray, box: Box) -> np.ndarray:
        """(n,) bool: which body geometries' balls (world centres ``balls``) reach into ``box``."""
        return box.distance(balls) <= self._ball_radius + _BALL_SLACK_M


_BALL_SLACK_M = 1e-6
"""How much nearer than its ball's radius a box must come before a geometry is checked at all [m]
(rounding: a ball that misses the box by less is checked by coal like any other)."""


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
