"""The result of planning: :class:`GraspPlan` and the records it is made of.

A plan reports on itself: ``success`` (True only when the independent verification
passed), the exact margin and the bound of its face pair, the joint targets with their
URDF names, the palm poses and mounts, the solver's report, every verification check,
and every face-pair candidate with its outcome; ``summary()`` for people, ``to_dict()``
for machines (plain JSON types), ``raise_for_failure()`` for scripts.

A plan is also a file: ``to_dict()`` (what ``palmgrasp plan --json`` prints) carries a
``format_version`` and the palmgrasp version that wrote it, and :meth:`GraspPlan.from_dict`
/ :func:`load_plan` read it back, so that ``palmgrasp verify PLAN.json`` can check it again
later or on another machine (:mod:`planner.commands.verify`).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from .box import FACE_NAMES
from .candidates import Candidate, CandidateOutcome
from .deferred import Deferred
from .exceptions import InputError, SolverError, VerificationError
from .fields import Fields, read_document
from .geometry.margin import required_friction
from .jsonable import plain_json
from .lazy_clearance import ClearanceUse
from .load.analysis import LoadAnalysis, load_from_fields
from .problem import GraspProblem
from .transforms import as_transform
from .verification import Tolerances, VerificationReport

if TYPE_CHECKING:
    from .robot_model import RobotModel

PLAN_FORMAT_VERSION = 1
"""Version of the plan file format (:meth:`GraspPlan.to_dict`); this palmgrasp reads versions up to it."""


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
        status: IPOPT's return status, or the planner's own stop (:data:`planner.nlp.BOUND_STATUS`,
            :data:`planner.nlp.PAIR_BOUND_STATUS`, :data:`planner.nlp.CAP_STATUS`,
            :data:`planner.nlp.STALL_STATUS`), or ``"Aligned_Face_IK"`` for a posture that needed no NLP.
        converged: Whether the solve converged (:data:`planner.nlp.CONVERGED_STATUSES`).
        iterations: IPOPT iterations of this solve.
        time_s: Wall time of this solve [s].
        seed: Which starting point it came from (``"start"``, ``"ik"``, ``"rest"``, ...; ``"branch_<i>_<j>"``:
            the branch search's combination of the first arm's i-th and the second's j-th branch,
            :mod:`planner.branches`; ``"offset_<k>_<i>_<j>"``: the same at its k-th off-centre target).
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

    @classmethod
    def from_dict(cls, fields: Fields) -> SolverReport:
        """The report :meth:`to_dict` wrote (errors name the key path of ``fields``)."""
        fields.allowed(_SOLVER_KEYS)
        return cls(status=fields.string("status"), converged=fields.boolean("converged"),
                   iterations=fields.integer("iterations", minimum=0), time_s=fields.number("time_s", nonnegative=True),
                   seed=fields.string("seed"), margin_lower_bound=_number_or_nan(fields, "margin_lower_bound"),
                   max_violation=_number_or_nan(fields, "max_violation"),
                   clearance=ClearanceUse(fields.choice("clearance", [str(c) for c in ClearanceUse])),
                   clearance_detail=fields.string("clearance_detail", allow_empty=True),
                   total_iterations=fields.integer("total_iterations", minimum=0),
                   total_solves=fields.integer("total_solves", minimum=0))


_SOLVER_KEYS = ("status", "converged", "iterations", "time_s", "seed", "margin_lower_bound", "max_violation",
                "clearance", "clearance_detail", "total_iterations", "total_solves")


def _number_or_nan(fields: Fields, key: str) -> float:
    """A number, or NaN where :func:`planner.jsonable.plain_json` wrote a non-finite one as null."""
    return math.nan if fields.raw(key) is None else fields.number(key)


@dataclass(frozen=True)
class PalmMountInfo:
    """Where a palm sits on its arm: enough to recompute its pose from the joint targets.

    Attributes:
        parent_frame: Model frame (URDF link name, prefixed in two-copy setups).
        T_parent_palm: 4x4 transform from that frame to the palm frame.
    """

    parent_frame: str
    T_parent_palm: np.ndarray


def deferred_friction(T1: np.ndarray, T2: np.ndarray, palm_radius_m: float) -> Deferred[float]:
    """The required friction of two palm poses (:func:`planner.required_friction`), computed when first read.

    A planner's plan holds one: the value takes two exact margin evaluations, about 0.3 ms, a sixth of a warm
    re-plan, and a loop that tracks a box and reads only the joint targets does not need it.
    """
    return Deferred(functools.partial(required_friction, T1, T2, float(palm_radius_m)))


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
        friction: The required friction (a number, None if nothing was solved), or what computes it when first
            read (a :class:`~planner.deferred.Deferred`: a planner's plan, :func:`deferred_friction`). Read it as
            :attr:`required_friction`.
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
        load: When the problem gives a mass, the load analysis of the plan's posture
            (:class:`~planner.load.LoadAnalysis`: squeeze per palm, contact wrenches, joint
            torques and their use of the effort limits, payload); None otherwise, or when no
            posture passed the geometric checks.
        search: What the search learned that a warm re-plan re-uses
            (:class:`planner.plan.SearchMemo`; ``GraspPlanner.plan(..., warm_start=plan)``).
            Not saved (:meth:`to_dict` leaves it out: a loaded plan has None), not compared.
    """

    success: bool
    status: PlanStatus
    reason: str
    problem: GraspProblem
    robot: str
    faces: dict[str, str]
    margin: float | None
    margin_bound: float | None
    friction: float | Deferred[float] | None = field(compare=False, repr=False)
    q: dict[str, np.ndarray]
    arm_joints: dict[str, tuple[str, ...]]
    joint_targets: dict[str, float]
    palm_poses: dict[str, np.ndarray]
    palm_mounts: dict[str, PalmMountInfo]
    solver: SolverReport | None
    verification: VerificationReport | None
    candidates: tuple[Candidate, ...]
    time_s: float
    load: LoadAnalysis | None = None
    search: Any = field(default=None, compare=False, repr=False)

    @property
    def required_friction(self) -> float | None:
        """Smallest mu for which the palm poses form an FCGC (inf if none; None if nothing was solved): the plan
        holds for any friction above it. A planner's plan computes it when first read (:func:`deferred_friction`)."""
        f = self.friction
        return f.get() if isinstance(f, Deferred) else f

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

    def verify(self, robot: str | os.PathLike | RobotModel | None = None,
               tolerances: Tolerances | None = None) -> VerificationReport:
        """Run the whole verification again on this plan, from its joint targets alone.

        The robot is rebuilt from where the plan says it came from (:attr:`robot`), or taken
        from ``robot`` (a setup moved to another machine, or changed since); the joint vector
        is read from :attr:`joint_targets` by the robot's joint names; the palm poses, the
        margin and every collision are computed again (pinocchio, coal), as for a new plan.
        The ``solver`` check repeats the recorded solver status.

        Raises:
            InputError: The plan holds no joint targets or faces, or its joint targets or
                arms are not the robot's (the message names them).
            RobotError: The robot cannot be loaded.
        """
        from .collision import CollisionChecker
        from .robot_model import RobotModel, load_robot
        from .verification import verify_grasp

        model = robot if isinstance(robot, RobotModel) else load_robot(self.robot if robot is None else robot)
        if not self.joint_targets or not self.faces:
            raise InputError("joint_targets", f"the plan holds no posture to verify ({self.status.headline})")
        missing = [n for n in model.joint_names if n not in self.joint_targets]
        extra = sorted(set(self.joint_targets) - set(model.joint_names))
        if missing or extra:
            raise InputError("joint_targets", f"are not those of robot {model.source!r}: "
                                              + "; ".join(part for part in (
                                                  f"missing {', '.join(missing)}" if missing else "",
                                                  f"unknown {', '.join(extra)}" if extra else "") if part))
        if set(self.faces) != set(model.arms):
            raise InputError("faces", f"name the arms {sorted(self.faces)}; robot {model.source!r} has "
                                      f"{list(model.arms)}")
        theta = np.array([self.joint_targets[n] for n in model.joint_names])
        status, converged = ((self.solver.status, self.solver.converged) if self.solver is not None
                             else ("not recorded", False))
        return verify_grasp(model, self.problem, self.faces, theta, status, converged, CollisionChecker(model),
                            tolerances)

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
        if self.load is not None:
            lines += self.load.summary_lines()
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
        """Plain JSON types (lists, floats, strings; non-finite numbers become None), with the file
        format's version and the palmgrasp version; :meth:`from_dict` and :func:`load_plan` read it."""
        from . import __version__

        return {
            "format_version": PLAN_FORMAT_VERSION,
            "palmgrasp_version": __version__,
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
            "load": None if self.load is None else self.load.to_dict(),
        }


    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "plan") -> GraspPlan:
        """Read a plan that :meth:`to_dict` wrote (``palmgrasp plan --json``).

        Everything is read back as written (``required_friction`` null is infinite where the
        plan has palm poses); nothing is recomputed: :mod:`planner.commands.verify` re-checks.

        Args:
            data: The parsed document.
            where: What to call it in error messages (a file path).

        Raises:
            InputError: Not a plan, a newer format, or a key missing, unknown or malformed
                (the message names ``where`` and the key).
        """
        doc = Fields(data, where)
        if "format_version" not in doc:
            raise doc.error("format_version", "missing: not a palmgrasp plan (GraspPlan.to_dict writes it)")
        version = doc.integer("format_version", minimum=1)
        if version > PLAN_FORMAT_VERSION:
            raise doc.error("format_version", f"{version} is newer than this palmgrasp reads "
                                              f"({PLAN_FORMAT_VERSION}); upgrade palmgrasp")
        doc.allowed(_PLAN_KEYS)
        arms = doc.table("arm_joints")
        arm_joints = {arm: arms.names(arm) for arm in arms}
        q_fields = doc.table("q")
        q = {arm: np.array(q_fields.vector(arm, len(arm_joints.get(arm, ())))) for arm in q_fields}
        if q and set(q) != set(arm_joints):
            raise doc.error("q", f"must have the arms of arm_joints ({', '.join(arm_joints)}), got {', '.join(q)}")
        targets = doc.table("joint_targets")
        joint_targets = {name: targets.number(name) for name in targets}
        poses_fields = doc.table("palm_poses")
        palm_poses = {arm: poses_fields.validate(arm, as_transform, poses_fields.matrix(arm, 4, 4))
                      for arm in poses_fields}
        mounts_fields = doc.table("palm_mounts")
        mounts = {}
        for arm in mounts_fields:
            m = mounts_fields.table(arm).allowed(("parent_frame", "T_parent_palm"))
            mounts[arm] = PalmMountInfo(m.string("parent_frame"),
                                        m.validate("T_parent_palm", as_transform, m.matrix("T_parent_palm", 4, 4)))
        faces_fields = doc.table("faces")
        faces = {arm: faces_fields.choice(arm, FACE_NAMES) for arm in faces_fields}
        solver = None if doc.raw("solver") is None else SolverReport.from_dict(doc.table("solver"))
        verification = (None if doc.raw("verification") is None else
                        VerificationReport.from_dict(doc.table("verification"), palm_poses))
        friction = doc.raw("required_friction")
        return cls(
            success=doc.boolean("success"),
            status=PlanStatus(doc.choice("status", [str(s) for s in PlanStatus])),
            reason=doc.string("reason", allow_empty=True),
            problem=GraspProblem.from_dict(doc.raw("problem"), where=f"{where}: problem"),
            robot=doc.string("robot"),
            faces=faces,
            margin=None if doc.raw("margin") is None else doc.number("margin"),
            margin_bound=None if doc.raw("margin_bound") is None else doc.number("margin_bound"),
            friction=(None if friction is None and not palm_poses else math.inf if friction is None
                      else doc.number("required_friction", nonnegative=True)),
            q=q, arm_joints=arm_joints, joint_targets=joint_targets, palm_poses=palm_poses, palm_mounts=mounts,
            solver=solver, verification=verification,
            candidates=tuple(_candidate(c) for c in doc.tables("candidates")),
            time_s=doc.number("time_s", nonnegative=True),
            load=None if doc.raw("load", None) is None else load_from_fields(doc.table("load")),
        )


_PLAN_KEYS = ("format_version", "palmgrasp_version", "success", "status", "reason", "robot", "problem", "faces",
              "margin", "margin_bound", "required_friction", "q", "arm_joints", "joint_targets", "palm_poses",
              "palm_mounts", "solver", "verification", "candidates", "time_s", "load")


def _candidate(fields: Fields) -> Candidate:
    """A candidate as :meth:`planner.candidates.Candidate.to_dict` wrote it."""
    fields.allowed(("faces", "width_m", "bound_m", "outcome", "reason", "margin"))
    faces = fields.table("faces")
    return Candidate(faces={arm: faces.choice(arm, FACE_NAMES) for arm in faces},
                     width_m=fields.number("width_m", nonnegative=True), bound_m=fields.number("bound_m"),
                     outcome=CandidateOutcome(fields.choice("outcome", [str(o) for o in CandidateOutcome])),
                     reason=fields.string("reason", "", allow_empty=True),
                     margin=None if fields.raw("margin", None) is None else fields.number("margin"))


def load_plan(path: str | os.PathLike) -> GraspPlan:
    """Read a plan file (the JSON of ``palmgrasp plan --json`` or :meth:`GraspPlan.to_dict`).

    Raises:
        InputError: Missing or unreadable file, not JSON/TOML, or not a plan (see
            :meth:`GraspPlan.from_dict`).
    """
    return GraspPlan.from_dict(read_document(path, what="plan file"), where=os.fspath(path))


def faces_label(faces: dict[str, str]) -> str:
    return ", ".join(f"{arm} on {face}" for arm, face in faces.items())
