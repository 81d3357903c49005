"""Plan a two-palm grasp: a problem in, verified joint targets for both arms out.

:class:`GraspPlanner` is the handle a user holds: built once per robot (its NLPs and its
collision checker), it plans many problems. For one problem:

1. The candidates (:mod:`planner.candidates`): each assignment of the arms to a pair of
   opposite faces, the hopeless ones skipped with their reason before any solve, the
   others in order of their *bound* (the best margin the pair admits).
2. Each candidate is solved by the grasp NLP (:mod:`planner.nlp`, with collision
   avoidance used lazily: :mod:`planner.lazy_clearance`) from deterministic seeds: the
   user's start posture if given, an inverse kinematics of both palms onto the face
   centres (:mod:`planner.seeds`), and the rest posture. Every solver result is checked
   by the independent verification (:mod:`planner.verification`); the first verified
   result of a candidate ends its seeds.
3. The search stops as soon as a verified plan reaches the bound of every remaining
   candidate (within ``stop_tolerance_m``). With ``defer_unreached`` the candidates whose
   face IK does not reach their faces are solved only if no other candidate verified.

The result is a :class:`~planner.grasp_plan.GraspPlan`; ``success`` is True only when
verification passed. A plan that failed still carries what the solver reached and says
why it failed. :func:`plan_grasp` is the friendly entry point: it builds the problem and
takes the planner from a small bounded cache.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .box import Box, Face
from .candidates import Candidate, CandidateOutcome, face_candidates
from .collision import CollisionChecker
from .exceptions import InputError
from .geometry.margin import required_friction
from .grasp_plan import GraspPlan, PalmMountInfo, PlanStatus, SolverReport, faces_label
from .lazy_clearance import Solved, solve_lazily
from .nlp import GraspNLP, NLPOptions, obstacle_layout
from .obstacles import Obstacles
from .problem import GraspProblem
from .robot_model import RobotModel, load_robot
from .robot_setup import resolve_setup_file
from .seeds import face_ik
from .verification import Tolerances, VerificationReport, verify_grasp


@dataclass(frozen=True)
class PlannerOptions:
    """Options of :class:`GraspPlanner`.

    Attributes:
        nlp: Options of the grasp NLP (rim polygon, IPOPT settings).
        tolerances: Verification tolerances.
        stop_tolerance_m: A verified margin within this of the best remaining bound
            ends the search [m].
        ik_iterations: Iteration limit of the face-centre inverse kinematics seed.
        defer_unreached: Solve first the candidates whose face IK puts both palms on their
            faces (best bound first, with the stop rule), and the others only if none of
            those verifies. On the benchmark suite this cut Baxter's median planning time
            from 86 ms to about 23 ms with the same successes and margins; the price is
            that a higher-bound pair the IK cannot reach is not tried once a lower one has
            verified (it is listed as "not tried" with that reason). False: every
            candidate in bound order, the exhaustive search.
    """

    nlp: NLPOptions = field(default_factory=NLPOptions)
    tolerances: Tolerances = field(default_factory=Tolerances)
    stop_tolerance_m: float = 1e-6
    ik_iterations: int = 30
    defer_unreached: bool = True

    def key(self) -> tuple:
        """Hashable identity, for caching built planners."""
        return (self.nlp.key(), self.tolerances, self.stop_tolerance_m, self.ik_iterations, self.defer_unreached)


def plan_grasp(box: Box, robot: str | os.PathLike | RobotModel = "baxter", mu: float = 0.5,
               palm_radius: float = 0.06, *, faces: Sequence[str] | Mapping[str, str] | None = None,
               q_start: Mapping[str, Any] | None = None, face_inset_m: float | None = None,
               obstacles: Obstacles | None = None, options: PlannerOptions | None = None) -> GraspPlan:
    """Find joint targets for both arms that hold ``box`` between the palms in an FCGC.

    Builds the :class:`~planner.problem.GraspProblem` and plans it with the robot's
    :class:`GraspPlanner`, built on the first call and kept in a small cache (the last
    :data:`CACHED_PLANNERS` robot/options pairs); hold a :class:`GraspPlanner` yourself to
    plan many problems without it.

    Args:
        box: The object's bounding box, in the robot setup's world frame.
        robot: A built-in setup name, a setup file path, or a loaded :class:`RobotModel`.
        mu: Friction coefficient between palm and object (> 0).
        palm_radius: Palm radius ``a`` [m] (> 0).
        faces: Force the face of each arm: a pair in the robot's arm order
            (``("+y", "-y")``) or a mapping (``{"left": "+y", "right": "-y"}``). The two
            faces must be opposite. Default: search every pair.
        q_start: Optional starting posture ``{arm: joint vector}``, tried first.
        face_inset_m: Distance [m] the palm centre keeps from the face edges; default
            the palm radius, i.e. the whole palm disk rests on the face.
        obstacles: A support table and obstacle boxes the arms must avoid.
        options: Planner options (defaults: :class:`PlannerOptions`; collision avoidance
            is on: see :class:`planner.clearance.ClearanceOptions`).

    Returns:
        The plan; check ``plan.success`` (or call ``plan.raise_for_failure()``).

    Raises:
        InputError: Bad ``box``, ``mu``, ``palm_radius``, ``faces``, ``q_start`` or inset.
        RobotError: Unknown or malformed robot setup.
        SolverError: The NLP could not be built or run at all (not a failed solve:
            that is a plan with ``success=False``).
    """
    planner = _cached_planner(robot, options)
    problem = GraspProblem(box=box, mu=mu, palm_radius=palm_radius, face_inset_m=face_inset_m,
                           obstacles=obstacles, faces=faces)
    return planner.plan(problem, q_start=q_start)


CACHED_PLANNERS = 4
"""How many built planners (robot and options) :func:`plan_grasp` keeps, least recently used first out."""

_PLANNERS: OrderedDict[tuple, GraspPlanner] = OrderedDict()
_PLANNERS_LOCK = threading.Lock()


def _cached_planner(robot: str | os.PathLike | RobotModel, options: PlannerOptions | None) -> GraspPlanner:
    model = robot if isinstance(robot, RobotModel) else load_robot(robot)
    options = options or PlannerOptions()
    key = (model, options.key())  # the cache holds the model, so its identity cannot be reused
    with _PLANNERS_LOCK:
        planner = _PLANNERS.get(key)
        if planner is not None:
            _PLANNERS.move_to_end(key)
            return planner
    planner = GraspPlanner(model, options)
    with _PLANNERS_LOCK:
        _PLANNERS[key] = planner
        while len(_PLANNERS) > CACHED_PLANNERS:
            _PLANNERS.popitem(last=False)
    return planner


OBSTACLE_LAYOUTS = 8
"""How many obstacle layouts (table or not, number of boxes) a planner keeps an NLP for."""


class GraspPlanner:
    """Plans grasps for one robot: build once (NLPs, collision checker), plan many problems.

    Args:
        robot: A built-in setup name, a setup file path, or a loaded :class:`RobotModel`.
        options: Planner options (defaults: :class:`PlannerOptions`).

    Raises:
        RobotError: Unknown or malformed robot setup.
        SolverError: The NLP could not be built.
    """

    def __init__(self, robot: str | os.PathLike | RobotModel, options: PlannerOptions | None = None) -> None:
        self.robot = robot if isinstance(robot, RobotModel) else load_robot(robot)
        self.options = options or PlannerOptions()
        self.collisions = CollisionChecker(self.robot)
        nlp = GraspNLP(self.robot, self.options.nlp)
        self._relaxation = nlp if self.options.nlp.clearance is None else GraspNLP(
            self.robot, dataclasses.replace(self.options.nlp, clearance=None))
        self._nlps: OrderedDict[tuple[bool, int], GraspNLP] = OrderedDict({obstacle_layout(Obstacles()): nlp})

    def nlp(self, obstacles: Obstacles) -> GraspNLP:
        """The grasp NLP (with the planner's clearance options) for the layout of ``obstacles``,
        built on first use; the last :data:`OBSTACLE_LAYOUTS` layouts are kept."""
        layout = obstacle_layout(obstacles)
        nlp = self._nlps.get(layout)
        if nlp is None:
            nlp = GraspNLP(self.robot, self.options.nlp, table=layout[0], n_obstacles=layout[1])
            self._nlps[layout] = nlp
            while len(self._nlps) > OBSTACLE_LAYOUTS:
                self._nlps.popitem(last=False)
        self._nlps.move_to_end(layout)
        return nlp

    def plan(self, problem: GraspProblem, *, q_start: Mapping[str, Any] | None = None) -> GraspPlan:
        """Plan a grasp for ``problem``.

        Args:
            problem: The problem; if it names a robot, it must be this planner's.
            q_start: Optional starting posture ``{arm: joint vector}`` (setup joint order), tried first.

        Raises:
            InputError: ``problem`` is not a :class:`GraspProblem`, is meant for another
                robot, forces faces on arms this robot does not have, or ``q_start`` is malformed.
        """
        if not isinstance(problem, GraspProblem):
            raise InputError("problem", f"expected a planner.GraspProblem, got {type(problem).__name__}")
        if problem.robot is not None and resolve_setup_file(problem.robot) != self.robot.setup.file:
            raise InputError("robot", f"the problem is meant for robot {problem.robot!r}; this planner plans for "
                                      f"{self.robot.source!r}")
        problem.forced_faces(self.robot.arms)
        theta_start = None if q_start is None else self.robot.joint_vector(dict(q_start))
        return self._search(problem, theta_start)

    def plan_pick(self, problem: GraspProblem, *, q_start: Mapping[str, Any] | None = None, **parameters: Any):
        """Plan a pick of ``problem``: reach, approach, squeeze, lift, then hold (or place and retreat),
        as timed joint trajectories of both arms, verified (:mod:`planner.pick`).

        Args:
            problem: The problem.
            q_start: The start posture ``{arm: joint vector}`` (default: the robot's home posture).
            **parameters: :class:`planner.pick.PickParameters` fields (``standoff_m=0.08``,
                ``min_standoff_m``, ``squeeze_m=0.005``, ``lift_m=0.10``, ``retreat=False``, ``hold_s=1.0``).

        Returns:
            A :class:`planner.pick.PickPlan`.

        Raises:
            InputError: A bad problem, start posture or parameter.
        """
        from .pick.planner import pick_planner
        from .pick.stages import PickParameters

        return pick_planner(self).plan(problem, q_start=q_start, params=PickParameters(**parameters))

    def _search(self, problem: GraspProblem, theta_start: np.ndarray | None) -> GraspPlan:
        t0 = time.perf_counter()
        robot, opts = self.robot, self.options
        self.nlp(problem.obstacles)  # built (or refused: obstacles need clearance rows) before any candidate
        to_solve, skipped = face_candidates(robot, problem)
        start = robot.rest if theta_start is None else theta_start
        ik: dict[int, Any] = {}  # a candidate's face IK, computed when the search reaches it

        def ik_of(k: int):
            if k not in ik:
                ik[k] = face_ik(robot, self._face_pair(problem, to_solve[k]), start, problem.inset_m,
                                max_iter=opts.ik_iterations)
            return ik[k]

        search = _Search(opts.stop_tolerance_m)
        unreached = []
        for k, candidate in enumerate(to_solve):  # best bound first
            if search.reaches(candidate):  # so does it for the rest: none has a higher bound
                search.leave_out(to_solve[k:], CandidateOutcome.NOT_NEEDED)
                break
            if opts.defer_unreached and not ik_of(k).converged:
                unreached.append(k)
                continue
            search.record(candidate, self._attempts(problem, candidate, ik_of(k).theta, theta_start))
        for n, k in enumerate(unreached):  # only while nothing the face IK reached has verified
            if search.best is not None:
                search.leave_out([to_solve[j] for j in unreached[n:]], CandidateOutcome.NOT_TRIED)
                break
            search.record(to_solve[k], self._attempts(problem, to_solve[k], ik_of(k).theta, theta_start))
        return self._assemble(problem, search, to_solve, skipped, time.perf_counter() - t0)

    def _attempts(self, problem: GraspProblem, candidate: Candidate, ik_theta: np.ndarray,
                  theta_start: np.ndarray | None) -> _Solves:
        """Solve and verify one candidate from each seed in turn, until a posture verifies."""
        face_pair = self._face_pair(problem, candidate)
        nlp = self.nlp(problem.obstacles)
        out = _Solves()
        for seed_name, seed in self._seeds(ik_theta, theta_start):
            lazy = solve_lazily(nlp, self._relaxation, problem, face_pair, seed)
            out.solves += lazy.solves
            out.iterations += lazy.iterations
            for solved in lazy.solved:
                sol = solved.solution
                report = verify_grasp(self.robot, problem, candidate.faces, sol.theta, sol.status, sol.converged,
                                      self.collisions, self.options.tolerances)
                out.attempts.append(_Attempt(candidate, seed_name, solved, report))
                if report.passed:
                    return out
        return out

    def _face_pair(self, problem: GraspProblem, candidate: Candidate) -> tuple[Face, Face]:
        return tuple(problem.box.face(candidate.faces[arm]) for arm in self.robot.arms)

    def _seeds(self, ik_theta: np.ndarray, theta_start: np.ndarray | None) -> Iterator[tuple[str, np.ndarray]]:
        """Deterministic starting points: the user's, the face IK's (from the user's or the rest posture), the rest."""
        if theta_start is not None:
            yield "start", theta_start
        yield "ik", ik_theta
        yield "rest", self.robot.rest

    def _assemble(self, problem: GraspProblem, search: _Search, to_solve: list[Candidate],
                  skipped: list[Candidate], elapsed: float) -> GraspPlan:
        robot = self.robot
        candidates = tuple(search.done + skipped)
        if search.best is not None:
            status, reason = PlanStatus.VERIFIED, ""
        elif not to_solve:
            status = PlanStatus.NO_CANDIDATE
            reason = f"{status.headline}: " + "; ".join(dict.fromkeys(c.reason for c in skipped))
        else:
            status = PlanStatus.NOT_VERIFIED
            reason = f"{status.headline}: " + "; ".join(
                f"{faces_label(c.faces)}: {c.reason}" for c in candidates if c.outcome is CandidateOutcome.FAILED)
            if skipped:
                reason += "; skipped: " + "; ".join(dict.fromkeys(c.reason for c in skipped))
        mounts = {arm: PalmMountInfo(palm.parent_frame, palm.T_parent_palm.copy()) for arm, palm in robot.palms.items()}
        common = dict(status=status, reason=reason, problem=problem, robot=robot.source, palm_mounts=mounts,
                      arm_joints=dict(robot.arm_joints), candidates=candidates, time_s=elapsed)
        attempt = search.best or search.fallback
        if attempt is None:
            return GraspPlan(success=False, faces={}, margin=None, margin_bound=None, required_friction=None, q={},
                             joint_targets={}, palm_poses={}, solver=None, verification=None, **common)
        sol, report = attempt.solved.solution, attempt.report
        poses = report.palm_poses
        first, second = robot.arms
        solver = SolverReport(status=sol.status, converged=sol.converged, iterations=sol.iterations,
                              time_s=sol.time_s, seed=attempt.seed, margin_lower_bound=sol.margin_lower_bound,
                              max_violation=sol.max_violation, clearance=attempt.solved.clearance,
                              clearance_detail=attempt.solved.detail, total_iterations=search.iterations,
                              total_solves=search.solves)
        return GraspPlan(
            success=search.best is not None, faces=dict(attempt.candidate.faces), margin=report.margin,
            margin_bound=attempt.candidate.bound_m,
            required_friction=float(required_friction(poses[first], poses[second], problem.palm_radius)),
            q=robot.split(sol.theta),
            joint_targets={name: float(v) for name, v in zip(robot.joint_names, sol.theta, strict=True)},
            palm_poses=poses, solver=solver, verification=report, **common)


@dataclass(frozen=True)
class _Attempt:
    """One verified (or not) solution of a candidate from one seed."""

    candidate: Candidate
    seed: str
    solved: Solved
    report: VerificationReport

    @property
    def margin(self) -> float:
        return self.report.margin

    @property
    def rank(self) -> tuple[bool, int, float]:
        """Which unverified attempt is the best to show: converged, fewest failed checks, largest margin."""
        return self.solved.solution.converged, -len(self.report.failures), self.margin

    def describe_failure(self) -> str:
        sol = self.solved.solution
        if not sol.converged:
            return f"IPOPT {sol.status} after {sol.iterations} iterations (best seed: {self.seed})"
        return "converged but failed verification: " + ", ".join(
            f"{c.name} ({c.detail}: {c.value if isinstance(c.value, str) else f'{c.value:.3g}'})"
            for c in self.report.failures)


@dataclass
class _Solves:
    """A candidate's attempts, in order, and the NLP solves and IPOPT iterations they took."""

    attempts: list[_Attempt] = field(default_factory=list)
    solves: int = 0
    iterations: int = 0


class _Search:
    """The state of one search: the candidates decided so far, the best verified attempt and
    the best unverified one (shown when nothing verifies)."""

    def __init__(self, stop_tolerance_m: float) -> None:
        self.stop_tolerance_m = stop_tolerance_m
        self.done: list[Candidate] = []
        self.best: _Attempt | None = None
        self.fallback: _Attempt | None = None
        self.solves = self.iterations = 0

    def reaches(self, candidate: Candidate) -> bool:
        """A verified margin reaches the candidate's bound: solving it cannot do better."""
        return self.best is not None and self.best.margin >= candidate.bound_m - self.stop_tolerance_m

    def record(self, candidate: Candidate, solves: _Solves) -> None:
        """The candidate was solved: keep its outcome, and its attempt if it is the best so far."""
        self.solves += solves.solves
        self.iterations += solves.iterations
        attempts = solves.attempts
        verified = [t for t in attempts if t.report.passed]
        if verified:
            top = max(verified, key=lambda t: t.margin)
            self.done.append(dataclasses.replace(candidate, outcome=CandidateOutcome.VERIFIED, margin=top.margin))
            if self.best is None or top.margin > self.best.margin:
                self.best = top
            return
        top = max(attempts, key=lambda t: t.rank)
        self.done.append(dataclasses.replace(candidate, outcome=CandidateOutcome.FAILED,
                                             reason=top.describe_failure(), margin=top.margin))
        if self.fallback is None or top.rank > self.fallback.rank:
            self.fallback = top

    def leave_out(self, candidates: list[Candidate], outcome: CandidateOutcome) -> None:
        """Candidates the search does not solve: not needed (a verified margin reaches their bound), or
        not tried (higher bound, but the face IK did not reach them and a plan had verified)."""
        margin = self.best.margin
        enough = f"the verified margin {margin:.4g} m reaches this pair's bound"
        untried = "the face IK did not put the palms on these faces and a plan had verified"
        for c in candidates:
            higher = outcome is CandidateOutcome.NOT_TRIED and c.bound_m > margin + self.stop_tolerance_m
            self.done.append(dataclasses.replace(c, outcome=outcome if higher else CandidateOutcome.NOT_NEEDED,
                                                 reason=untried if higher else enough))
