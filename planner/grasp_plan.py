"""The result of planning: :class:`GraspPlan` and the records it is made of.

A plan reports on itself: ``success`` (True only when the independent verification
passed), the exact margin and the bound of its face pair, the joint targets with their
URDF names, the palm poses and mounts, the solver's report, every verification check,
and every face-pair candidate with its outcome; ``summary()`` for people, ``to_dict()``
for machines (plain JSON types), ``raise_for_failure()`` for scripts.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from .candidates import Candidate
from .exceptions import SolverError, VerificationError
from .jsonable import plain_json
from .lazy_clearance import ClearanceUse
from .problem import GraspProblem
from .verification import VerificationReport


class PlanStatus(StrEnum):
    """The verdict of a plan."""

    VERIFIED = "verified"
    """A posture passed every verification check: the plan is a grasp."""
    NO_CANDIDATE = "no candidate"
    """Every face pair was proven hopeless before any solve (too narrow, out of reach, ...)."""
    NOT_VERIFIED = "not verified"
    """Face pairs were solved, and no posture passed verification."""
    TIME_BUDGET = "time budget"
    """The plan's time budget ran out before a posture passed verification (``PlannerOptions.time_budget_s``)."""

    @property
    def headline(self) -> str:
        """The verdict in a few words, for people (the start of a failed plan's reason)."""
        return _HEADLINES[self]


_HEADLINES = {
    PlanStatus.VERIFIED: "verified grasp",
    PlanStatus.NO_CANDIDATE: "no face pair can be grasped",
    PlanStatus.NOT_VERIFIED: "no candidate passed verification",
    PlanStatus.TIME_BUDGET: "the time budget ran out before a grasp verified",
}


@dataclass(frozen=True)
class SolverReport:
    """How the NLP solve behind a plan went.

    Attributes:
        status: IPOPT's return status.
        converged: Whether IPOPT reported convergence.
        iterations: IPOPT iterations of this solve.
        time_s: Wall time of this solve [s].
        seed: Which starting point it came from (``"start"``, ``"ik"`` or ``"rest"``).
        margin_lower_bound: The NLP's margin variable [m] (a lower bound, polygon rim).
        max_violation: Largest constraint violation at the solver's point [m or rad].
        clearance: How collision avoidance entered this solve (:class:`ClearanceUse`).
        clearance_detail: Why the clearance was not kept or not reached ("" otherwise).
        total_iterations: IPOPT iterations over every solve of the plan.
        total_solves: Number of NLP solves of the plan.
    """

    status: str
    converged: bool
    iterations: int
    time_s: float
    seed: str
    margin_lower_bound: float
    max_violation: float
    clearance: ClearanceUse
    clearance_detail: str
    total_iterations: int
    total_solves: int

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {k: plain_json(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class PalmMountInfo:
    """Where a palm sits on its arm: enough to recompute its pose from the joint targets.

    Attributes:
        parent_frame: Model frame (URDF link name, prefixed in two-copy setups).
        T_parent_palm: 4x4 transform from that frame to the palm frame.
    """

    parent_frame: str
    T_parent_palm: np.ndarray


@dataclass(frozen=True)
class GraspPlan:
    """The result of :func:`plan_grasp`.

    Attributes:
        success: True only if the posture passed every verification check.
        status: The verdict (:class:`PlanStatus`).
        reason: Why there is no verified grasp ("" on success).
        problem: The problem it was made from.
        robot: Where its robot came from: a built-in setup name or a setup file's path
            (``load_robot(plan.robot)`` rebuilds it).
        faces: Face of each arm (``{"left": "+y", "right": "-y"}``); empty if nothing was solved.
        margin: Exact closure margin [m] of the verified palm poses (> 0 for a grasp);
            None if nothing was solved.
        margin_bound: Best margin the chosen face pair admits (aligned palms) [m].
        required_friction: Smallest mu for which the palm poses form an FCGC (inf if none).
        q: Per arm, the joint vector [rad] / [m] in the setup's joint order.
        arm_joints: Per arm, the joint names (URDF, prefixed for two-copy setups) in the
            order of ``q[arm]``.
        joint_targets: Joint name (URDF, prefixed for two-copy setups) -> target [rad] / [m].
        palm_poses: Per arm, ``T_world_palm`` (4x4) from pinocchio's forward kinematics.
        palm_mounts: Per arm, the palm's parent frame and mount transform.
        solver: The solve behind the plan, or None if nothing was solved.
        verification: The verification of the plan's posture, or None.
        candidates: Every face-pair candidate and its outcome, in search order.
        time_s: Total planning time [s] (after the one-time build).
    """

    success: bool
    status: PlanStatus
    reason: str
    problem: GraspProblem
    robot: str
    faces: dict[str, str]
    margin: float | None
    margin_bound: float | None
    required_friction: float | None
    q: dict[str, np.ndarray]
    arm_joints: dict[str, tuple[str, ...]]
    joint_targets: dict[str, float]
    palm_poses: dict[str, np.ndarray]
    palm_mounts: dict[str, PalmMountInfo]
    solver: SolverReport | None
    verification: VerificationReport | None
    candidates: tuple[Candidate, ...]
    time_s: float

    def raise_for_failure(self) -> GraspPlan:
        """Return the plan if it succeeded; otherwise raise.

        Raises:
            SolverError: No solve converged (carries this plan as ``result``).
            VerificationError: A solve converged but its posture failed verification.
        """
        if self.success:
            return self
        if self.solver is None or not self.solver.converged:
            raise SolverError(f"no grasp found: {self.reason}",
                              status=None if self.solver is None else self.solver.status, result=self)
        raise VerificationError(f"no verified grasp: {self.reason}", result=self)

    def summary(self) -> str:
        """A readable multi-line report: verdict, faces, margin, joint targets, checks."""
        lines = []
        p = self.problem
        size = " x ".join(f"{s:.3f}" for s in p.box.size)
        where = ", ".join(f"{v:.3f}" for v in p.box.pose[:3, 3])
        lines.append(f"robot {self.robot}, mu {p.mu:g}, palm radius {p.palm_radius:.3f} m, "
                     f"box {size} m at ({where}) m")
        obstacles = p.obstacles
        if obstacles.table_height_m is not None or obstacles.boxes:
            table = "" if obstacles.table_height_m is None else f"table at z = {obstacles.table_height_m:g} m"
            boxes = f"{len(obstacles.boxes)} obstacle box(es)" if obstacles.boxes else ""
            lines.append("obstacles: " + ", ".join(t for t in (table, boxes) if t))
        if self.success:
            lines.append("VERIFIED GRASP: " + faces_label(self.faces))
        else:
            lines.append("NO VERIFIED GRASP: " + self.reason)
            if self.faces:
                lines.append("what the solver reached (NOT a grasp): " + faces_label(self.faces))
        if self.margin is not None:
            ratio = f", {100 * self.margin / self.margin_bound:.1f} % of it" if self.margin_bound else ""
            lines.append(f"  closure margin     {self.margin:.5f} m (best for this face pair "
                         f"{self.margin_bound:.5f} m{ratio})")
            lines.append(f"  required friction  {self.required_friction:.4g} (holds for any mu above it)")
        if self.solver is not None:
            s = self.solver
            lines.append(f"  solver             IPOPT {s.status}, {s.iterations} iterations, {1e3 * s.time_s:.1f} ms "
                         f"(seed {s.seed}; {s.total_solves} solve(s), {s.total_iterations} iterations in all)")
            detail = f" ({s.clearance_detail})" if s.clearance_detail else ""
            lines.append(f"  collision avoidance {s.clearance}{detail}")
        lines.append(f"  planning time      {1e3 * self.time_s:.1f} ms")
        if self.joint_targets:
            lines.append("joint targets [rad]:")
            for arm, names in self.arm_joints.items():
                lines.append(f"  {arm}: " + ", ".join(f"{n}={self.joint_targets[n]:+.4f}" for n in names))
        if self.verification is not None:
            lines.append("verification:")
            for c in self.verification.checks:
                value = c.value if isinstance(c.value, str) else f"{c.value:.3g}"
                tol = "" if c.tolerance is None else f" (tol {c.tolerance:g})"
                lines.append(f"  {'ok  ' if c.passed else 'FAIL'} {c.name:20s} {value}{tol}")
        lines.append("face pairs:")
        for c in self.candidates:
            margin = "" if c.margin is None else f", margin {c.margin:.4g} m"
            why = f": {c.reason}" if c.reason else ""
            lines.append(f"  {faces_label(c.faces)} (bound {c.bound_m:.4g} m): {c.outcome}{margin}{why}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain JSON types (lists, floats, strings; non-finite numbers become None)."""
        return {
            "success": self.success,
            "status": str(self.status),
            "reason": self.reason,
            "robot": self.robot,
            "problem": self.problem.to_dict(),
            "faces": dict(self.faces),
            "margin": plain_json(self.margin),
            "margin_bound": plain_json(self.margin_bound),
            "required_friction": plain_json(self.required_friction),
            "q": {arm: v.tolist() for arm, v in self.q.items()},
            "arm_joints": {arm: list(names) for arm, names in self.arm_joints.items()},
            "joint_targets": {k: float(v) for k, v in self.joint_targets.items()},
            "palm_poses": {arm: T.tolist() for arm, T in self.palm_poses.items()},
            "palm_mounts": {arm: {"parent_frame": m.parent_frame, "T_parent_palm": m.T_parent_palm.tolist()}
                            for arm, m in self.palm_mounts.items()},
            "solver": None if self.solver is None else self.solver.to_dict(),
            "verification": None if self.verification is None else self.verification.to_dict(),
            "candidates": [c.to_dict() for c in self.candidates],
            "time_s": self.time_s,
        }


def faces_label(faces: dict[str, str]) -> str:
    return ", ".join(f"{arm} on {face}" for arm, face in faces.items())
