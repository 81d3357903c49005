"""The result of planning a pick: :class:`PickPlan`, its stages, and the saved trajectory file.

A pick plan reports on itself like a grasp plan: ``success`` (True only when every stage
passed the independent verification, :mod:`planner.pick.verification`), the grasp it was
made from, each stage's timed joint trajectory with its checks, what was tried, and how
long each part took. ``summary()`` is for people, ``to_dict()`` for machines: its
``"stages"`` are ``{"name": ..., "trajectory": {...}}`` with ROS ``JointTrajectory`` fields
(:meth:`planner.pick.trajectory.JointTrajectory.to_dict`). :func:`load_pick` reads a saved
plan back as a :class:`SavedPick` (the problem, the robot, the parameters, the faces and
the trajectories: everything the verification needs) and :meth:`SavedPick.verify`
verifies it again from the file alone.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InputError, SolverError, VerificationError
from ..fields import Fields, read_document
from ..jsonable import plain_json
from ..problem import GraspProblem
from .stages import PickParameters, Stage
from .trajectory import JointTrajectory
from .verification import PickTolerances, PickVerification, StageReport, verify_pick

if TYPE_CHECKING:
    from ..grasp_plan import GraspPlan
    from .collisions import PickCollisions

FORMAT = "palmgrasp pick 1"
"""The ``format`` key of a saved pick."""


class PickStatus(StrEnum):
    """The verdict of a pick plan."""

    VERIFIED = "verified"
    """Every stage was planned and passed the verification."""
    NO_GRASP = "no grasp"
    """The grasp planner found no verified grasp to pick the box with."""
    STAGE_FAILED = "stage failed"
    """A stage could not be planned, or failed the verification (``failed_stage`` says which)."""


@dataclass(frozen=True)
class StagePlan:
    """One stage of a pick.

    Attributes:
        stage: Which stage.
        trajectory: Its timed joint trajectory (both arms), or None when it could not be planned.
        verification: Its verification report, or None when it was not verified.
        reason: Why it failed ("" when it passed).
        info: What was chosen for it, for people and tools (the reach's engine, the approach's
            standoff, the squeeze's depth, ...).
    """

    stage: Stage
    trajectory: JointTrajectory | None
    verification: StageReport | None
    reason: str = ""
    info: Mapping[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """Planned and verified."""
        return self.trajectory is not None and self.verification is not None and self.verification.passed

    def to_dict(self) -> dict[str, Any]:
        """``{"name", "trajectory", "verified", "reason", "info", "checks"}`` in plain JSON types."""
        return {"name": str(self.stage),
                "trajectory": None if self.trajectory is None else self.trajectory.to_dict(),
                "verified": self.success, "reason": self.reason,
                "duration_s": None if self.trajectory is None else self.trajectory.duration_s,
                "info": {k: plain_json(v) for k, v in self.info.items()},
                "checks": [] if self.verification is None else [c.to_dict() for c in self.verification.checks]}


@dataclass(frozen=True)
class PickPlan:
    """The result of :meth:`planner.plan.GraspPlanner.plan_pick` / :func:`planner.pick.plan_pick`.

    Attributes:
        success: Every stage planned and verified.
        status: The verdict.
        reason: Why it failed ("" on success): the failed stage and its reason.
        problem: The problem it was made from.
        robot: Where its robot came from (a built-in name or a setup file path).
        parameters: The standoff, squeeze, lift, hold or retreat.
        grasp: The grasp plan it started from (the planner's own, for the problem).
        faces: The face each arm's palm holds (``{}`` when there is no grasp).
        contact_poses: Per arm, the palm's pose on its face during the pick (4x4); the
            grasp's own, or the grasp moved along the faces and turned about the normals
            for the arms to reach (the same margin); ``{}`` when there is none.
        margin: Exact closure margin [m] of the contacts through the lift (its smallest at the samples), or None.
        q_start: The start posture (joint vector).
        stages: The stages, in order: every stage on success; on failure, those before the
            failed one and the failed one itself.
        failed_stage: The first stage that failed, or None.
        attempts: What was tried, in order, for people.
        timings_s: Wall time of each part of the planning [s] (``grasp``, ``straight``,
            ``reach``, ``timing``, ``verification``, ``total``).
    """

    success: bool
    status: PickStatus
    reason: str
    problem: GraspProblem
    robot: str
    parameters: PickParameters
    grasp: GraspPlan
    faces: dict[str, str]
    contact_poses: dict[str, np.ndarray]
    margin: float | None
    q_start: np.ndarray
    stages: tuple[StagePlan, ...]
    failed_stage: Stage | None
    attempts: tuple[str, ...]
    timings_s: dict[str, float]

    @property
    def time_s(self) -> float:
        """Total planning time [s] (the grasp included)."""
        return self.timings_s.get("total", 0.0)

    @property
    def duration_s(self) -> float:
        """How long the pick takes to execute [s]: the stages' durations, added."""
        return sum(s.trajectory.duration_s for s in self.stages if s.trajectory is not None)

    def stage(self, stage: Stage | str) -> StagePlan:
        """The stage called ``stage`` (KeyError if the plan has none)."""
        for s in self.stages:
            if s.stage == Stage(stage):
                return s
        raise KeyError(str(stage))

    @property
    def trajectories(self) -> dict[Stage, JointTrajectory]:
        """Each planned stage's trajectory."""
        return {s.stage: s.trajectory for s in self.stages if s.trajectory is not None}

    def raise_for_failure(self) -> PickPlan:
        """Return the plan if it succeeded; otherwise raise.

        Raises:
            SolverError: No grasp, or a stage could not be planned (carries this plan as ``result``).
            VerificationError: A planned stage failed the verification.
        """
        if self.success:
            return self
        failed = self.stages[-1] if self.stages else None
        if failed is not None and failed.trajectory is not None:
            raise VerificationError(f"pick not verified: {self.reason}", result=self)
        raise SolverError(f"no pick: {self.reason}", result=self)

    def summary(self) -> str:
        """A readable multi-line report: the verdict, the grasp, each stage with its duration and checks."""
        p = self.problem
        lines = [f"robot {self.robot}, mu {p.mu:g}, palm radius {p.palm_radius:.3f} m, box "
                 f"{' x '.join(f'{s:.3f}' for s in p.box.size)} m at "
                 f"({', '.join(f'{v:.3f}' for v in p.box.pose[:3, 3])}) m"]
        pp = self.parameters
        lines.append(f"standoff {100 * pp.standoff_m:.1f} cm (at least {100 * pp.min_standoff_m:.1f}), squeeze "
                     f"{1000 * pp.squeeze_m:.1f} mm, lift {100 * pp.lift_m:.1f} cm, then "
                     + ("place and retreat" if pp.retreat else f"hold {pp.hold_s:g} s"))
        lines.append("VERIFIED PICK" if self.success else "NO VERIFIED PICK: " + self.reason)
        if self.faces:
            margin = "" if self.margin is None else f", closure margin of the contacts {self.margin:.5f} m"
            lines.append("grasp: " + ", ".join(f"{arm} on {face}" for arm, face in self.faces.items()) + margin)
        for s in self.stages:
            head = f"  {'ok  ' if s.success else 'FAIL'} {s.stage!s:9s}"
            if s.trajectory is not None:
                head += f" {s.trajectory.duration_s:6.2f} s, {len(s.trajectory):3d} points"
            info = ", ".join(f"{k} {_show(v)}" for k, v in s.info.items())
            lines.append(head + (f" ({info})" if info else ""))
            if s.reason:
                lines.append(f"       {s.reason}")
        if self.stages:
            lines.append(f"duration {self.duration_s:.2f} s")
        lines.append("planning time " + ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in self.timings_s.items()))
        if not self.success and self.attempts:
            lines.append("tried: " + "; ".join(self.attempts))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; ``["stages"]`` is the list of ``{"name", "trajectory", ...}`` (module docstring)."""
        return {
            "format": FORMAT,
            "success": self.success,
            "status": str(self.status),
            "reason": self.reason,
            "robot": self.robot,
            "problem": self.problem.to_dict(),
            "parameters": self.parameters.to_dict(),
            "faces": dict(self.faces),
            "contact_poses": {arm: T.tolist() for arm, T in self.contact_poses.items()},
            "margin": plain_json(self.margin),
            "q_start": self.q_start.tolist(),
            "failed_stage": None if self.failed_stage is None else str(self.failed_stage),
            "stages": [s.to_dict() for s in self.stages],
            "attempts": list(self.attempts),
            "timings_s": dict(self.timings_s),
            "grasp": self.grasp.to_dict(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as a JSON document."""
        return json.dumps(self.to_dict(), indent=1) + "\n"

    def save(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_json` to ``path`` (read it back with :func:`load_pick`)."""
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.to_json())


def _show(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class SavedPick:
    """A saved pick read back by :func:`load_pick`: what its verification needs, from the file alone.

    Attributes:
        problem: The problem.
        robot: Where its robot came from (``load_robot(saved.robot)``).
        parameters: The pick's parameters.
        faces: The face each arm's palm holds.
        q_start: The start posture.
        stages: Each stage with its trajectory, in order (stages without one are left out).
        success: What the file says about itself (the verdict of the run that wrote it).
        source: The file.
        reason: Why that run failed, as the file says ("" on success).
        contact_poses: Per arm, the palm's pose on its face (4x4), as :attr:`PickPlan.contact_poses`.
    """

    problem: GraspProblem
    robot: str
    parameters: PickParameters
    faces: dict[str, str]
    q_start: np.ndarray
    stages: tuple[tuple[Stage, JointTrajectory], ...]
    success: bool
    source: str = ""
    reason: str = ""
    contact_poses: dict[str, np.ndarray] = field(default_factory=dict)

    def trajectory(self, stage: Stage | str) -> JointTrajectory:
        """The trajectory of ``stage`` (KeyError if the file has none)."""
        for s, traj in self.stages:
            if s == Stage(stage):
                return traj
        raise KeyError(str(stage))

    def verify(self, collisions: PickCollisions | None = None, tolerances: PickTolerances | None = None
               ) -> PickVerification:
        """Verify the saved trajectories again (:func:`planner.pick.verification.verify_pick`)."""
        from ..robot_model import load_robot
        from .collisions import PickCollisions

        robot = load_robot(self.robot)
        collisions = collisions or PickCollisions(robot)
        return verify_pick(robot, self.problem, self.faces, self.parameters, self.stages, collisions,
                           q_start=self.q_start, tolerances=tolerances)


def load_pick(path: str | os.PathLike) -> SavedPick:
    """Read a pick saved by :meth:`PickPlan.save` (or ``palmgrasp pick --save``).

    Raises:
        InputError: The file is missing, not JSON, or not a saved pick (the message names the key).
    """
    data = read_document(path, what="saved pick")
    doc = Fields(data, path)
    if doc.string("format", "") != FORMAT:
        raise InputError(f"{path}: format", f"expected {FORMAT!r} (a file written by PickPlan.save), "
                                             f"got {doc.raw('format', None)!r}")
    problem = GraspProblem.from_dict(doc.raw("problem"), where=f"{path}: problem")
    params = doc.table("parameters")
    parameters = PickParameters(standoff_m=params.number("standoff_m"), min_standoff_m=params.number("min_standoff_m"),
                                squeeze_m=params.number("squeeze_m"), lift_m=params.number("lift_m"),
                                retreat=params.boolean("retreat"), hold_s=params.number("hold_s"))
    stages = []
    for k, entry in enumerate(doc.tables("stages")):
        name = entry.choice("name", [s.value for s in Stage])
        if entry.raw("trajectory", None) is not None:
            stages.append((Stage(name), JointTrajectory.from_dict(entry.raw("trajectory"),
                                                                  where=f"{path}: stages[{k}].trajectory")))
    faces = doc.table("faces")
    contact = doc.table("contact_poses", {})
    return SavedPick(problem=problem, robot=doc.string("robot"), parameters=parameters,
                     faces={arm: faces.string(arm) for arm in faces}, q_start=np.array(doc.vector("q_start")),
                     stages=tuple(stages), success=doc.boolean("success"), source=os.fspath(path),
                     reason=doc.string("reason", "", allow_empty=True),
                     contact_poses={arm: np.array(contact.matrix(arm, 4, 4)) for arm in contact})
