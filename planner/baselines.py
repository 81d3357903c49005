"""What a user would write first, to measure the planner against: the antipodal grasp.

:func:`antipodal_grasp` puts the palm centres at the centres of two opposite faces
(aligned palms: the best margin the pair admits), solves each arm's inverse kinematics
to them (:func:`planner.seeds.face_ik` without relaxation, i.e. damped least squares on
pinocchio-equivalent kinematics), and checks the result with the same verification as
the planner. Face pairs are tried in the planner's order (best bound first); the first
verified one is returned.

:func:`sampling_grasp` is what a user with more patience would write: random palm
placements on the faces, each reached by the same inverse kinematics and checked by the
same verification, keeping the best verified margin until a time budget runs out.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .candidates import face_candidates
from .collision import CollisionChecker
from .problem import GraspProblem
from .robot_model import RobotModel
from .seeds import face_ik
from .validation import as_positive
from .verification import VerificationReport, verify_grasp


@dataclass(frozen=True)
class BaselineResult:
    """Result of a baseline method.

    Attributes:
        success: The posture passed every verification check.
        margin: Exact closure margin [m] of its palm poses (None if nothing was tried).
        faces: Face of each arm of the returned posture.
        theta: Joint vector of both arms (None if nothing was tried).
        verification: Verification of that posture.
        time_s: Wall time [s].
        attempts: Postures tried (inverse kinematics solves).
    """

    success: bool
    margin: float | None
    faces: dict[str, str]
    theta: np.ndarray | None
    verification: VerificationReport | None
    time_s: float
    attempts: int = 1


def antipodal_grasp(robot: RobotModel, problem: GraspProblem, *, ik_iterations: int = 100,
                    collisions: CollisionChecker | None = None) -> BaselineResult:
    """Palms at the face centres by inverse kinematics, verified like the planner's plans; see the module docstring.

    Args:
        robot: The robot model.
        problem: The problem (its forced faces are not used: every candidate is tried).
        ik_iterations: Iteration limit of each inverse kinematics solve.
        collisions: The robot's collision checker (built here when None).
    """
    t0 = time.perf_counter()
    problem = problem.for_robot(robot)  # the robot's palm radius when the problem gives none (one palm)
    collisions = collisions or CollisionChecker(robot)
    to_solve, _ = face_candidates(robot, dataclasses.replace(problem, faces=None))  # the planner's order
    last = None
    attempts = 0
    for candidate in to_solve:
        attempts += 1
        pair = tuple(problem.box.face(candidate.faces[arm]) for arm in robot.arms)
        ik = face_ik(robot, pair, robot.rest, problem.inset_m, max_iter=ik_iterations, relax=False)
        report = verify_grasp(robot, problem, candidate.faces, ik.theta,
                              "IK converged" if ik.converged else "IK did not converge", ik.converged, collisions)
        last = (candidate.faces, ik.theta, report)
        if report.passed:
            break
    if last is None:
        return BaselineResult(False, None, {}, None, None, time.perf_counter() - t0)
    faces, theta, report = last
    return BaselineResult(report.passed, report.margin, dict(faces), theta, report, time.perf_counter() - t0,
                          attempts)


def sampling_grasp(robot: RobotModel, problem: GraspProblem, *, budget_s: float, seed: int = 0,
                   ik_iterations: int = 100, start_spread_rad: float = 0.3, stop_tolerance_m: float = 1e-6,
                   collisions: CollisionChecker | None = None) -> BaselineResult:
    """Random palm placements on the faces by inverse kinematics, best verified margin within a budget.

    Sample ``k`` takes the face pair ``k mod n`` of the planner's candidates (best bound
    first; pairs the planner proves infeasible, too narrow or out of reach, are never
    tried), aims each palm centre at a point drawn uniformly in its face's rectangle
    inset by the palm radius (the face centres for the first round over the pairs, i.e.
    the antipodal grasp), and solves :func:`planner.seeds.face_ik` without relaxation
    from the rest posture (first round) or the rest posture plus Gaussian noise of
    ``start_spread_rad`` (later rounds). Each posture goes through the planner's
    verification; the best verified margin is kept. It stops when the next sample would
    start after ``budget_s``, or when a verified margin reaches the largest face-pair
    bound (nothing can beat it).

    Args:
        robot: The robot model.
        problem: The problem (its forced faces are not used; the points are drawn inside its
            faces inset by the problem's inset).
        budget_s: Time budget [s] (> 0); at least one sample is always tried.
        seed: Seed of the random placements.
        ik_iterations: Iteration limit of each inverse kinematics solve.
        start_spread_rad: Standard deviation of the noise on the start posture [rad].
        stop_tolerance_m: A verified margin this close to the best bound ends the search [m].
        collisions: The robot's collision checker (built here when None).

    Raises:
        InputError: ``budget_s`` is not a positive number.
    """
    budget_s = as_positive(budget_s, "budget_s", unit="s")
    t0 = time.perf_counter()
    problem = problem.for_robot(robot)  # the robot's palm radius when the problem gives none (one palm)
    collisions = collisions or CollisionChecker(robot)
    to_solve, _ = face_candidates(robot, dataclasses.replace(problem, faces=None))
    if not to_solve:
        return BaselineResult(False, None, {}, None, None, time.perf_counter() - t0, 0)
    rng = np.random.default_rng(seed)
    top_bound = max(c.bound_m for c in to_solve)
    best = last = None
    attempts = 0
    while attempts == 0 or time.perf_counter() - t0 < budget_s:
        candidate = to_solve[attempts % len(to_solve)]
        first_round = attempts < len(to_solve)
        pair = tuple(problem.box.face(candidate.faces[arm]) for arm in robot.arms)
        if first_round:
            offsets, start = ((0.0, 0.0), (0.0, 0.0)), robot.rest
        else:
            offsets = tuple(tuple(float(rng.uniform(-h, h)) for h in np.maximum(np.array(f.half_extents)
                                                                                - problem.inset_m, 0.0))
                            for f in pair)
            start = robot.rest + rng.normal(0.0, start_spread_rad, size=robot.nv)
        ik = face_ik(robot, pair, start, problem.inset_m, max_iter=ik_iterations, relax=False, offsets_m=offsets)
        attempts += 1
        if not ik.converged:  # the verification would fail its contact checks: skip its cost
            last = last or (candidate.faces, ik.theta, None)
            continue
        report = verify_grasp(robot, problem, candidate.faces, ik.theta, "IK converged", True, collisions)
        last = (candidate.faces, ik.theta, report)
        if report.passed and (best is None or report.margin > best[2].margin):
            best = last
            if report.margin >= top_bound - stop_tolerance_m:
                break
    faces, theta, report = best or last
    margin = None if report is None else report.margin
    return BaselineResult(best is not None, margin, dict(faces), theta, report, time.perf_counter() - t0, attempts)
