"""Plan a pick: from a verified grasp to timed, verified joint trajectories of every stage.

:class:`PickPlanner` is built once per grasp planner (its palm pose terms, placement NLPs,
collision queries and reach planner); :meth:`PickPlanner.plan` then, for a problem:

1. plans the grasp (:meth:`planner.plan.GraspPlanner.plan`); no verified grasp, no pick;
2. plans the straight stages from it (:mod:`planner.pick.straight`: approach, squeeze, lift;
   the grasp placed anew along the faces when the arms cannot make them from the grasp's
   own posture);
3. plans the reach from the start posture to the pre-grasp (:mod:`planner.pick.motion`);
4. times every stage (:mod:`planner.pick.timing`; hold: the lifted posture held; place and
   retreat: the lift, squeeze and approach backwards);
5. verifies the whole pick from the trajectories (:mod:`planner.pick.verification`).

When a stage cannot be made, or the pick fails its verification, the same grasp is placed
anew; then the grasp of the same faces planned for the box where the lift ends, its palms
brought down by the lift (:meth:`StraightStagePlanner.plan_from_above`: a posture that makes
the lift by construction, and often another arm configuration for the reach); then the next
face pair the grasp search verified (then the next one it did not need, planned with its
faces forced), up to :attr:`PickOptions.face_pairs` pairs. Every pick ends in a grasp of the
lifted box: when none of the pairs tried has one, the reason says the lift is impossible.
The plan names the first stage that failed with its reason and keeps the stages before it.
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..box import Box
from ..exceptions import InputError
from ..extras import require
from ..problem import GraspProblem
from .cartesian import PalmPath, PalmPoseTerms
from .collisions import PickCollisions
from .motion import ReachOptions, ReachPlanner
from .pick_plan import PickPlan, PickStatus, StagePlan
from .stages import PickParameters, Stage
from .straight import StraightStagePlanner, StraightStages
from .timing import concatenate, time_path, time_segments
from .trajectory import JointTrajectory
from .verification import PickTolerances, PickVerifier

if TYPE_CHECKING:
    from ..grasp_plan import GraspPlan
    from ..plan import GraspPlanner


@dataclass(frozen=True)
class PickOptions:
    """Options of :class:`PickPlanner`.

    Attributes:
        reach: How the reach is planned.
        tolerances: The verification's tolerances and sampling.
        face_pairs: How many face pairs (with their arm assignment) to try, the grasp's first.
    """

    reach: ReachOptions = field(default_factory=ReachOptions)
    tolerances: PickTolerances = field(default_factory=PickTolerances)
    face_pairs: int = 3


_PLANNERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def pick_planner(grasp_planner: GraspPlanner, options: PickOptions | None = None) -> PickPlanner:
    """The :class:`PickPlanner` of ``grasp_planner`` (built on first use and kept with it)."""
    options = options or PickOptions()
    held = _PLANNERS.get(grasp_planner)
    if held is None or held.options != options:
        held = PickPlanner(grasp_planner, options)
        _PLANNERS[grasp_planner] = held
    return held


class PickPlanner:
    """Plans picks for one robot (see the module docstring).

    Args:
        grasp_planner: The grasp planner of the robot (its grasps, NLPs and collision checker).
        options: Pick options.

    Raises:
        MissingExtraError: toppra or OMPL is not installed (the ``motion`` extra).
    """

    def __init__(self, grasp_planner: GraspPlanner, options: PickOptions | None = None) -> None:
        for module in ("toppra", "ompl"):  # the timing of every stage, the planned reach: one line if missing
            require(module, "planning a pick (palmgrasp pick, planner.pick)")
        self.grasp_planner = grasp_planner
        self.robot = grasp_planner.robot
        self.options = options or PickOptions()
        self.terms = PalmPoseTerms(self.robot)
        self.straight = StraightStagePlanner(self.terms)
        self.collisions = PickCollisions(self.robot, grasp_planner.collisions)
        self.reach = ReachPlanner(self.collisions, self.options.reach)

    def plan(self, problem: GraspProblem, *, q_start: Mapping[str, Any] | None = None,
             params: PickParameters | None = None, grasp: GraspPlan | None = None) -> PickPlan:
        """Plan a pick of ``problem`` from ``q_start`` (default: the robot's home posture).

        Args:
            problem: The problem.
            q_start: The start posture ``{arm: joint vector}`` (setup joint order).
            params: The pick's parameters (defaults: :class:`PickParameters`).
            grasp: The grasp to start from (default: the grasp planner's plan of ``problem``).

        Raises:
            InputError: ``problem`` is not a problem or is for another robot, ``q_start`` is
                malformed or outside the joint limits, ``params`` is not :class:`PickParameters`.
        """
        t0 = time.perf_counter()
        robot = self.robot
        params = params if params is not None else PickParameters()
        if not isinstance(params, PickParameters):
            raise InputError("params", f"expected planner.pick.PickParameters, got {type(params).__name__}")
        if not isinstance(problem, GraspProblem):
            raise InputError("problem", f"expected a planner.GraspProblem, got {type(problem).__name__}")
        problem = problem.for_robot(robot)  # one palm: every stage reads this radius
        start = robot.home.copy() if q_start is None else robot.joint_vector(q_start, field="q_start",
                                                                              limit_tolerance=0.0)
        timings = {"grasp": 0.0, "straight": 0.0, "reach": 0.0, "timing": 0.0, "verification": 0.0}
        tic = time.perf_counter()
        if grasp is None:
            grasp = self.grasp_planner.plan(problem)
        timings["grasp"] += time.perf_counter() - tic
        common = dict(problem=problem, robot=robot.source, parameters=params, grasp=grasp, q_start=start)
        if not grasp.success:
            timings["total"] = time.perf_counter() - t0
            return PickPlan(success=False, status=PickStatus.NO_GRASP, reason=f"no verified grasp: {grasp.reason}",
                            faces={}, contact_poses={}, margin=None, stages=(), failed_stage=None, attempts=(),
                            timings_s=timings, **common)
        attempts: list[str] = []
        best = None
        pairs: list[str] = []  # the face pairs tried
        unliftable: list[str] = []  # those whose box, lifted, has no verified grasp
        for candidate in self._grasps(problem, grasp, timings):
            pairs.append(", ".join(f"{arm} on {face}" for arm, face in candidate.faces.items()))
            outcome = self._attempt(problem, candidate, start, params, timings, attempts)
            if not outcome.success and outcome.own_posture:
                # The stages from the grasp's own posture failed (a pre-grasp or a lift in collision, say):
                # the same grasp placed anew moves the arms elsewhere.
                placed = self._attempt(problem, candidate, start, params, timings, attempts, own_posture=False)
                if placed.success or _progress(placed) > _progress(outcome):
                    outcome = placed
            if not outcome.success:
                # The grasp of the lifted box, brought down by the lift: a posture that can lift (and
                # another arm configuration for the approach and the reach).
                above = self._from_above(problem, candidate, params, timings, attempts)
                if above is None:
                    unliftable.append(pairs[-1])
                else:
                    lowered = self._attempt(problem, candidate, start, params, timings, attempts, above=above)
                    if lowered.success or _progress(lowered) >= _progress(outcome):
                        outcome = lowered
            if outcome.success:
                best = outcome
                break
            if best is None or _progress(outcome) > _progress(best):
                best = outcome
        timings["total"] = time.perf_counter() - t0
        if best is None:  # no other face pair had a grasp either
            best = _Outcome(False, grasp, {}, None, (), Stage.APPROACH, "no face pair could be tried")
        reason = "" if best.success else f"{best.failed_stage}: {best.reason}"
        if not best.success and unliftable == pairs:
            reason += (f"; the box lifted {100 * params.lift_m:.1f} cm has no verified grasp on the face pair(s) "
                       f"tried ({'; '.join(pairs)}): the lift is most likely beyond the arms' reach")
        return PickPlan(success=best.success, status=PickStatus.VERIFIED if best.success else PickStatus.STAGE_FAILED,
                        reason=reason, faces=dict(best.grasp.faces), contact_poses=best.contact_poses,
                        margin=best.margin, stages=best.stages, failed_stage=best.failed_stage,
                        attempts=tuple(attempts), timings_s=timings, **{**common, "grasp": best.grasp})

    # ----------------------------------------------------------------------------------

    def _grasps(self, problem: GraspProblem, grasp: GraspPlan, timings: dict[str, float]):
        """The grasp, then grasps of the other face pairs with a bound > 0, best bound first."""
        yield grasp
        tried = 1
        others = sorted((c for c in grasp.candidates if c.bound_m > 0.0 and dict(c.faces) != dict(grasp.faces)),
                        key=lambda c: -c.bound_m)
        for candidate in others:
            if tried >= self.options.face_pairs:
                return
            tic = time.perf_counter()
            other = self.grasp_planner.plan(dataclasses.replace(problem, faces=dict(candidate.faces)))
            timings["grasp"] += time.perf_counter() - tic
            if other.success:
                tried += 1
                yield other

    def _from_above(self, problem: GraspProblem, grasp: GraspPlan, params: PickParameters,
                    timings: dict[str, float], attempts: list[str]) -> np.ndarray | None:
        """A grasp of ``grasp``'s faces planned for the box where the lift ends (its joint vector),
        or None (with why in ``attempts``) when the lifted box has no verified grasp on them. Every
        lift ends in such a grasp: without one on any face pair, no pick lifts the box ``lift_m``."""
        pose = problem.box.pose.copy()
        pose[:3, 3] += params.lift_vector
        tic = time.perf_counter()
        up = self.grasp_planner.plan(dataclasses.replace(problem, box=Box(problem.box.size, pose),
                                                         faces=dict(grasp.faces)))
        timings["grasp"] += time.perf_counter() - tic
        if not up.success:
            label = ", ".join(f"{arm} on {face}" for arm, face in grasp.faces.items())
            attempts.append(f"{label} (from above): no verified grasp of the box lifted {100 * params.lift_m:.1f} cm "
                            f"({up.reason})")
            return None
        return self.robot.joint_vector(dict(up.q))

    def _attempt(self, problem: GraspProblem, grasp: GraspPlan, start: np.ndarray, params: PickParameters,
                 timings: dict[str, float], attempts: list[str], own_posture: bool = True,
                 above: np.ndarray | None = None) -> _Outcome:
        """The whole pick on one grasp: straight stages, reach, timing, verification (``own_posture``:
        see :meth:`StraightStagePlanner.plan`; ``above``: a grasp of the faces' lifted box, the stages
        from it by :meth:`StraightStagePlanner.plan_from_above`)."""
        robot = self.robot
        label = ", ".join(f"{arm} on {face}" for arm, face in grasp.faces.items())
        tic = time.perf_counter()
        theta = robot.joint_vector(dict(grasp.q))
        def clear(paths) -> str:
            """A few postures of the approach (the pre-grasp, the reach's goal, first) and of the lift (the
            carried box included) must not collide."""
            approach, _, lift = paths
            for k in _looks(approach):
                why = self.collisions.contacts(approach.thetas[k], problem, palms_vs_box=k == 0)
                if why:
                    where = "the pre-grasp posture" if k == 0 else "the approach"
                    return f"{where} collides ({', '.join(why)})"
            first = robot.arms[0]
            T_palm_box = np.linalg.inv(robot.palm_poses(lift.thetas[0])[first]) @ problem.box.pose
            for k in _looks(lift):
                poses = robot.palm_poses(lift.thetas[k])
                why = self.collisions.contacts(lift.thetas[k], problem, box_pose=poses[first] @ T_palm_box,
                                               palm_poses=poses)
                if why:
                    return f"the lift collides ({', '.join(why)})"
            return ""

        face = problem.box.face(grasp.faces[robot.arms[0]])
        if above is None:
            straight = self.straight.plan(theta, face, problem.inset_m, params, own_posture=own_posture, check=clear)
        else:
            straight = self.straight.plan_from_above(above, face, problem.inset_m, params, check=clear)
        timings["straight"] += time.perf_counter() - tic
        if above is not None:
            label += " (from above)"
        elif not own_posture:
            label += " (placed anew)"
        own = straight.found and straight.placement is None  # the stages come from the grasp's own posture
        if not straight.found:
            stage = straight.failed or Stage.APPROACH
            attempts.append(f"{label}: no straight stages ({straight.reason})")
            return _Outcome(False, grasp, {}, None, (StagePlan(stage, None, None, straight.reason),), stage,
                            straight.reason)
        verifier = PickVerifier(robot, problem, grasp.faces, params, self.collisions, q_start=start,
                                tolerances=self.options.tolerances)
        tic = time.perf_counter()
        trajectories = self._time(straight, np.array([start, straight.approach.thetas[0]]), params)
        timings["timing"] += time.perf_counter() - tic
        # The reach: the straight joint-space segment if it verifies, else a planned path.
        tic = time.perf_counter()
        first = verifier.verify(Stage.REACH, trajectories[Stage.REACH], commit=False)
        timings["verification"] += time.perf_counter() - tic
        engine = "straight"
        if first.passed:
            verifier.commit()
        else:
            tic = time.perf_counter()
            reach = self.reach.plan(problem, start, straight.approach.thetas[0],
                                    grasp_nlp=self.grasp_planner.nlp(problem.obstacles), straight_blocked=True)
            timings["reach"] += time.perf_counter() - tic
            engine = reach.engine
            if not reach.found:
                attempts.append(f"{label}: no reach ({reach.engine}: {reach.reason})")
                info = {"engine": reach.engine}
                return _Outcome(False, grasp, straight.targets.contact, None,
                                (StagePlan(Stage.REACH, trajectories[Stage.REACH], first, reach.reason, info),),
                                Stage.REACH, reach.reason, own)
            tic = time.perf_counter()
            trajectories[Stage.REACH] = time_segments(robot.joint_names, reach.corners, robot.velocity_limits,
                                                      robot.acceleration_limits)
            timings["timing"] += time.perf_counter() - tic
            tic = time.perf_counter()
            verifier.verify(Stage.REACH, trajectories[Stage.REACH])
            timings["verification"] += time.perf_counter() - tic
        tic = time.perf_counter()
        for stage, trajectory in trajectories.items():
            if stage is Stage.REACH or not verifier.reports[-1].passed:
                continue
            verifier.verify(stage, trajectory)
        timings["verification"] += time.perf_counter() - tic
        verification = verifier.result()
        info = self._info(straight, engine, len(trajectories[Stage.REACH]), params)
        stages = tuple(StagePlan(r.stage, trajectories[r.stage], r, r.reason, info.get(r.stage, {}))
                       for r in verification.stages)
        failed = verification.first_failure
        margin = None
        lift = next((r for r in verification.stages if r.stage is Stage.LIFT), None)
        if lift is not None and "margin" in {c.name for c in lift.checks}:
            margin = float(lift.check("margin").value)
        attempts.append(f"{label}: " + ("verified" if failed is None else f"{failed.stage} failed ({failed.reason})"))
        return _Outcome(failed is None, grasp, straight.targets.contact, margin, stages,
                        None if failed is None else failed.stage, "" if failed is None else failed.reason, own)

    def _time(self, straight: StraightStages, corners: np.ndarray, params: PickParameters
              ) -> dict[Stage, JointTrajectory]:
        """Every stage's trajectory (both arms), from rest to rest."""
        robot = self.robot
        names, vlim, alim = robot.joint_names, robot.velocity_limits, robot.acceleration_limits

        def timed(path: PalmPath) -> JointTrajectory:
            return time_path(names, path.thetas, path.fractions, vlim, alim)

        out = {Stage.REACH: time_segments(names, corners, vlim, alim), Stage.APPROACH: timed(straight.approach),
               Stage.SQUEEZE: timed(straight.squeeze), Stage.LIFT: timed(straight.lift)}
        if params.retreat:
            out[Stage.PLACE] = timed(straight.lift.reversed())
            out[Stage.RETREAT] = concatenate([timed(straight.squeeze.reversed()), timed(straight.approach.reversed())])
        else:
            out[Stage.HOLD] = JointTrajectory.hold(names, straight.lift.end, params.hold_s)
        return out

    @staticmethod
    def _info(straight: StraightStages, engine: str, points: int,
              params: PickParameters) -> dict[Stage, dict[str, Any]]:
        placement = straight.placement
        approach = {"standoff_m": params.standoff_m if placement is None else placement.standoff_m}
        if placement is not None:
            approach.update(shift_m=float(np.hypot(*placement.shift_m)), turns_rad=max(map(abs, placement.turns_rad)))
        return {Stage.REACH: {"engine": engine, "points": points},
                Stage.APPROACH: approach, Stage.SQUEEZE: {"squeeze_m": params.squeeze_m},
                Stage.LIFT: {"lift_m": params.lift_m}, Stage.PLACE: {"lift_m": -params.lift_m}}


@dataclass(frozen=True)
class _Outcome:
    success: bool
    grasp: GraspPlan
    contact_poses: dict[str, np.ndarray]
    margin: float | None
    stages: tuple[StagePlan, ...]
    failed_stage: Stage | None
    reason: str
    own_posture: bool = False
    """The stages came from the grasp's own posture (a placement may still make them)."""


LOOKS = 5
"""Postures of the approach and of the lift looked at (evenly along each) before a placement's paths are
accepted."""


def _looks(path) -> np.ndarray:
    """The waypoint indices looked at: :data:`LOOKS` of them, evenly along the path, both ends included."""
    return np.unique(np.linspace(0, len(path.thetas) - 1, LOOKS).round().astype(int))

_ORDER = {stage: k for k, stage in enumerate(Stage)}


def _progress(outcome: _Outcome) -> tuple[int, int]:
    """How far an attempt got: its verified stages, then how late its failed stage comes."""
    verified = sum(s.success for s in outcome.stages)
    return verified, -1 if outcome.failed_stage is None else _ORDER[outcome.failed_stage]
