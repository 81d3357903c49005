"""Collision check of a grasp posture against the box and between the two arms (coal).

Used by the verification post-step, on the robot's real collision geometry (pinocchio
``GeometryModel`` with coal shapes and meshes):

- every robot geometry (arms, torso, base, ...) against the box, except the two palm
  disks, whose contact with their faces is the grasp itself;
- every geometry of one arm (its palm disk included) against every geometry of the
  other arm;
- every arm geometry, the palms included, against the obstacles: a table (the
  half-space below its plane) and obstacle boxes (the fixed base is not checked against
  them: the robot stands where it stands).

The palm disks are drawn at the problem's palm radius and each arm's own palm thickness
(the collision model's own disks have the setup's radius), as ``coal.Cylinder`` whose
contact face is the palm frame's z = 0 plane and whose body lies behind it.
Self-collision within one arm is not checked here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from .box import Box

if TYPE_CHECKING:
    from .problem import GraspProblem
    from .robot_model import RobotModel


def fixed_body_contacts(robot: RobotModel, box: Box) -> tuple[str, ...]:
    """Names of the robot's fixed (non-arm) geometries that intersect ``box``: no posture helps."""
    shape, request = coal.Box(*box.size), coal.CollisionRequest()
    return tuple(name for name, geometry, T in robot.fixed_geometry
                 if _collide(geometry, T, shape, box.pose, request))


def _collide(g1: coal.CollisionGeometry, T1: np.ndarray, g2: coal.CollisionGeometry, T2: np.ndarray,
             request: coal.CollisionRequest) -> bool:
    tf1 = coal.Transform3s(T1[:3, :3], T1[:3, 3])
    tf2 = coal.Transform3s(T2[:3, :3], T2[:3, 3])
    return coal.collide(g1, tf1, g2, tf2, request, coal.CollisionResult()) > 0


@dataclass(frozen=True)
class CollisionReport:
    """Colliding pairs found by :meth:`CollisionChecker.check`.

    Attributes:
        box_contacts: Names of robot geometries that intersect the box.
        arm_contacts: Pairs of geometry names, one per arm, that intersect.
        obstacle_contacts: Pairs (robot geometry, ``"table"`` or ``"obstacle <i>"``) that intersect.
    """

    box_contacts: tuple[str, ...]
    arm_contacts: tuple[tuple[str, str], ...]
    obstacle_contacts: tuple[tuple[str, str], ...] = ()

    @property
    def collision_free(self) -> bool:
        """No contact with the box, none between the arms, none with an obstacle or the table."""
        return not self.box_contacts and not self.arm_contacts and not self.obstacle_contacts


class CollisionChecker:
    """Collision queries for one robot model; build once, check many postures.

    Args:
        robot: The robot model (its ``collision_model`` holds a disk per palm, named
            ``robot.palms[arm].frame``).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._geom_model = robot.collision_model
        self._local = threading.local()  # per-thread pinocchio workspaces: a checker may be shared
        joint_arm = {j: arm for arm in robot.arms for j in robot.arm_chain[arm]}
        palm_names = {palm.frame for palm in robot.palms.values()}
        self._body: list[int] = []          # every non-palm geometry: checked against the box
        self._by_arm: dict[str, list[int]] = {arm: [] for arm in robot.arms}
        for gid, obj in enumerate(self._geom_model.geometryObjects):
            if obj.name in palm_names:
                continue
            self._body.append(gid)
            arm = joint_arm.get(int(obj.parentJoint))
            if arm is not None:
                self._by_arm[arm].append(gid)
        self._request = coal.CollisionRequest()

    def check(self, theta: np.ndarray, problem: GraspProblem, palm_poses: dict[str, np.ndarray]) -> CollisionReport:
        """Collisions of the posture ``theta`` with the problem's box, between the arms, and with its obstacles.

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
        pin.updateGeometryPlacements(robot.model, robot.thread_data(), self._geom_model, geom_data,
                                     robot.configuration(theta))
        placements = {gid: geom_data.oMg[gid].homogeneous for gid in self._body}
        objects = self._geom_model.geometryObjects
        box_shape = coal.Box(*box.size)
        box_contacts = tuple(
            objects[gid].name for gid in self._body
            if _collide(objects[gid].geometry, placements[gid], box_shape, box.pose, self._request)
        )
        parts: dict[str, list[tuple[str, coal.CollisionGeometry, np.ndarray]]] = {}
        for arm in robot.arms:
            # The palm disk at the problem's radius: contact face at z = 0, body behind it.
            palm = robot.palms[arm]
            offset = np.eye(4)
            offset[2, 3] = -0.5 * palm.thickness_m
            parts[arm] = [(objects[g].name, objects[g].geometry, placements[g]) for g in self._by_arm[arm]]
            parts[arm].append((palm.frame, coal.Cylinder(problem.palm_radius, palm.thickness_m),
                               palm_poses[arm] @ offset))
        first, second = robot.arms
        arm_contacts = tuple(
            (n1, n2)
            for n1, g1, T1 in parts[first]
            for n2, g2, T2 in parts[second]
            if _collide(g1, T1, g2, T2, self._request)
        )
        obstacle_contacts: list[tuple[str, str]] = []
        if obstacles.boxes or obstacles.table_height_m is not None:
            shapes = [(f"obstacle {i}", coal.Box(*b.size), b.pose) for i, b in enumerate(obstacles.boxes)]
            if obstacles.table_height_m is not None:  # the half-space z <= height
                shapes.append(("table", coal.Halfspace(np.array([0.0, 0.0, 1.0]), obstacles.table_height_m),
                               np.eye(4)))
            # The arms and palms only: the robot's fixed base stands where it stands (a table
            # plane, being infinite, would otherwise cut through Baxter's pedestal).
            robot_parts = [p for arm in robot.arms for p in parts[arm]]
            for label, shape, T in shapes:
                obstacle_contacts += [(name, label) for name, g, Tg in robot_parts
                                      if _collide(g, Tg, shape, T, self._request)]
        return CollisionReport(box_contacts=box_contacts, arm_contacts=arm_contacts,
                               obstacle_contacts=tuple(obstacle_contacts))
