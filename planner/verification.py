"""Independent verification of a grasp posture: the post-step that decides ``success``.

It starts from the joint angles alone and recomputes everything with pinocchio's
numeric forward kinematics (not the NLP's CasADi expressions):

- ``solver``: the optimizer reported convergence;
- ``joint_limits``: every joint within its limits (tolerance 1e-6 rad);
- per arm, ``contact_plane_<arm>`` (palm centre on its face plane, 1e-6 m),
  ``normal_<arm>`` (palm normal along the face's inward normal, 1e-6 rad) and
  ``inside_face_<arm>`` (palm centre at least the inset inside the face edges, 1e-6 m);
- ``closure_margin``: the exact closure margin of the two palm poses is > 0
  (:func:`planner.geometry.margin.closure_margin`);
- ``paper_algorithm``: the corrected 3-D algorithm of the paper agrees
  (:func:`planner.geometry.paper3d.fcgc_verdict`, the verdict of :func:`~planner.geometry.paper3d.check_fcgc`);
- ``collision_box``: the robot's collision geometry is clear of the box (palms excepted:
  their contact is the grasp);
- the robot clear of itself, on every checked pair of ``robot.collision_pairs`` (its
  SRDF's, or the rule without one: :mod:`planner.collision_pairs`): ``collision_arms``
  (one arm against the other), ``collision_self`` (an arm against itself) and
  ``collision_body`` (an arm against the robot's fixed body: torso, pelvis, legs, head,
  pedestal); a failed check names each pair with its penetration
  (``arm_right_5_link_0 / base_link_0, distance -0.004 m``);
- ``collision_obstacles`` (when there are obstacles): clear of the table and the obstacle
  boxes.

The collision checks use the real meshes (:mod:`planner.collision`), not the NLP's spheres.

A plan is a grasp only if every check passes.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .collision import CollisionChecker
from .collision_pairs import PairKind
from .fields import Fields
from .geometry.margin import margin_details_unchecked
from .geometry.paper3d import fcgc_verdict_unchecked
from .jsonable import plain_json
from .load.selection import carry_check, start_carry_check
from .nlp import BOUND_STATUS, PAIR_BOUND_STATUS
from .validation import as_nonnegative

if TYPE_CHECKING:
    from .load.analysis import LoadAnalysis
    from .problem import GraspProblem
    from .robot_model import RobotModel


_ROBOT_CHECKS = {
    PairKind.ARMS: ("collision_arms", "geometry pairs of the two arms that intersect"),
    PairKind.SELF: ("collision_self", "geometry pairs of one arm that intersect"),
    PairKind.BODY: ("collision_body", "arm geometry intersecting the robot's fixed body"),
}
SELF_COLLISION_CHECKS = ("collision_self", "collision_body")
"""The checks of the robot against itself besides arm against arm: what the benchmark counts as self-collision."""


@dataclass(frozen=True)
class Tolerances:
    """Tolerances of the verification.

    Attributes:
        joint_limit_rad: Accepted excursion beyond a joint limit [rad or m].
        contact_m: Accepted distance of a palm centre from its face plane, and beyond the
            inset face boundary [m].
        normal_rad: Accepted angle between a palm normal and its face's inward normal [rad].

    Raises:
        InputError: A tolerance that is not a finite number >= 0.
    """

    joint_limit_rad: float = 1e-6
    contact_m: float = 1e-6
    normal_rad: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("joint_limit_rad", "contact_m", "normal_rad"):
            object.__setattr__(self, name, as_nonnegative(getattr(self, name), name))


@dataclass(frozen=True)
class Check:
    """One verification check.

    Attributes:
        name: Identifier, e.g. ``"contact_plane_left"``.
        value: The measured value (a number, or a status string).
        tolerance: The bound the value is compared with (None for non-numeric checks).
        passed: Whether the check passed.
        detail: A human-readable explanation.
    """

    name: str
    value: float | str
    tolerance: float | None
    passed: bool
    detail: str = ""

    def to_dict(self) -> dict:
        """Plain JSON types (non-finite numbers become None)."""
        return {"name": self.name, "value": plain_json(self.value), "tolerance": self.tolerance,
                "passed": self.passed, "detail": self.detail}


@dataclass(frozen=True)
class VerificationReport:
    """All checks of one posture, and the quantities recomputed for it.

    Attributes:
        checks: Every check, in a fixed order.
        palm_poses: World pose of each palm from pinocchio's forward kinematics.
        margin: Exact closure margin [m] of those palm poses.
        critical_point: World position of the rim point that sets the margin.
        load: With a mass (``problem.mass_kg``) and every geometric check passed: the load
            analysis behind the ``joint_effort`` check (:mod:`planner.load`); else None.
    """

    checks: tuple[Check, ...]
    palm_poses: dict[str, np.ndarray]
    margin: float
    critical_point: np.ndarray
    load: LoadAnalysis | None = None

    @functools.cached_property
    def passed(self) -> bool:
        """Every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        """The checks that failed."""
        return tuple(c for c in self.checks if not c.passed)

    @property
    def collisions(self) -> tuple[str, ...]:
        """Names of the failed collision checks (real meshes: box, the robot with itself, obstacles)."""
        return tuple(c.name for c in self.failures if c.name.startswith("collision_"))

    @property
    def collisions_alone(self) -> bool:
        """Some check failed, and every failed one is a collision check: the posture is a grasp but for collisions."""
        failures = self.failures
        return bool(failures) and len(self.collisions) == len(failures)

    @property
    def self_collisions(self) -> tuple[str, ...]:
        """Names of the failed checks of an arm against itself or the robot's fixed body."""
        return tuple(name for name in self.collisions if name in SELF_COLLISION_CHECKS)

    def check(self, name: str) -> Check:
        """The check called ``name`` (KeyError if there is none)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict:
        """Plain JSON types (the palm poses are the plan's); :meth:`from_dict` reads it back."""
        return {"passed": self.passed, "checks": [c.to_dict() for c in self.checks],
                "margin": plain_json(self.margin), "critical_point": [float(v) for v in self.critical_point]}

    @classmethod
    def from_dict(cls, fields: Fields, palm_poses: dict[str, np.ndarray]) -> VerificationReport:
        """The report :meth:`to_dict` wrote, read by a :class:`planner.fields.Fields` reader.

        Args:
            fields: The report's table (errors name its key path).
            palm_poses: The plan's palm poses (the report's own).

        Raises:
            InputError: A key is missing, unknown or malformed.
        """
        fields.allowed(("passed", "checks", "margin", "critical_point"))
        checks = []
        for entry in fields.tables("checks"):
            entry.allowed(("name", "value", "tolerance", "passed", "detail"))
            raw = entry.raw("value")
            value = raw if isinstance(raw, str) else math.nan if raw is None else entry.number("value")
            tolerance = None if entry.raw("tolerance", None) is None else entry.number("tolerance")
            checks.append(Check(entry.string("name"), value, tolerance, entry.boolean("passed"),
                                entry.string("detail", "", allow_empty=True)))
        report = cls(checks=tuple(checks), palm_poses=palm_poses, margin=fields.number("margin"),
                     critical_point=np.array(fields.vector("critical_point", 3)))
        if fields.boolean("passed") != report.passed:
            raise fields.error("passed", f"says {fields.raw('passed')} but the checks say {report.passed}")
        return report


def verify_grasp(robot: RobotModel, problem: GraspProblem, faces: Mapping[str, str], theta: np.ndarray,
                 solver_status: str, solver_converged: bool, collisions: CollisionChecker,
                 tolerances: Tolerances | None = None, *,
                 load_started: Callable[[], LoadAnalysis] | None = None,
                 palm_poses: Mapping[str, np.ndarray] | None = None) -> VerificationReport:
    """Verify the posture ``theta`` as a grasp of ``problem`` with the palms on ``faces``.

    Args:
        robot: The robot model.
        problem: The problem: its box, mu, palm radius, face inset, and obstacles (a table
            or obstacle boxes add the ``collision_obstacles`` check).
        faces: The face each arm's palm must lie on (``{"left": "+y", "right": "-y"}``).
        theta: Joint vector of both arms.
        solver_status: The optimizer's status, reported in the ``solver`` check.
        solver_converged: Whether that status counts as converged.
        collisions: The collision checker of ``robot``.
        tolerances: Check tolerances (defaults: :class:`Tolerances`).
        load_started: With a mass, this posture's load analysis already started
            (:func:`planner.load.selection.start_carry_check` of the same robot, problem and posture: a warm
            re-plan starts its first posture's early); read if the geometric checks pass.
        palm_poses: ``robot.palm_poses(theta)``, where the caller computed them already (the warm re-plan's
            early load analysis did: the same pinocchio poses, not computed twice).
    """
    tol = tolerances or Tolerances()
    problem = problem.for_robot(robot)  # no-op for a planner's problem: its palm radius is resolved
    inset, obstacles = problem.inset_m, problem.obstacles
    faces = {arm: problem.box.face(faces[arm]) for arm in robot.arms}
    theta = np.asarray(theta, dtype=float)
    if solver_status == BOUND_STATUS:
        said = "stopped at an iterate that keeps every row at the margin of the optimum without the clearance rows"
    elif solver_status == PAIR_BOUND_STATUS:
        said = "stopped at an iterate that keeps every row at the most any posture on these faces reaches"
    else:
        said = "IPOPT converged" if solver_converged else "IPOPT did not converge"
    checks = [Check("solver", solver_status, None, bool(solver_converged), said)]

    excess = np.maximum(robot.lower - theta, theta - robot.upper)
    worst = int(np.argmax(excess))
    checks.append(Check("joint_limits", float(excess[worst]), tol.joint_limit_rad,
                        bool(excess[worst] <= tol.joint_limit_rad),
                        f"largest excursion beyond a limit, at joint {robot.joint_names[worst]}"))

    poses = robot.palm_poses(theta) if palm_poses is None else palm_poses
    for arm in robot.arms:
        T, F = poses[arm], faces[arm].T_world_face
        d = T[:3, 3] - F[:3, 3]
        plane = abs(float(F[:3, 2] @ d))
        checks.append(Check(f"contact_plane_{arm}", plane, tol.contact_m, plane <= tol.contact_m,
                            f"distance of the {arm} palm centre from face {faces[arm].name}'s plane [m]"))
        (f0, f1, f2), (t0, t1, t2) = F[:3, 2].tolist(), T[:3, 2].tolist()
        cosine = max(-1.0, min(1.0, f0 * t0 + f1 * t1 + f2 * t2))
        angle = math.atan2(math.hypot(f1 * t2 - f2 * t1, f2 * t0 - f0 * t2, f0 * t1 - f1 * t0), cosine)
        checks.append(Check(f"normal_{arm}", angle, tol.normal_rad, angle <= tol.normal_rad,
                            f"angle between the {arm} palm normal and the face's inward normal [rad]"))
        ex, ey = faces[arm].half_extents
        outside = max(abs(float(F[:3, 0] @ d)) - (ex - inset), abs(float(F[:3, 1] @ d)) - (ey - inset))
        checks.append(Check(f"inside_face_{arm}", outside, tol.contact_m, outside <= tol.contact_m,
                            f"how far the {arm} palm centre is beyond the face edge inset by {inset:.4g} m "
                            "(negative: inside) [m]"))

    # With a mass and the palms on their faces: the load's least squeeze is solved in the load's solver process (or
    # a worker thread) while the geometric checks run (a posture that fails one of them leaves it unread)
    started = None
    if all(c.passed for c in checks):
        started = load_started or start_carry_check(robot, problem, theta, poses)
    first, second = robot.arms
    # (the palm poses are pinocchio's, the radius and friction the validated problem's: not validated again)
    details = margin_details_unchecked(poses[first], poses[second], problem.palm_radius, problem.mu)
    checks.append(Check("closure_margin", details.margin, 0.0, details.margin > 0.0,
                        "exact closure margin [m]; > 0 is a force-closure grasp configuration"))
    is_fcgc, failed_step = fcgc_verdict_unchecked(poses[first], poses[second], problem.palm_radius, problem.mu)
    checks.append(Check("paper_algorithm", "FCGC" if is_fcgc else f"not FCGC (step {failed_step})",
                        None, bool(is_fcgc), "the paper's corrected 3-D algorithm (section 5.2.3)"))

    report = collisions.check(theta, problem, poses)
    checks.append(Check("collision_box", float(len(report.box_contacts)), 0.0, not report.box_contacts,
                        "robot geometries intersecting the box: " + (", ".join(report.box_contacts) or "none")))
    for kind, (name, what) in _ROBOT_CHECKS.items():
        contacts = report.contacts(kind)
        checks.append(Check(name, float(len(contacts)), 0.0, not contacts,
                            f"{what}: " + ("; ".join(c.label for c in contacts) or "none")))
    if obstacles.boxes or obstacles.table_height_m is not None:
        checks.append(Check("collision_obstacles", float(len(report.obstacle_contacts)), 0.0,
                            not report.obstacle_contacts, "robot geometries touching the table or an obstacle: "
                            + (", ".join(f"{a}/{b}" for a, b in report.obstacle_contacts) or "none")))

    report = VerificationReport(
        checks=tuple(checks),
        palm_poses=poses,
        margin=float(details.margin),
        critical_point=np.asarray(details.critical_point, dtype=float),
    )
    return carry_check(robot, problem, theta, report, started)  # with a mass: can the arms hold it (joint_effort)
