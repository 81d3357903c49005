"""Plan a two-palm grasp: a problem in, verified joint targets for both arms out.

:class:`GraspPlanner` is the handle a user holds: built once per robot (its NLPs and its
collision checker), it plans many problems. For one problem:

1. The candidates (:mod:`planner.candidates`): each assignment of the arms to a pair of
   opposite faces, the hopeless ones skipped with their reason before any solve, the
   others in order of their *bound* (the best margin the pair admits).
2. The screen, best bound first: each candidate's face IK (:mod:`planner.seeds`) from its
   first starting posture (the previous plan's for its own pair when re-planning, else the
   user's or the rest posture). Where it puts the palms coaxially on the faces, that
   posture's margin is the bound, the most the pair admits: it is verified as it is
   (:mod:`planner.verification`) and no NLP runs.
3. The candidates still open, those the IK reached first: the grasp NLP (:mod:`planner.nlp`,
   collision avoidance used lazily: :mod:`planner.lazy_clearance`) from the user's start
   and the IK posture, then the IK and the NLP from more fixed starting postures, the rest
   posture, and last the NLP with the clearance rows. Seeds off the faces get a capped
   solve; a candidate whose IK ends far from its faces from every start gets none
   ("screened out"). The first verified posture ends a candidate.
4. Every candidate whose bound exceeds the best verified margin is solved; the search stops
   as soon as a verified plan reaches the bound of every remaining candidate (within
   ``stop_tolerance_m``), or when the time budget runs out (``PlanStatus.TIME_BUDGET`` if
   nothing verified by then; every IPOPT solve is stopped at the deadline).

Everything is deterministic (the budget aside: ``time_budget_s=None`` makes a plan
independent of the machine's speed). The result is a :class:`~planner.grasp_plan.GraspPlan`;
``success`` is True only when verification passed. A plan that failed still carries what
the solver reached and says why it failed. :func:`plan_grasp` is the friendly entry point:
it builds the problem and takes the planner from a small bounded cache.
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .box import Box, Face
from .branches import BRANCH_PAIRS, BranchSearch, branch_starts, coaxial_offsets
from .candidates import Candidate, CandidateOutcome, blocked_by_table, face_candidates, table_screen
from .collision import CollisionChecker
from .exceptions import InputError
from .grasp_plan import GraspPlan, PalmMountInfo, PlanStatus, SolverReport, deferred_friction, faces_label
from .lazy_clearance import ClearanceUse, Solved, solve_lazily
from .load.analysis import LoadAnalysis
from .load.selection import better, com_seed_offsets, start_carry_check, ties
from .nlp import (
    CAP_STATUS,
    DEADLINE_STATUS,
    PAIR_BOUND_STATUS,
    GraspNLP,
    NLPOptions,
    NLPSolution,
    Stall,
    obstacle_layout,
)
from .obstacles import Obstacles
from .postures import start_vector, wrap_continuous
from .problem import GraspProblem
from .robot_model import RobotModel, load_robot
from .robot_setup import resolve_setup_file
from .seeds import IKResult, face_ik
from .speculation import WORKERS as SPECULATION_WORKERS
from .speculation import Replay, Speculation
from .validation import as_integer, as_nonnegative, as_positive, describe
from .verification import Tolerances, VerificationReport, verify_grasp

logger = logging.getLogger(__name__)

TIME_BUDGET_S = 5.0
"""Default per-plan time budget [s] (:attr:`PlannerOptions.time_budget_s`), sized from the
benchmark (``palmgrasp bench``, 40-60 suite problems per robot, measured on a loaded 2-core
machine): the successful plans took a median of 3-35 ms and at most about 2.5 s, so the
budget is twice the slowest success; a "no" takes at most this long (before issue 12, up
to 17 s)."""

ALIGNED_STATUS = "Aligned_Face_IK"
"""The solver status of a posture that needed no NLP: the face IK put both palm centres on the
face centres with the normals along the faces' (coaxial palms: the pair's bound, the best it
admits), and the verification passed it."""

_AT_PAIR_BOUND = (ALIGNED_STATUS, PAIR_BOUND_STATUS)
"""The statuses of postures at their pair's bound: an aligned face IK posture, and a solve without the clearance rows
stopped there (:data:`planner.nlp.PAIR_BOUND_STATUS`). Once one of them fails on collisions alone the candidate's
branch search runs (:meth:`_Run._branches`), before the NLP from its remaining face IK postures: on the suites
those relaxations mostly stopped at the bound in the same collision (dual_ur5-0052 of seed 0: four), and the branch
search finds another aligned posture clear of the box (stop 37's one-off A/B, seeds 0-2 of dual_ur5 and seed 0 of
dual_panda and Baxter: summed time 0.81-0.98x, p90 lower or equal, the same verdicts, faces and margins)."""


@dataclass(frozen=True)
class PlannerOptions:
    """Options of :class:`GraspPlanner`.

    Attributes:
        nlp: Options of the grasp NLP (rim polygon, IPOPT settings).
        tolerances: Verification tolerances.
        stop_tolerance_m: A verified margin within this of the best remaining bound
            ends the search [m].
        ik_iterations: Iteration limit of the face inverse kinematics.
        ik_starts: Extra deterministic starting postures of the face IK (besides the
            user's start, the previous plan's posture and the rest posture), tried on a
            candidate whose first postures did not verify: the rest posture plus fixed
            pseudo-random offsets of ``start_spread_rad`` (the same for every plan).
        start_spread_rad: Standard deviation of those offsets [rad].
        branch_starts: Starting postures of the branch search (:mod:`planner.branches`), uniform
            within the joint limits (the same for every plan), for a candidate whose aligned
            posture the real meshes rejected for collisions alone: each arm's palm is put on its
            face's centre from each of them, and one arm's branches clear of the box are combined
            with the other's (at most :data:`~planner.branches.BRANCH_PAIRS`), each verified as an
            aligned posture (the pair's bound). It runs before that candidate's NLP from the rest
            posture and before its clearance NLP. 0: no branch search.
        branch_iterations: Iteration cap of the branch search's face IK runs.
        branch_offset_fraction: Where no combination at the face centres verified, the branch
            search's off-centre targets (:func:`~planner.branches.coaxial_offsets`): coaxial points
            this fraction of the inset half extents from the centres, along the face axes and the
            diagonals, tried in turn (each from the postures that found a branch at the centres)
            until a combination verifies. They run right after the branch search at the centres:
            before the candidate's capped NLP from the rest posture (on 1000 suite problems of
            dual_panda and dual_ur5, seeds 0-3, and Baxter, seeds 0-1, the same plans, the summed time
            per seed 17 % lower to 4 % higher than with them after it, a one-off A/B), or, where the
            branch search first runs in the clearance stage, before the clearance NLP. None: centres only.
        aligned_shortcut: Verify the face IK's posture directly when it puts the palms
            coaxially on their faces: its margin is the pair's bound, the most any posture
            on that pair reaches, so the NLP could not do better. False: always solve the NLP.
        clearance_solves: Most starts of the NLP with the clearance rows per candidate, run
            only after every seed's optimum without them was rejected by the meshes: from the
            first rejected optimum, then from that seed itself, then from the other optima.
            Each start solves the elastic form first (:attr:`ClearanceOptions.elastic_weight
            <planner.clearance.ClearanceOptions.elastic_weight>`) and, if the meshes reject its
            optimum and it holds a force closure, the hard rows from the same start. A start that verifies below
            :data:`CLEARANCE_RETRY_FRACTION` of its relaxed optimum's margin leaves the next start
            to be solved too, and the best verified posture is kept.
        clearance_iterations: Iteration cap of those solves. One iteration costs two to three
            times one of the NLP without the rows (its Hessian is large). On the benchmark suites
            (dual_ur5, dual_panda and Baxter, seeds 0 and 1, 600 problems) the ones that
            verified took 12-92 iterations (46 solves), and 18 of the others ran on past 100
            without verifying (a one-off count); but a cap of 100 lost a grasp of
            ``baxter_elbow_obstacle`` with its box moved, whose hard solve reaches its bound after
            111 iterations (``tests/test_clearance.py``).
        screen_iterations: Iteration cap of the NLP solves from a seed whose palms are off
            their faces (a face IK that did not reach them, the rest posture). On the
            benchmark suite the solves from such seeds that converge take 5-25 iterations
            and the ones that fail 20-200, so the cap costs little and saves much.
        screen_stall: Those capped solves also stop where their rows' violation has stalled
            (:class:`~planner.nlp.Stall`: from iteration 18 above 1e-2 and above 0.8 times its value 8
            iterations before). On the benchmark suites, 100 problems per robot and seed, the capped
            solves without the clearance rows (recorded, the rule applied to their iterates, a one-off):
            seeds 0-3, none of the 95 that converged would have stopped and 26 % of all their iterations
            are saved; seeds 4-6, the rule's check, none of 98 and 27 %. None: only the cap.
        screen_distance_m: A candidate whose face IK, from every starting posture, ends with a
            palm farther than this from its face [m] gets no NLP solve (it fails, "screened
            out"). On the first 60 suite problems of every built-in robot, the NLP from such
            seeds converged only where the IK had come within 0.076 m, and never beyond, in
            about 230 candidates. Not lower: at 0.075 m (tried) Talos's box 5 lost its grasp, which
            the capped solve from where the face IK stopped, 0.088 m from the faces, reaches through
            the clearance NLP (without the rows that box's plan then tried nothing at all, and the
            self-collision tests of ``tests/test_custom_robots.py``, which plan it so, failed).
        screen_first_m: A candidate whose face IK from the rest posture (its first starting
            posture when the plan has no ``q_start`` and it is not a warm start's pair) ends with a palm farther
            than this from its face [m] is screened out without the other starting postures
            (each costs a face IK run). On 390 suite problems of the built-in robots (seeds 0
            and 1), of the 187 candidates whose first face IK ended beyond 0.25 m the other
            postures brought two within 0.1 m and neither verified (beyond 0.3 m:
            131 candidates, none came within it). None: always try every starting posture.
        rest_distance_m: The capped NLP from the rest posture (a candidate's last seed) is solved
            only where the candidate's face IK came within this of its faces [m] from some starting
            posture (None: always). On 1200 suite problems of the built-in robots (seeds 0-3; a
            one-off count) the rest solves that verified came from candidates whose face IK had
            come within 0.058 m, and the 97 beyond 0.075 m all failed (2.0 s of solves); the same
            verdicts and margins on all 1200 with the rule, and the same campaign counts (Talos,
            two Kinova arms).
        speculative_solves: While the search waits for one of a candidate's NLP solves without the
            clearance rows, solve the seed it would try next in a second thread (:mod:`planner.speculation`):
            the search takes the results in its own order, so the plan is the same, bit for bit, and comes
            sooner where seeds fail one after another; a solve it does not need is stopped when the plan ends.
            Only where the process may run on two cores or more; the batch workers
            (:func:`planner.batch.plan_many`), one plan per core already, turn it off.
        time_budget_s: Wall time a plan may take [s] (None: no limit). When it runs out
            the plan stops: verified if a grasp was found by then, otherwise
            ``PlanStatus.TIME_BUDGET``; every IPOPT solve is stopped at the deadline.
    """

    nlp: NLPOptions = field(default_factory=NLPOptions)
    tolerances: Tolerances = field(default_factory=Tolerances)
    stop_tolerance_m: float = 1e-6
    ik_iterations: int = 30
    ik_starts: int = 4
    start_spread_rad: float = 0.5
    branch_starts: int = 64
    branch_iterations: int = 15
    branch_offset_fraction: float | None = 0.5
    aligned_shortcut: bool = True
    clearance_solves: int = 2
    clearance_iterations: int = 150
    screen_iterations: int = 30
    screen_stall: Stall | None = field(default_factory=Stall)
    screen_distance_m: float = 0.10
    screen_first_m: float | None = 0.25
    rest_distance_m: float | None = 0.075
    speculative_solves: bool = True
    time_budget_s: float | None = TIME_BUDGET_S

    def __post_init__(self) -> None:
        if not isinstance(self.nlp, NLPOptions):
            raise InputError("nlp", f"expected planner.NLPOptions, got {describe(self.nlp)}")
        if not isinstance(self.tolerances, Tolerances):
            raise InputError("tolerances", f"expected planner.Tolerances, got {describe(self.tolerances)}")
        if self.screen_stall is not None and not isinstance(self.screen_stall, Stall):
            raise InputError("screen_stall", f"expected planner.Stall or None, got {describe(self.screen_stall)}")
        for name in ("aligned_shortcut", "speculative_solves"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(name, f"expected True or False, got {describe(getattr(self, name))}")
        as_positive(self.stop_tolerance_m, "stop_tolerance_m", unit="m")
        for name in ("ik_iterations", "ik_starts", "branch_starts", "branch_iterations", "clearance_solves",
                     "clearance_iterations", "screen_iterations"):
            as_integer(getattr(self, name), name, minimum=1 if name in ("ik_iterations", "branch_iterations") else 0)
        as_nonnegative(self.start_spread_rad, "start_spread_rad", unit="rad")
        as_positive(self.screen_distance_m, "screen_distance_m", unit="m")
        for name in ("screen_first_m", "rest_distance_m"):
            if getattr(self, name) is not None:
                as_positive(getattr(self, name), name, unit="m")
        if self.branch_offset_fraction is not None and not (
                0.0 < as_positive(self.branch_offset_fraction, "branch_offset_fraction") <= 1.0):
            raise InputError("branch_offset_fraction", f"expected a fraction in (0, 1] or None, got "
                                                       f"{describe(self.branch_offset_fraction)}")
        if self.time_budget_s is not None:
            as_positive(self.time_budget_s, "time_budget_s", unit="s")

    def key(self) -> tuple:
        """Hashable identity, for caching built planners."""
        return (self.nlp.key(), self.tolerances, self.stop_tolerance_m, self.ik_iterations, self.ik_starts,
                self.start_spread_rad, self.branch_starts, self.branch_iterations, self.branch_offset_fraction,
                self.aligned_shortcut,
                self.clearance_solves, self.clearance_iterations, self.screen_iterations, self.screen_stall,
                self.screen_distance_m,
                self.screen_first_m, self.rest_distance_m, self.speculative_solves, self.time_budget_s)


def plan_grasp(box: Box, robot: str | os.PathLike | RobotModel = "baxter", mu: float = 0.5,
               palm_radius: float | None = None, *, faces: Sequence[str] | Mapping[str, str] | None = None,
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
        palm_radius: Contact radius ``a`` [m] (> 0, at most the robot's palm radius);
            None: the robot's palm radius (``RobotModel.palms[arm].radius_m``).
        faces: Force the face of each arm: a pair in the robot's arm order
            (``("+y", "-y")``) or a mapping (``{"left": "+y", "right": "-y"}``). The two
            faces must be opposite. Default: search every pair.
        q_start: Optional starting posture ``{arm: joint vector}``, tried first; an arm
            left out starts at its rest posture.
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
    options = _options(options)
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


def _options(options: object) -> PlannerOptions:
    if options is None:
        return PlannerOptions()
    if not isinstance(options, PlannerOptions):
        raise InputError("options", f"expected planner.PlannerOptions or None, got {describe(options)}")
    return options


def ik_starts(robot: RobotModel, count: int, spread_rad: float) -> tuple[np.ndarray, ...]:
    """The extra starting postures of the face IK: the rest posture plus Gaussian offsets of
    ``spread_rad``, clipped into the joint limits, from a fixed seed (every plan the same)."""
    rng = np.random.default_rng(0x9A1B)
    lower, upper = robot.sampling_limits
    return tuple(np.clip(robot.rest + rng.normal(0.0, spread_rad, robot.nv), lower, upper) for _ in range(count))


OBSTACLE_LAYOUTS = 8
"""How many obstacle layouts (table or not, obstacle slots: :data:`planner.nlp.OBSTACLE_SLOTS`) a
planner keeps an NLP for, least recently used first out."""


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
        self.options = _options(options)
        self._nlps_lock = threading.Lock()  # the planner may be shared between threads
        self.collisions = CollisionChecker(self.robot)
        nlp = GraspNLP(self.robot, self.options.nlp)
        self._relaxation = nlp if self.options.nlp.clearance is None else GraspNLP(
            self.robot, dataclasses.replace(self.options.nlp, clearance=None))
        self._nlps: OrderedDict[tuple[bool, int], GraspNLP] = OrderedDict({obstacle_layout(Obstacles()): nlp})
        self.ik_starts = ik_starts(self.robot, self.options.ik_starts, self.options.start_spread_rad)
        self.branch_starts = branch_starts(self.robot, self.options.branch_starts)
        self._source = self.robot.source  # a path resolution: once, not per plan
        self.robot.face_ik_step  # noqa: B018 (built now, not in the first plan that runs the face IK: 33 ms on dual_ur5)
        # (a pool of two sets or more: two cores or more, unless planner.threads.pool_size says otherwise)
        self._speculate = self.options.speculative_solves and self._relaxation._functions.size >= 2
        if self._speculate:  # the sets its worker threads solve with, built now (a build takes about 30 ms)
            self._relaxation._functions.reserve(SPECULATION_WORKERS)

    def nlp(self, obstacles: Obstacles) -> GraspNLP:
        """The grasp NLP (with the planner's clearance options) for the layout of ``obstacles``,
        built on first use; the last :data:`OBSTACLE_LAYOUTS` layouts are kept."""
        layout = obstacle_layout(obstacles)
        with self._nlps_lock:
            nlp = self._nlps.get(layout)
            if nlp is None:
                nlp = GraspNLP(self.robot, self.options.nlp, table=layout[0], n_obstacles=layout[1])
                self._nlps[layout] = nlp
                while len(self._nlps) > OBSTACLE_LAYOUTS:
                    self._nlps.popitem(last=False)
            self._nlps.move_to_end(layout)
        return nlp

    def plan(self, problem: GraspProblem, *, q_start: Mapping[str, Any] | None = None,
             warm_start: GraspPlan | None = None, time_budget_s: float | None = None) -> GraspPlan:
        """Plan a grasp for ``problem``.

        Args:
            problem: The problem; if it names a robot, it must be this planner's.
            q_start: Optional starting posture ``{arm: joint vector}`` (setup joint order), tried
                first; an arm left out starts at its rest posture.
            warm_start: A previous plan of this robot, for a box that has moved a little
                (tracking): its face pair is solved first, from its posture. The result is
                the one a cold plan reaches (the same search, started nearer).
            time_budget_s: This plan's time budget [s] (default: ``options.time_budget_s``).

        Raises:
            InputError: ``problem`` is not a :class:`GraspProblem`, is meant for another
                robot, asks for a contact radius larger than the robot's palm, forces faces
                on arms this robot does not have, ``q_start`` is not a mapping
                ``{arm: joint vector}`` of finite numbers within the joint limits (to the
                verification's ``joint_limit_rad``), ``warm_start`` is not a plan of this
                robot, or the budget is not positive.

        The returned plan holds the problem with its palm radius resolved
        (:meth:`GraspProblem.for_robot`).
        """
        if not isinstance(problem, GraspProblem):
            raise InputError("problem", f"expected a planner.GraspProblem, got {type(problem).__name__}")
        if self._other_robot(problem.robot):
            raise InputError("robot", f"the problem is meant for robot {problem.robot!r}; this planner plans for "
                                      f"{self._source!r}")
        problem = problem.for_robot(self.robot)  # one palm: every later stage reads this radius
        problem.forced_faces(self.robot.arms)
        theta_start = start_vector(self.robot, q_start, limit_tolerance=self.options.tolerances.joint_limit_rad)
        if warm_start is not None:
            if not isinstance(warm_start, GraspPlan):
                raise InputError("warm_start", f"expected a planner.GraspPlan, got {type(warm_start).__name__}")
            if self._other_robot(warm_start.robot):
                raise InputError("warm_start", f"the plan is for robot {warm_start.robot!r}; this planner plans "
                                               f"for {self._source!r}")
        if time_budget_s is not None:
            time_budget_s = as_positive(time_budget_s, "time_budget_s", unit="s")
        plan = self._search(problem, theta_start, warm_start, time_budget_s)
        logger.info("planned %s for %s: %s%s in %.1f ms", problem.name or "a problem", self._source,
                    plan.status, f", margin {plan.margin:.4g} m" if plan.success else f" ({plan.reason})",
                    1e3 * plan.time_s)
        return plan

    def _other_robot(self, robot: str | None) -> bool:
        """Whether ``robot`` (a problem's or a plan's) names another setup than this planner's."""
        return robot is not None and robot != self._source and resolve_setup_file(robot) != self.robot.setup.file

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

    def _search(self, problem: GraspProblem, theta_start: np.ndarray | None, warm: GraspPlan | None,
                budget_s: float | None) -> GraspPlan:
        t0 = time.perf_counter()
        budget = self.options.time_budget_s if budget_s is None else budget_s
        budget = math.inf if budget is None else budget
        nlp = self.nlp(problem.obstacles)  # built (or refused: obstacles need clearance rows) before any candidate
        deadline = time.perf_counter() + budget  # a first plan with new obstacles builds its NLP outside the budget
        faces = {f.name: f for f in problem.box.faces()}
        run = _Run(self, problem, nlp, faces, theta_start, warm, deadline)
        run.start_warm_load()  # (a warm re-plan with a mass: its first posture's load solve runs from here on)
        to_solve, skipped = face_candidates(self.robot, problem, faces)
        search = _Search(self.options.stop_tolerance_m, problem)
        # The screen: each candidate's face IK from its first starting posture (milliseconds), best
        # bound first, its posture verified as it is where aligned (its margin is the bound: no NLP).
        # Then the NLP seeds of those still undecided, the candidates the IK put on their faces
        # first (best bound first). Every candidate whose bound exceeds the best verified margin
        # is solved.
        order = to_solve
        if warm is not None and warm.faces:  # the previous plan's pair first: it most likely holds again
            order = sorted(to_solve, key=lambda c: c.faces != warm.faces)
        states: dict[tuple[str, ...], _Solves] = {}

        def attempt(candidate: Candidate, cheap: bool) -> None:
            nonlocal current
            key = tuple(candidate.faces.values())
            if (key in states and states[key].decided) or search.reaches(candidate):
                return
            state = states.setdefault(key, _Solves())
            current = candidate
            if run.attempts(candidate, state, cheap=cheap) or not (cheap or state.pending):
                state.decided = True
                search.record(candidate, state)

        def state_of(candidate: Candidate) -> _Solves | None:
            return states.get(tuple(candidate.faces.values()))

        def waiting() -> list[Candidate]:
            """The candidates whose seeds failed with a relaxed optimum the meshes rejected: their clearance NLP
            is still to come (best bound first), unless a verified margin reached their bound."""
            return sorted((c for c in order if (state := state_of(c)) is not None and not state.decided
                           and state.pending and not search.reaches(c)), key=lambda c: -c.bound_m)

        def clearance(candidate: Candidate) -> None:
            """The clearance NLP of a waiting candidate (one left waiting is not needed in the end)."""
            nonlocal current
            state = state_of(candidate)
            current = candidate
            run.clearance_attempts(candidate, state)
            state.decided = True
            search.record(candidate, state)

        current = None
        try:
            for candidate in order:  # the face IK only where the search gets to (it costs up to 2 ms)
                if not search.reaches(candidate):
                    attempt(candidate, cheap=True)
            # The seeds: the candidates the IK put on their faces first. A clearance NLP (the costly solve) waits
            # while a candidate with a bound as high or higher is still to be seeded: that one is seeded first, since
            # it is seeded in any case and its grasp may make the clearance NLP (and the lower pairs) unneeded (a
            # mirrored pair, the same faces with the arms swapped, has the same bound).
            queue = sorted(order, key=lambda c: tuple(c.faces.values()) in run.iks and not run.first_ik(c).converged)
            while True:
                stalled = waiting()
                queue = [c for c in queue if not search.reaches(c)
                         and not ((state := state_of(c)) is not None and state.decided)]
                if stalled:
                    above = [c for c in queue if c.bound_m >= stalled[0].bound_m - search.stop_tolerance_m]
                    if not above:
                        clearance(stalled[0])
                        continue
                    candidate = max(above, key=lambda c: c.bound_m)
                elif queue:
                    candidate = queue[0]
                else:
                    break
                queue.remove(candidate)
                attempt(candidate, cheap=False)
        except _OutOfTime:
            for candidate in to_solve:  # what the budget interrupted: failed with what it reached
                state = state_of(candidate)
                if state is not None and not state.decided and (state.attempts or candidate is current):
                    state.decided = True
                    search.record(candidate, state, out_of_time=True)
            search.out_of_time = True
        finally:
            run.close()  # the solves run ahead that the search did not need: stopped, their threads joined
        decided = {tuple(c.faces.values()) for c in search.done}  # (the faces in the arms' order, as ``states``)
        rest = [c for c in to_solve if tuple(c.faces.values()) not in decided]
        for candidate in rest:  # seeded, then its clearance NLP not needed: its solves count all the same
            if (state := state_of(candidate)) is not None:
                search.solves += state.solves
                search.iterations += state.iterations
        search.leave_out([c for c in rest if search.reaches(c)], CandidateOutcome.NOT_NEEDED)
        search.leave_out([c for c in rest if not search.reaches(c)], CandidateOutcome.NOT_TRIED, budget)
        return self._assemble(problem, search, to_solve, skipped, time.perf_counter() - t0, budget, run.screened)

    def _assemble(self, problem: GraspProblem, search: _Search, to_solve: list[Candidate], skipped: list[Candidate],
                  elapsed: float, budget_s: float, screened: dict[tuple[str, ...], np.ndarray]) -> GraspPlan:
        robot = self.robot
        candidates = tuple(search.done + skipped)
        if search.best is not None:
            status, reason = PlanStatus.VERIFIED, ""
        elif search.out_of_time:
            status = PlanStatus.TIME_BUDGET
            tried = [f"{faces_label(c.faces)}: {c.reason}" for c in candidates if c.outcome is CandidateOutcome.FAILED]
            untried = sum(c.outcome is CandidateOutcome.NOT_TRIED for c in candidates)
            reason = (f"{status.headline} ({1e3 * budget_s:.0f} ms) after {search.solves} NLP solve(s) on "
                      f"{len(tried)} face pair(s), {untried} not tried"
                      + (": " + "; ".join(tried) if tried else ""))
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
        common = dict(status=status, reason=reason, problem=problem, robot=self._source, palm_mounts=mounts,
                      arm_joints=dict(robot.arm_joints), candidates=candidates, time_s=elapsed)
        attempt = search.best or search.fallback
        if attempt is None:
            return GraspPlan(success=False, faces={}, margin=None, margin_bound=None, friction=None, q={},
                             joint_targets={}, palm_poses={}, solver=None, verification=None,
                             search=SearchMemo(screened=screened), **common)
        sol, report = attempt.solved.solution, attempt.report
        poses = report.palm_poses
        first, second = robot.arms
        theta = wrap_continuous(robot, sol.theta)  # targets of continuous joints in (-pi, pi]
        theta.setflags(write=False)  # (the memo's: q and the joint targets are copies)
        solver = SolverReport(status=sol.status, converged=sol.converged, iterations=sol.iterations,
                              time_s=sol.time_s, seed=attempt.seed, margin_lower_bound=sol.margin_lower_bound,
                              max_violation=sol.max_violation, clearance=attempt.solved.clearance,
                              clearance_detail=attempt.solved.detail, total_iterations=search.iterations,
                              total_solves=search.solves)
        return GraspPlan(
            success=search.best is not None, faces=dict(attempt.candidate.faces), margin=report.margin,
            margin_bound=attempt.candidate.bound_m,
            friction=deferred_friction(poses[first], poses[second], problem.palm_radius),  # (when first read)
            q=robot.split(theta),
            joint_targets=dict(zip(robot.joint_names, theta.tolist(), strict=True)),
            palm_poses=poses, solver=solver, verification=report, load=attempt.load,
            search=SearchMemo(screened=screened, theta=theta), **common)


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
    def load(self) -> LoadAnalysis | None:
        """With a mass, the load analysis of a posture that passed the geometric checks."""
        return self.report.load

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
    """A candidate's attempts, in order, the NLP solves and IPOPT iterations they took, the seeds
    paused before their clearance NLP, and whether the candidate is decided."""

    attempts: list[_Attempt] = field(default_factory=list)
    solves: int = 0
    iterations: int = 0
    # seed, rejected optimum, start, the optimum's margin [m]
    pending: list[tuple[str, np.ndarray, np.ndarray, float]] = field(default_factory=list)
    decided: bool = False
    screened: str = ""
    branched: bool = False  # the branch search ran (once per candidate)
    branch_sources: list[np.ndarray] = field(default_factory=list)  # its postures that brought a branch
    offset_branched: bool = False  # its off-centre targets ran (once per candidate)


class _OutOfTime(Exception):  # noqa: N818 (a control-flow signal, not an error)
    """The plan's time budget ran out."""


_SAME_POSTURE_RAD = 1e-3
"""Two IK postures closer than this (max norm) are the same seed."""

CLEARANCE_RETRY_FRACTION = 0.99
"""A clearance solve (:attr:`PlannerOptions.clearance_solves`) that verifies below this fraction of the
margin of the relaxed optimum it started from leaves the candidate's next clearance start to be solved
too (the best verified is kept). On the dual_panda suite (seed 0) that took dual_panda-0025 from 0.135 to
0.148 m and -0027 from 0.299 to 0.320 m, the references (:data:`planner.benchmarks.held_back.KNOWN_BETTER`);
measured once when it was chosen, it changed nothing on the suites of seeds 1 and 2, the Baxter suite, the
dual_ur5 suites or 48 moved built-in boxes (verdicts, margins, time)."""

WARM_COM = "warm_com"
"""The seed name of a warm re-plan's centre-of-mass seed: the face IK aiming at the centre of mass,
started from the previous plan's posture (a cold plan's starts from the rest posture: ``"com"``)."""

WARM_NEAR = "warm_near"
"""The seed name of a candidate's face IK started, in a warm re-plan, from the posture at which the
previous plan's face IK came nearest its faces (a candidate that plan screened out)."""


@dataclass(frozen=True)
class SearchMemo:
    """What one plan's search learned, kept on the plan (:attr:`GraspPlan.search`, never saved) for
    a warm re-plan of a box that moved a little.

    Attributes:
        screened: Each candidate the search screened out (its faces in the robot's arm order) ->
            the posture at which its face IK came nearest its faces.
        theta: The plan's joint vector (read-only; None where the plan has no posture): a warm
            re-plan starts from it without assembling it again from :attr:`GraspPlan.q` (whose
            arrays are copies of it).

    The warm rule (:meth:`GraspPlanner.plan`): a candidate the previous plan screened out is
    screened again by one face IK from that posture; if it ends farther than
    ``screen_distance_m`` from the faces, the candidate is screened out without the other
    starting postures; if it comes nearer, the candidate gets the cold search (every start).
    """

    screened: Mapping[tuple[str, ...], np.ndarray] = field(default_factory=dict)
    theta: np.ndarray | None = None


class _Run:
    """One plan's search context: the problem, its faces, the starting postures, the deadline,
    and each candidate's face IK results (computed when the search reaches them)."""

    def __init__(self, planner: GraspPlanner, problem: GraspProblem, nlp: GraspNLP, faces: dict[str, Face],
                 theta_start: np.ndarray | None, warm: GraspPlan | None, deadline: float) -> None:
        self.planner, self.robot, self.opts = planner, planner.robot, planner.options
        self.problem, self.nlp, self.faces, self.deadline = problem, nlp, faces, deadline
        self.theta_start = theta_start
        memo = warm.search if warm is not None and isinstance(warm.search, SearchMemo) else None
        self.warm_faces = dict(warm.faces) if warm is not None and warm.q else None
        self.warm_theta = None
        if self.warm_faces:
            self.warm_theta = memo.theta if memo is not None and memo.theta is not None else \
                self.robot.joint_vector(dict(warm.q))
        # the previous posture came from the clearance rows (hard or elastic): they start from it, not from a
        # relaxed optimum
        self.warm_enforced = (self.warm_faces is not None and warm.success and warm.solver is not None
                              and warm.solver.clearance in (ClearanceUse.ENFORCED, ClearanceUse.ELASTIC))
        self.rescreen = dict(memo.screened) if memo is not None else {}  # the warm rule (SearchMemo)
        self.iks: dict[tuple[str, ...], list[tuple[str, IKResult]]] = {}
        # per candidate: the face IK run that came nearest its faces, and the name of the posture it started from
        self.nearest: dict[tuple[str, ...], tuple[str, IKResult]] = {}
        self.screened: dict[tuple[str, ...], np.ndarray] = {}  # this plan's screened out candidates (its memo)
        self.speculation = (Speculation(planner._relaxation, problem, deadline, self.opts.screen_stall)
                            if planner._speculate else None)
        # (start_warm_load: the posture, its palm poses and its started load analysis)
        self.started_load: tuple[np.ndarray, dict[str, np.ndarray], Callable[[], LoadAnalysis]] | None = None

    def check_time(self) -> None:
        if time.perf_counter() >= self.deadline:
            raise _OutOfTime()

    def close(self) -> None:
        if self.speculation is not None:
            self.speculation.close()

    def _ahead(self, key: tuple[str, ...], first: list[IKResult], more: Replay, nearest: bool) -> None:
        """For the solves run ahead: the NLP seeds the candidate may be solved from next, in the search's order,
        each read when the solve before it starts: ``first``, the face IK's postures from the other starts
        (``more``, computed then), the posture where the face IK came nearest the faces (``nearest``: if it came
        within ``screen_distance_m`` without reaching them), and the rest posture if its rule lets it
        (``rest_distance_m``). It follows :meth:`attempts`' order; a seed guessed wrong costs a solve not needed,
        never another plan (the search takes only the solves it asks for)."""
        if self.speculation is None:
            return
        screen = self.opts.screen_iterations

        def seeds() -> Iterator[tuple[np.ndarray, int | None]]:
            for ik in itertools.chain(first, (ik for _, ik in more)):
                yield ik.theta, None if ik.converged else screen
            if nearest and self._nearest_m(key) <= self.opts.screen_distance_m and not self.nearest[key][1].converged:
                yield self.nearest[key][1].theta, screen
            rest_m = self.opts.rest_distance_m
            if rest_m is None or self._nearest_m(key, 0.0) <= rest_m:
                yield self.robot.rest, screen

        self.speculation.plan_ahead(key, seeds())

    def pair(self, candidate: Candidate) -> tuple[Face, Face]:
        return tuple(self.faces[candidate.faces[arm]] for arm in self.robot.arms)

    def _ik(self, candidate: Candidate, start: np.ndarray) -> IKResult:
        self.check_time()
        return face_ik(self.robot, self.pair(candidate), start, self.problem.inset_m, max_iter=self.opts.ik_iterations)

    def _first_start(self, candidate: Candidate) -> tuple[str, np.ndarray]:
        if self.warm_faces == candidate.faces:
            return "warm", self.warm_theta
        near = self.rescreen.get(tuple(candidate.faces.values()))
        if near is not None:
            return WARM_NEAR, near
        return ("ik", self.robot.rest) if self.theta_start is None else ("ik", self.theta_start)

    def start_warm_load(self) -> None:
        """A warm re-plan with a mass: the search's first attempt is the previous pair's posture from the
        centre-of-mass face IK, verified as it is where the IK centres it (:meth:`attempts`, cheap). That IK runs
        now, before the candidates are screened, and the posture's load analysis starts
        (:func:`~planner.load.selection.start_carry_check`), so its solve runs in the load worker while the search
        goes on; :meth:`_verify` gives it to that posture's verification. A pair the candidates rule out leaves it
        unread."""
        if (self.problem.mass_kg is None or self.warm_faces is None or self._warm_enforced("warm")
                or not self.opts.aligned_shortcut
                or self.problem.forced_faces(self.robot.arms) not in (None, self.warm_faces)):
            return
        if self.problem.obstacles.table_height_m is not None and blocked_by_table(
                table_screen(self.robot, self.problem), self.warm_faces):
            return  # (a box moved into the table: the candidates rule every pair out, at once)
        try:
            _, ik = self._com_ik(self.warm_faces)
        except _OutOfTime:
            return  # (the search meets the deadline itself)
        if ik.centred:
            poses = self.robot.palm_poses(ik.theta)
            self.started_load = (ik.theta, poses, start_carry_check(self.robot, self.problem, ik.theta, poses))

    def com_ik(self, candidate: Candidate) -> tuple[str, IKResult] | None:
        """With a mass: the face IK aiming both palms at the centre of mass projected onto their faces
        (coaxial palms: the pair's bound, with the least squeeze), with its seed name (:data:`WARM_COM`
        when started from a warm re-plan's previous posture); None without a mass."""
        if self.problem.mass_kg is None:
            return None
        return self._com_ik(candidate.faces)

    def _com_ik(self, faces: Mapping[str, str]) -> tuple[str, IKResult]:
        key = ("com", *faces.values())
        if key not in self.iks:
            self.check_time()
            name, start = "com", self.robot.rest if self.theta_start is None else self.theta_start
            if self.warm_faces == faces:  # a warm re-plan's pair: from the previous posture, nearby
                name, start = WARM_COM, self.warm_theta
            pair = tuple(self.faces[faces[arm]] for arm in self.robot.arms)
            self.iks[key] = [(name, face_ik(self.robot, pair, start, self.problem.inset_m,
                                            max_iter=self.opts.ik_iterations,
                                            offsets_m=com_seed_offsets(self.problem, pair)))]
        return self.iks[key][0]

    def first_ik(self, candidate: Candidate) -> IKResult:
        """The screen: the candidate's face IK from its first starting posture."""
        key = tuple(candidate.faces.values())
        if key not in self.iks:
            name, start = self._first_start(candidate)
            self.iks[key] = [(name, self._ik(candidate, start))]
        return self.iks[key][0][1]

    def _more_iks(self, candidate: Candidate) -> Iterator[tuple[str, IKResult]]:
        """The face IK from the other starting postures, each computed when asked for; only the
        ones that reach the faces at a posture not seen yet."""
        key = tuple(candidate.faces.values())
        starts = [] if self._first_start(candidate)[1] is self.robot.rest else [("ik_rest", self.robot.rest)]
        starts += [(f"ik_{k + 1}", theta) for k, theta in enumerate(self.planner.ik_starts)]
        seen = [ik.theta for _, ik in self.iks[key]]
        for name, start in starts:
            ik = self._ik(candidate, start)
            self._near(key, ik, name)
            if ik.converged and all(np.max(np.abs(ik.theta - t)) > _SAME_POSTURE_RAD for t in seen):
                seen.append(ik.theta)
                yield name, ik

    def _near(self, key: tuple[str, ...], ik: IKResult, name: str) -> None:
        """Keep the face IK's smallest distance from the candidate's faces, its posture and the starting
        posture's name (``name``) it came from."""
        if ik.position_error_m < self._nearest_m(key):
            self.nearest[key] = (name, ik)

    def _nearest_m(self, key: tuple[str, ...], default: float = math.inf) -> float:
        """The face IK's smallest palm distance from the candidate's faces so far [m] (``default``: no run kept)."""
        return self.nearest[key][1].position_error_m if key in self.nearest else default

    def _screen_out(self, key: tuple[str, ...], state: _Solves, reason: str, every_start: bool = True) -> bool:
        """Screen the candidate out (False); one screened from every starting posture goes into the plan's
        memo (the warm rule re-screens it from one posture: its evidence is that every start failed)."""
        state.screened = reason
        if every_start:
            self.screened[key] = self.nearest[key][1].theta
        return False

    def attempts(self, candidate: Candidate, state: _Solves, *, cheap: bool) -> bool:
        """Solve and verify one candidate from its seeds until a posture verifies (True); what it
        did accumulates in ``state``. ``cheap``: the face IK's posture, verified as it is if it
        is aligned (no NLP). Otherwise: the grasp NLP without the clearance rows from the user's
        start and the face IK's posture (for a candidate the face IK left off its faces, capped, from the
        posture where it came nearest them, from whichever starting posture), then the face IK from the
        other starting postures
        (verified as they are when aligned, else the NLP's start) where it reaches the faces,
        the branch search where a posture at the pair's bound (aligned, or a relaxed optimum stopped
        there) failed on collisions alone (:meth:`_branches`; where the face IK reached the faces, as
        soon as one did, before the next of those postures),
        the rest posture (where the face IK came within ``rest_distance_m``), and a capped solve's
        continuation where only its cap failed it. The NLP
        with the clearance rows, from the first seed whose optimum the meshes rejected (it costs
        two to three times as much per iteration, and on the benchmark suite it rarely rescues a
        candidate), is :meth:`clearance_attempts`, which the search runs later, if at all."""
        key = tuple(candidate.faces.values())
        if cheap:  # the aligned posture alone: it needs no NLP
            name = self.iks[key][0][0] if key in self.iks else self._first_start(candidate)[0]
            # with a mass: the axis through the centre of mass, the least squeeze: its aligned posture, else
            com = None if name == WARM_NEAR or self._warm_enforced(name) else self.com_ik(candidate)  # (its seed)
            if com is not None:
                if com[1].centred and self._aligned(candidate, *com, state):
                    return True  # (the face IK from the first start is not needed: the candidate is decided)
                self.first_ik(candidate)  # (the seeds' order reads it)
                return False
            first = self.first_ik(candidate)
            return bool(first.centred) and self._aligned(candidate, name, first, state)
        first = self.first_ik(candidate)
        name = self.iks[key][0][0]
        if name == WARM_NEAR and not first.converged and first.position_error_m > self.opts.screen_distance_m:
            self._near(key, first, name)  # the warm rule (SearchMemo): screened out again, from one posture
            return self._screen_out(key, state, (
                f"screened out (warm re-plan): the face IK from the posture nearest its faces in the previous "
                f"plan, which had screened it out from every starting posture, ended {first.position_error_m:.3f} "
                f"m from them (beyond {self.opts.screen_distance_m:g} m)"))
        com = None if self._warm_enforced(name) else self.com_ik(candidate)
        if com is not None and com[1].converged and self._solve(candidate, com[0], com[1].theta, state):
            return True
        if self.theta_start is not None and self._solve(candidate, "start", self.theta_start, state):
            return True
        if (self.warm_enforced and candidate.faces == self.warm_faces
                and self._solve(candidate, "warm", self.warm_theta, state, enforce=True,
                                max_iter=self.opts.clearance_iterations)):
            return True
        if first.converged:
            more = Replay(self._more_iks(candidate))  # (read by the solves run ahead too)
            self._ahead(key, [first], more, nearest=False)
            if self._seed(candidate, name, first, state, always=True, aligned=False):
                return True
            for name_more, ik in more:
                if self._branches(candidate, state):  # once a posture at the pair's bound collided (below)
                    return True
                if self._seed(candidate, name_more, ik, state):
                    return True
        else:  # off its faces: the other IK starts first (cheap), then the NLP only if the IK came near
            self._near(key, first, name)
            # a warm re-plan's pair: first the previous posture itself (its palms a move away from their faces,
            # nearer the optimum than where the face IK, aiming at the face centres, stopped)
            if name == "warm" and self._solve(candidate, "warm", self.warm_theta, state, capped=True):
                return True
            far = self.opts.screen_first_m  # from the rest posture (the evidence's start), not the user's
            if (far is not None and name == "ik" and self.theta_start is None and first.position_error_m > far
                    and not state.attempts):
                return self._screen_out(key, state, (
                    f"screened out: the face IK from its first starting posture ended {first.position_error_m:.3f} m "
                    f"from the faces (beyond {far:g} m the other starting postures led to no verified grasp on the "
                    "benchmark suites)"), every_start=False)
            more = Replay(self._more_iks(candidate))
            self._ahead(key, [], more, nearest=True)
            for name_more, ik in more:
                if self._seed(candidate, name_more, ik, state):
                    return True
            if self._nearest_m(key) > self.opts.screen_distance_m and not state.attempts:
                return self._screen_out(key, state, (
                    f"screened out: the face IK from {1 + len(self.planner.ik_starts)} starting postures ended "
                    f"{self._nearest_m(key):.3f} m or more from the faces (beyond {self.opts.screen_distance_m:g} m no "
                    "NLP from such a seed verified on the benchmark suites)"))
            # the capped NLP from where the face IK came nearest the faces, from whichever starting posture (not a run
            # that reached them: the loop above had it as a seed, and solving it again repeats that solve)
            name_near, near = self.nearest[key]
            if not near.converged and self._seed(candidate, name_near, near, state, always=True, aligned=False):
                return True
        if self._branches(candidate, state):
            return True
        if self._offset_branches(candidate, state):  # (before the capped rest solve, which mostly fails)
            return True
        rest_m = self.opts.rest_distance_m
        if ((rest_m is None or self._nearest_m(key, 0.0) <= rest_m)
                and self._solve(candidate, "rest", self.robot.rest, state, capped=True)):
            return True
        # A capped solve that its cap stopped on an iterate that passed every check but convergence (on the
        # suites: 3 of 460 problems, each then verified): one more capped solve from where it stopped.
        stopped = [t for t in state.attempts if t.solved.solution.status == CAP_STATUS
                   and t.solved.solution.iterations <= self.opts.screen_iterations
                   and [c.name for c in t.report.failures] == ["solver"]]
        if stopped:
            last = max(stopped, key=lambda t: t.solved.solution.margin_lower_bound)
            if self._solve(candidate, f"{last.seed}+", last.solved.solution.theta, state, capped=True):
                return True
        return False

    def clearance_attempts(self, candidate: Candidate, state: _Solves) -> bool:
        """The NLP with the clearance rows for a candidate whose seeds all failed (:meth:`attempts`) and one of
        whose relaxed optima the meshes rejected (``state.pending``), until a posture verifies (True); first the
        branch search, if the candidate has not had it yet."""
        if self._branches(candidate, state, optima=True):  # (its relaxed optima the meshes rejected count too)
            return True
        if self._offset_branches(candidate, state):
            return True
        # the clearance NLP from the first rejected optimum, then from that optimum's own seed, ...
        # (each solve may stop where it keeps every row at that optimum's margin: planner.nlp.BOUND_STATUS)
        starts = [(name, start, s) for name, optimum, seed, s in state.pending[:1]
                  for start in ((optimum,) if seed is optimum else (optimum, seed))]
        starts += [(name, optimum, s) for name, optimum, _, s in state.pending[1:]]
        verified = False
        for name, start, bound in starts[:self.opts.clearance_solves]:
            if self._solve(candidate, name, start, state, enforce=True, max_iter=self.opts.clearance_iterations,
                           margin_bound=bound):
                verified = True  # kept; the next start only if the rows cost most of what this one could keep
                if max(t.margin for t in state.attempts if t.report.passed) >= CLEARANCE_RETRY_FRACTION * bound:
                    return True
        return verified

    def _branches(self, candidate: Candidate, state: _Solves, optima: bool = False) -> bool:
        """The branch search (:mod:`planner.branches`, :attr:`PlannerOptions.branch_starts`), once per
        candidate, for one with an aligned posture that the meshes rejected for collisions alone (``optima``,
        before its clearance NLP: or a relaxed optimum they rejected so): the combinations of the arms' branches
        clear of the box, each verified as an aligned posture, until one passes (True)."""
        if state.branched or not self.planner.branch_starts or not self._rejected_for_collisions(state, optima):
            return False
        state.branched = True
        key = tuple(candidate.faces.values())
        pair = self.pair(candidate)
        search = BranchSearch(self.robot, self.planner.collisions, self.problem, pair, self.robot.rest)

        def postures() -> Iterator[np.ndarray]:
            yield from (ik.theta for _, ik in self.iks[key])  # the face IK's postures so far (one collided)
            for start in self.planner.branch_starts:
                self.check_time()
                yield face_ik(self.robot, pair, start, self.problem.inset_m, max_iter=self.opts.branch_iterations,
                              relax=False).theta

        try:
            return self._combinations(candidate, state, search, postures(), "branch_")
        finally:
            state.branch_sources = search.sources

    def _offset_branches(self, candidate: Candidate, state: _Solves) -> bool:
        """The branch search's off-centre targets (:attr:`PlannerOptions.branch_offset_fraction`), once per
        candidate whose branch search at the centres found branches but no verified combination: per
        target, the face IK from the postures that found a branch at the centres, the combinations of the
        arms' branches clear of the box, each verified as an aligned posture, until one passes (True)."""
        fraction = self.opts.branch_offset_fraction
        if state.offset_branched or fraction is None or not state.branch_sources:
            return False
        state.offset_branched = True
        pair = self.pair(candidate)
        for k, offsets in enumerate(coaxial_offsets(pair, self.problem.inset_m, fraction)):
            search = BranchSearch(self.robot, self.planner.collisions, self.problem, pair, self.robot.rest, offsets)

            def postures(offsets=offsets) -> Iterator[np.ndarray]:
                for start in state.branch_sources:
                    self.check_time()
                    yield face_ik(self.robot, pair, start, self.problem.inset_m, max_iter=self.opts.branch_iterations,
                                  relax=False, offsets_m=offsets).theta

            if self._combinations(candidate, state, search, postures(), f"offset_{k + 1}_"):
                return True
        return False

    def _combinations(self, candidate: Candidate, state: _Solves, search: BranchSearch, postures: Iterator[np.ndarray],
                      prefix: str) -> bool:
        """Feed ``search`` the face IK's ``postures`` and verify each combination of clear branches it returns as
        an aligned posture (seed ``<prefix><i>_<j>``), at most :data:`~planner.branches.BRANCH_PAIRS`, until one
        passes (True)."""
        tried = 0
        for theta in postures:
            for (i, j), combined, dp, dz in search.add(theta):
                if tried >= BRANCH_PAIRS:
                    return False
                tried += 1
                ik = IKResult(theta=combined, position_error_m=dp, normal_error=dz, iterations=0, converged=True,
                              centred=True)
                if self._aligned(candidate, f"{prefix}{i + 1}_{j + 1}", ik, state):
                    return True
        return False

    @staticmethod
    def _rejected_for_collisions(state: _Solves, optima: bool = False) -> bool:
        """A posture of the candidate at the pair's bound (an aligned posture, or a relaxed optimum stopped there:
        :data:`_AT_PAIR_BOUND`; ``optima``: or any of its postures) failed on collisions with the real meshes
        alone."""
        return any((optima or t.solved.solution.status in _AT_PAIR_BOUND) and t.report.collisions_alone
                   for t in state.attempts)

    def _warm_enforced(self, name: str) -> bool:
        """The warm re-plan's own pair, whose previous posture came from the clearance rows: its solves
        start from that posture (not from a centre-of-mass seed, whose relaxed optimum those rows cut)."""
        return name == "warm" and self.warm_enforced

    def _aligned(self, candidate: Candidate, name: str, ik: IKResult, out: _Solves) -> bool:
        """Verify an aligned IK posture as it is (its margin is the pair's bound: no NLP can do better)."""
        if not self.opts.aligned_shortcut:
            return False
        self.check_time()
        solution = NLPSolution(theta=ik.theta, margin_lower_bound=candidate.bound_m, status=ALIGNED_STATUS,
                               converged=True, iterations=0, time_s=0.0, max_violation=ik.position_error_m)
        return self._verify(candidate, name, Solved(solution, ClearanceUse.NO_SOLVE, solves=0), out)

    def _seed(self, candidate: Candidate, name: str, ik: IKResult, out: _Solves, always: bool = False,
              aligned: bool = True) -> bool:
        """Try one IK posture: verified as it is when aligned (``aligned``: not done yet), else (or if
        that fails) the NLP's start."""
        if aligned and ik.centred and self._aligned(candidate, name, ik, out):
            return True
        if not (ik.converged or always):
            return False
        if out.pending and ik.centred and self._collided(name, out):  # the NLP without the rows would stay in
            out.pending.append((name, ik.theta, ik.theta, candidate.bound_m))  # the collision; a later start
            return False
        return self._solve(candidate, name, ik.theta, out, capped=not ik.converged)

    @staticmethod
    def _collided(name: str, out: _Solves) -> bool:
        """The aligned posture of seed ``name`` failed on collisions with the real meshes alone. From such a
        posture (the pair's bound already) the NLP without the clearance rows never verified on the benchmark
        suites (dual_panda and dual_ur5, 100 problems each: 0 of 89 solves, a one-off count). Once the candidate
        has a rejected relaxed optimum (the clearance NLP's first start, a better one than an aligned posture)
        such a posture is not solved without the rows but kept as a later clearance start."""
        for attempt in reversed(out.attempts):
            if attempt.seed == name and attempt.solved.solution.status == ALIGNED_STATUS:
                return attempt.report.collisions_alone
        return False

    def _solve(self, candidate: Candidate, name: str, seed: np.ndarray, out: _Solves, capped: bool = False,
               enforce: bool = False, max_iter: int | None = None, margin_bound: float | None = None) -> bool:
        """Solve from one seed; ``capped``: a seed off the faces, whose solves stop at
        ``options.screen_iterations`` (from such seeds the solves that converge do it early);
        ``margin_bound``: with ``enforce``, the margin of the relaxed optimum at or from ``seed``."""
        self.check_time()
        cap = self.opts.screen_iterations if capped else max_iter
        relaxed = None
        if self.speculation is not None and not enforce:  # (its solve may run already; the next one may start)
            # the next seed only beside a solve likely to fail: from off the faces, or after a solve that failed
            doubtful = capped or any(t.solved.solution.status != ALIGNED_STATUS for t in out.attempts)
            relaxed = self.speculation.solve(tuple(candidate.faces.values()), self.pair(candidate), seed, cap,
                                             ahead=doubtful)
        solutions = solve_lazily(self.nlp, self.planner._relaxation, self.problem, self.pair(candidate), seed,
                                 deadline=self.deadline, max_iter=cap, enforce=enforce, margin_bound=margin_bound,
                                 relaxed=relaxed, stall=self.opts.screen_stall if capped else None)
        return self._verify_all(candidate, name, solutions, out, seed)

    def _verify_all(self, candidate: Candidate, name: str, solutions: Iterator[Solved], out: _Solves,
                    seed: np.ndarray, keep: bool = True) -> bool:
        """Verify each solution in turn; a relaxed optimum that the meshes reject ends the seed
        (``keep``: it goes to ``out.pending``, the start of a clearance NLP solved later, if at all)."""
        for solved in solutions:
            out.solves += solved.solves
            out.iterations += solved.solution.iterations
            if solved.solution.status == DEADLINE_STATUS:  # stopped, not a result: nothing to verify
                break
            if self._verify(candidate, name, solved, out):
                return True
            if solved.clearance is ClearanceUse.MESHES and keep:  # its clearance NLP: later, if at all
                out.pending.append((name, solved.solution.theta, seed, solved.solution.margin_lower_bound))
                break
        self.check_time()
        return False

    def _verify(self, candidate: Candidate, name: str, solved: Solved, out: _Solves) -> bool:
        sol = solved.solution
        started = poses = None  # the load analysis start_warm_load started for this posture, and its palm poses
        if self.started_load is not None and self.started_load[0] is sol.theta:
            (_, poses, started), self.started_load = self.started_load, None
        report = verify_grasp(self.robot, self.problem, candidate.faces, sol.theta, sol.status, sol.converged,
                              self.planner.collisions, self.opts.tolerances, load_started=started, palm_poses=poses)
        out.attempts.append(_Attempt(candidate, name, solved, report))
        if logger.isEnabledFor(logging.DEBUG):
            logger.debug("%s from seed %s: %s, %s", faces_label(candidate.faces), name, sol.status,
                         "verified" if report.passed else "failed " + ", ".join(c.name for c in report.failures))
        return report.passed


class _Search:
    """The state of one search: the candidates decided so far, the best verified attempt and
    the best unverified one (shown when nothing verifies)."""

    def __init__(self, stop_tolerance_m: float, problem: GraspProblem) -> None:
        self.stop_tolerance_m = stop_tolerance_m
        self.problem = problem
        self.done: list[Candidate] = []
        self.best: _Attempt | None = None
        self.fallback: _Attempt | None = None
        self.solves = self.iterations = 0
        self.out_of_time = False
        self._reaches: dict[int, tuple[_Attempt, Candidate, bool]] = {}  # per candidate: (the best then, it, reached)

    def reaches(self, candidate: Candidate) -> bool:
        """A verified margin reaches the candidate's bound: solving it cannot do better (with a mass: nor
        can it need less squeeze, :func:`~planner.load.selection.ties`)."""
        best = self.best
        if best is None:
            return False
        known = self._reaches.get(id(candidate))
        if known is not None and known[0] is best and known[1] is candidate:  # (asked again and again, the best
            return known[2]                                                     # unchanged)
        if best.margin < candidate.bound_m - self.stop_tolerance_m:
            reached = False
        else:
            normal = self.problem.box.face(next(iter(candidate.faces.values()))).T_world_face[:3, 2]
            reached = not ties(self.problem, best.margin, candidate.bound_m, self.stop_tolerance_m, best.load, normal)
        self._reaches[id(candidate)] = (best, candidate, reached)  # (the candidate held: its id stays its own)
        return reached

    def _better(self, a: _Attempt, b: _Attempt) -> bool:
        """Larger margin; with a mass, as good a margin and less squeeze (:mod:`planner.load.selection`)."""
        return better(a.margin, a.load, b.margin, b.load, self.stop_tolerance_m)

    def record(self, candidate: Candidate, solves: _Solves, *, out_of_time: bool = False) -> None:
        """The candidate was solved (or the budget ran out while it was): keep its outcome, and
        its attempt if it is the best so far."""
        self.solves += solves.solves
        self.iterations += solves.iterations
        attempts = solves.attempts
        verified = [t for t in attempts if t.report.passed]
        if verified:
            top = verified[0]
            for t in verified[1:]:
                top = t if self._better(t, top) else top
            self.done.append(candidate.decided(CandidateOutcome.VERIFIED, margin=top.margin))
            if self.best is None or self._better(top, self.best):
                self.best = top
            return
        if not attempts:  # screened out, or every solve of it stopped at the deadline
            self.done.append(candidate.decided(CandidateOutcome.FAILED, reason=solves.screened
                                               or "the time budget ran out while it was solved"))
            return
        top = max(attempts, key=lambda t: t.rank)
        reason = top.describe_failure() + ("; then the time budget ran out" if out_of_time else "")
        self.done.append(candidate.decided(CandidateOutcome.FAILED, reason=reason, margin=top.margin))
        if self.fallback is None or top.rank > self.fallback.rank:
            self.fallback = top

    def leave_out(self, candidates: list[Candidate], outcome: CandidateOutcome, budget_s: float = math.inf) -> None:
        """Candidates the search does not solve: not needed (a verified margin reaches their bound),
        or not tried (the time budget ran out first)."""
        if not candidates:
            return
        if outcome is CandidateOutcome.NOT_NEEDED:  # (each reason written once)
            reason = reached = f"the verified margin {self.best.margin:.4g} m reaches this pair's bound"
            least = None
        else:
            reason = f"the time budget ({1e3 * budget_s:.0f} ms) ran out before the search reached it"
        for c in candidates:
            if outcome is CandidateOutcome.NOT_NEEDED:
                reason = reached
                if self.problem.mass_kg is not None and abs(c.bound_m - self.best.margin) <= self.stop_tolerance_m:
                    least = least or (f"{reached}, and its squeeze {self.best.load.squeeze:.4g} N is the least any "
                                      "posture on these faces can need")
                    reason = least
            self.done.append(c.decided(outcome, reason=reason))
