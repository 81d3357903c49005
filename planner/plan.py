"""Plan a two-palm grasp: bounding box in, verified joint targets for both arms out.

:func:`plan_grasp` tries the box's face pairs as candidates, best first:

1. A pair of opposite faces ``w`` apart admits an FCGC only if ``w > 2a/mu`` (the
   paper's necessary condition, eq 45a); narrower pairs are skipped with that reason
   before any solve, as are faces too small to keep the palm centre ``inset`` inside
   their edges.
2. For fixed parallel palm planes ``w`` apart, the exact closure margin is
   ``(mu (w - a/mu) - a - |delta|) / sqrt(1 + mu^2)``, where ``delta`` is the lateral
   offset of the palm centres, so the best a pair can reach is the aligned value
   ``(mu w - 2a) / sqrt(1 + mu^2)`` (its *bound*). Candidates (each pair with both
   assignments of arms to faces) are ordered by bound, and the search stops as soon as
   a verified plan reaches the bound of every remaining candidate (within
   ``stop_tolerance_m``).
3. Each candidate is solved by the grasp NLP (:mod:`planner.nlp`) from deterministic
   seeds: the user's start posture if given, an inverse kinematics of both palms onto
   the face centres (:mod:`planner.seeds`), and the rest posture. Every solver result is
   checked by the independent verification (:mod:`planner.verification`); the first
   verified result of a candidate ends its seeds.

The result is a :class:`GraspPlan`; ``success`` is True only when verification passed.
A plan that failed still carries what the solver reached and says why it failed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .box import FACE_NAMES, FACE_PAIRS, Box, Face
from .collision import CollisionChecker
from .exceptions import InputError
from .geometry.margin import required_friction
from .grasp_plan import Candidate, GraspPlan, PalmMountInfo, SolverReport, faces_label
from .nlp import GraspNLP, NLPOptions, NLPSolution, grasp_nlp
from .obstacles import Obstacles
from .robot_model import RobotModel, load_robot
from .seeds import face_ik
from .validation import as_finite, as_positive
from .verification import Tolerances, VerificationReport, dof_names, verify_grasp


@dataclass(frozen=True)
class PlannerOptions:
    """Options of :func:`plan_grasp`.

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


def face_pair_bound(width_m: float, mu: float, palm_radius: float) -> float:
    """Best exact closure margin [m] of two palms on parallel faces ``width_m`` apart.

    Reached by coaxial palms: ``(mu w - 2a) / sqrt(1 + mu^2)`` (> 0 iff ``w > 2a/mu``).
    """
    return (mu * width_m - 2.0 * palm_radius) / math.sqrt(1.0 + mu * mu)


def reach_sphere(robot: RobotModel, arm: str) -> tuple[np.ndarray, float]:
    """A sphere that contains every position of ``arm``'s palm centre: ``(centre, radius [m])``.

    The centre is the origin of the arm's first joint (fixed: only joints before it move
    it, and they are not arm joints); the radius is the sum of the distances between
    consecutive joint origins and from the last one to the palm (triangle inequality).
    Infinite if the arm has a prismatic joint (its link lengths change).
    """
    model = robot.model
    dofs = {int(i) for i in robot.arm_joint_indices[arm]}
    joints = sorted(j for j in range(1, model.njoints) if model.joints[j].idx_v in dofs)
    data = model.createData()
    pin.forwardKinematics(model, data, robot.configuration(robot.rest))
    centre = data.oMi[joints[0]].translation.copy()
    if any(model.joints[j].shortname().startswith("JointModelP") for j in joints):  # PX/PY/PZ/PrismaticUnaligned
        return centre, math.inf
    radius = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in joints[1:])
    radius += float(np.linalg.norm(model.frames[robot.palm_frame_ids[arm]].placement.translation))
    return centre, radius


def plan_grasp(box: Box, robot: str | os.PathLike | RobotModel = "baxter", mu: float = 0.5,
               palm_radius: float = 0.06, *, faces: Sequence[str] | Mapping[str, str] | None = None,
               q_start: Mapping[str, Any] | None = None, face_inset_m: float | None = None,
               obstacles: Obstacles | None = None, options: PlannerOptions | None = None) -> GraspPlan:
    """Find joint targets for both arms that hold ``box`` between the palms in an FCGC.

    The robot's NLP and collision checker are built on the first call and reused (see
    :func:`grasp_planner`); the box, mu and palm radius are NLP parameters.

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
    model = robot if isinstance(robot, RobotModel) else load_robot(robot)
    return grasp_planner(model, options).plan(box, mu, palm_radius, faces=faces, q_start=q_start,
                                              face_inset_m=face_inset_m, obstacles=obstacles)


_PLANNERS: dict[tuple, GraspPlanner] = {}


def grasp_planner(robot: RobotModel, options: PlannerOptions | None = None) -> GraspPlanner:
    """The :class:`GraspPlanner` of ``robot`` and ``options``, built on first use and cached."""
    options = options or PlannerOptions()
    key = (id(robot), options.key())
    planner = _PLANNERS.get(key)
    if planner is None or planner.robot is not robot:
        planner = GraspPlanner(robot, options)
        _PLANNERS[key] = planner
    return planner


class GraspPlanner:
    """Plans grasps for one robot: build once (NLP, collision checker), plan many boxes.

    Args:
        robot: The robot model.
        options: Planner options (defaults: :class:`PlannerOptions`).
    """

    def __init__(self, robot: RobotModel, options: PlannerOptions | None = None) -> None:
        self.robot = robot
        self.options = options or PlannerOptions()
        self.nlp = grasp_nlp(robot, self.options.nlp)
        self.free_nlp = grasp_nlp(robot, dataclasses.replace(self.options.nlp, clearance=None))
        self.collisions = CollisionChecker(robot, robot.setup.palm_thickness_m)
        self.reach = {arm: reach_sphere(robot, arm) for arm in robot.arms}

    def plan(self, box: Box, mu: float = 0.5, palm_radius: float = 0.06, *,
             faces: Sequence[str] | Mapping[str, str] | None = None, q_start: Mapping[str, Any] | None = None,
             face_inset_m: float | None = None, obstacles: Obstacles | None = None) -> GraspPlan:
        """Plan a grasp of ``box``; the arguments are those of :func:`plan_grasp`."""
        if not isinstance(box, Box):
            raise InputError("box", f"expected a planner.Box, got {type(box).__name__}")
        mu = as_positive(mu, "mu")
        palm_radius = as_positive(palm_radius, "palm_radius", unit="m")
        inset = palm_radius if face_inset_m is None else as_finite(face_inset_m, "face_inset_m")
        if inset < 0.0:
            raise InputError("face_inset_m", f"must be >= 0 m, got {inset!r}")
        forced = _forced_faces(faces, self.robot.arms)
        theta_start = None if q_start is None else self.robot.joint_vector(dict(q_start))
        if obstacles is not None and not isinstance(obstacles, Obstacles):
            raise InputError("obstacles", f"expected planner.Obstacles or None, got {type(obstacles).__name__}")
        return self._search(box, mu, palm_radius, inset, forced, theta_start, obstacles or Obstacles())

    def candidates(self, box: Box, mu: float, a: float, inset: float,
                   forced: dict[str, str] | None) -> tuple[list[Candidate], list[Candidate]]:
        """Candidates to solve (best bound first) and those skipped, with reasons."""
        arms = self.robot.arms
        rest_palms = self.robot.palm_poses(self.robot.rest)
        face = {f.name: f for f in box.faces()}
        to_solve, skipped = [], []
        inside_robot = self.collisions.fixed_contacts(box)
        pairs = FACE_PAIRS if forced is None else [(forced[arms[0]], forced[arms[1]])]
        for pair in pairs:
            width = face[pair[0]].width
            bound = face_pair_bound(width, mu, a)
            assignments = [pair, pair[::-1]] if forced is None else [pair]
            reason = ""
            if inside_robot:
                reason = f"the box intersects the robot's fixed body ({', '.join(inside_robot)})"
            elif width <= 2.0 * a / mu:
                reason = (f"too narrow: faces {pair[0]}/{pair[1]} are {width:.4g} m apart, no wider than "
                          f"2a/mu = {2.0 * a / mu:.4g} m, so no FCGC exists (paper eq 45a)")
            else:
                for name in pair:
                    ex, ey = face[name].half_extents
                    if min(ex, ey) <= inset:
                        reason = (f"face {name} is {2 * ex:.4g} x {2 * ey:.4g} m: too small to keep the palm "
                                  f"centre {inset:.4g} m inside its edges")
                        break
            for assignment in assignments:
                why = reason or self._out_of_reach(dict(zip(arms, assignment, strict=True)), face, inset)
                candidate = Candidate(faces=dict(zip(arms, assignment, strict=True)), width_m=width,
                                      bound_m=bound, outcome="skipped" if why else "pending", reason=why)
                (skipped if why else to_solve).append(candidate)

        def reach(candidate: Candidate) -> float:
            return sum(float(np.linalg.norm(face[candidate.faces[arm]].T_world_face[:3, 3]
                                            - rest_palms[arm][:3, 3])) for arm in arms)

        to_solve.sort(key=lambda c: (-c.bound_m, reach(c)))
        return to_solve, skipped

    def _out_of_reach(self, faces: dict[str, str], face: dict[str, Face], inset: float) -> str:
        """Why an arm provably cannot put its palm centre on its face ("" if it may)."""
        for arm, name in faces.items():
            shoulder, radius = self.reach[arm]
            T = face[name].T_world_face
            local = T[:3, :3].T @ (shoulder - T[:3, 3])
            half = np.maximum(np.asarray(face[name].half_extents) - inset, 0.0)
            nearest = np.r_[np.clip(local[:2], -half, half), 0.0]
            distance = float(np.linalg.norm(local - nearest))
            if distance > radius:
                return (f"out of reach: face {name} is {distance:.3f} m from the {arm} arm's first joint, "
                        f"beyond the {radius:.3f} m its palm centre can reach")
        return ""

    def _search(self, box: Box, mu: float, a: float, inset: float, forced: dict[str, str] | None,
                theta_start: np.ndarray | None, obstacles: Obstacles) -> GraspPlan:
        t0 = time.perf_counter()
        robot, opts = self.robot, self.options
        nlp = self.nlp if not (obstacles.boxes or obstacles.table_height_m is not None) else grasp_nlp(
            robot, opts.nlp, obstacles)  # one NLP per obstacle layout, built once
        to_solve, skipped = self.candidates(box, mu, a, inset, forced)
        start = robot.rest if theta_start is None else theta_start
        ik: dict[int, Any] = {}  # the face IK of a candidate, computed when the search gets to it

        def ik_of(c: Candidate):
            if id(c) not in ik:
                ik[id(c)] = face_ik(robot, self._face_pair(box, c), start, inset, max_iter=opts.ik_iterations)
            return ik[id(c)]

        done: list[Candidate] = []
        best: _Attempt | None = None          # best verified attempt
        fallback: _Attempt | None = None      # best unverified attempt, for a failed plan
        solves = iterations = 0
        pending, deferred = list(to_solve), []  # pending in bound order; deferred: the IK did not reach them
        while pending or deferred:
            if pending:
                candidate = pending.pop(0)
                if best is not None and best.margin >= candidate.bound_m - opts.stop_tolerance_m:
                    done += [_replace(c, outcome="not needed",  # the rest of pending has no higher bound
                                      reason=f"the verified margin {best.margin:.4g} m reaches this pair's bound")
                             for c in [candidate, *pending]]
                    pending = []
                    continue
                if opts.defer_unreached and not ik_of(candidate).converged:
                    deferred.append(candidate)
                    continue
            else:
                candidate = deferred.pop(0)
                if best is not None:  # tried only when nothing the IK reached verified
                    untried = "the face IK did not put the palms on these faces and a plan had verified"
                    enough = f"the verified margin {best.margin:.4g} m reaches this pair's bound"
                    for c in [candidate, *deferred]:
                        higher = c.bound_m > best.margin + opts.stop_tolerance_m
                        done.append(_replace(c, outcome="not tried" if higher else "not needed",
                                             reason=untried if higher else enough))
                    deferred = []
                    continue
            face_pair = self._face_pair(box, candidate)
            faces = dict(zip(robot.arms, face_pair, strict=True))
            attempts = []
            for seed_name, seed in self._seeds(ik_of(candidate).theta, theta_start):
                solutions, n_solves, n_iterations = self._solve(nlp, face_pair, mu, a, inset, seed, obstacles)
                solves += n_solves
                iterations += n_iterations
                for solution in solutions:
                    report = verify_grasp(robot, solution.theta, box, faces, mu, a, inset, solution.status,
                                          solution.converged, self.collisions, opts.tolerances, obstacles)
                    attempts.append(_Attempt(candidate, seed_name, solution, report))
                    if report.passed:
                        break
                if attempts[-1].report.passed:
                    break
            verified = [t for t in attempts if t.report.passed]
            if verified:
                top = max(verified, key=lambda t: t.margin)
                done.append(_replace(candidate, outcome="verified", margin=top.margin))
                if best is None or top.margin > best.margin:
                    best = top
            else:
                top = max(attempts, key=lambda t: (t.solution.converged, -len(t.report.failures), t.margin))
                done.append(_replace(candidate, outcome="failed", reason=top.describe_failure(),
                                     margin=top.margin))
                if fallback is None or (top.solution.converged, -len(top.report.failures), top.margin) > (
                        fallback.solution.converged, -len(fallback.report.failures), fallback.margin):
                    fallback = top
        candidates = tuple(done + skipped)
        chosen = best or fallback
        if best is not None:
            reason = ""
        elif not to_solve:
            reason = "no face pair can be grasped: " + "; ".join(
                dict.fromkeys(c.reason for c in skipped))
        else:
            reason = "no candidate passed verification: " + "; ".join(
                f"{faces_label(c.faces)}: {c.reason}" for c in candidates if c.outcome == "failed")
            if skipped:
                reason += "; skipped: " + "; ".join(dict.fromkeys(c.reason for c in skipped))
        return self._assemble(box, mu, a, obstacles, chosen, best is not None, reason, candidates, solves,
                              iterations, time.perf_counter() - t0)

    def _solve(self, nlp: GraspNLP, face_pair: tuple[Face, Face], mu: float, a: float, inset: float,
               seed: np.ndarray, obstacles: Obstacles) -> tuple[list[NLPSolution], int, int]:
        """Solve with collision avoidance, lazily: (solutions to verify in order, solves, iterations).

        The NLP without the clearance rows is solved first. If its optimum keeps every
        clearance, it is feasible for the full NLP, whose feasible set is a subset, and so
        optimal for it too: no second solve. Otherwise the full NLP (exact Hessian) is
        solved from it, and from the seed if that fails; if both fail, the relaxed optimum
        is still offered to the verification, which checks the real meshes (the spheres are
        conservative: a posture they reject may be free), marked as not keeping the
        clearance. A relaxation that did not converge is returned as it is.
        """
        robot = self.robot
        if nlp.options.clearance is None:
            solution = nlp.solve(face_pair, mu, a, inset, seed, robot.rest, obstacles)
            return [_with_clearance(solution, "off")], 1, solution.iterations
        relaxed = self.free_nlp.solve(face_pair, mu, a, inset, seed, robot.rest)
        if not relaxed.converged:
            return [_with_clearance(relaxed, "not reached (relaxation failed)")], 1, relaxed.iterations
        if nlp.clearance_satisfied(relaxed.theta, face_pair, mu, a, robot.rest, obstacles):
            return [_with_clearance(relaxed, "inactive")], 1, relaxed.iterations
        full = nlp.solve(face_pair, mu, a, inset, relaxed.theta, robot.rest, obstacles)
        solves, iterations = 2, relaxed.iterations + full.iterations
        if not full.converged:  # the relaxed optimum may sit inside an obstacle: start over from the seed
            again = nlp.solve(face_pair, mu, a, inset, seed, robot.rest, obstacles)
            solves, iterations = solves + 1, iterations + again.iterations
            full = again if again.converged else full
        out = [_with_clearance(full, "enforced")]
        if not full.converged:
            out.append(_with_clearance(relaxed, f"not kept (the clearance NLP ended {full.status}; "
                                                "the meshes decide)"))
        return out, solves, iterations

    def _face_pair(self, box: Box, candidate: Candidate) -> tuple[Face, Face]:
        return tuple(box.face(candidate.faces[arm]) for arm in self.robot.arms)

    def _seeds(self, ik_theta: np.ndarray, theta_start: np.ndarray | None):
        """Deterministic starting points: the user's, the face IK's (from the user's or the rest posture), the rest."""
        if theta_start is not None:
            yield "start", theta_start
        yield "ik", ik_theta
        yield "rest", self.robot.rest

    def _assemble(self, box: Box, mu: float, a: float, obstacles: Obstacles, attempt: _Attempt | None,
                  success: bool, reason: str,
                  candidates: tuple[Candidate, ...], solves: int, iterations: int, elapsed: float) -> GraspPlan:
        robot = self.robot
        mounts = {arm: PalmMountInfo(robot.palm_parent_frames[arm], robot.T_parent_palm[arm].copy())
                  for arm in robot.arms}
        names = dof_names(robot)
        arm_joints = {arm: tuple(names[i] for i in robot.arm_joint_indices[arm]) for arm in robot.arms}
        common = dict(robot=robot.setup.name, box=box, mu=mu, palm_radius=a, obstacles=obstacles, palm_mounts=mounts,
                      arm_joints=arm_joints, candidates=candidates, time_s=elapsed)
        if attempt is None:
            return GraspPlan(success=False, reason=reason, faces={}, margin=None, margin_bound=None,
                             required_friction=None, q={}, joint_targets={}, palm_poses={}, solver=None,
                             verification=None, **common)
        sol, report = attempt.solution, attempt.report
        poses = report.palm_poses
        first, second = robot.arms
        solver = SolverReport(status=sol.status, converged=sol.converged, iterations=sol.iterations,
                              time_s=sol.time_s, seed=attempt.seed, margin_lower_bound=sol.margin_lower_bound,
                              max_violation=sol.max_violation, clearance=sol.clearance,
                              total_iterations=iterations, total_solves=solves)
        return GraspPlan(
            success=success, reason=reason, faces=dict(attempt.candidate.faces), margin=report.margin,
            margin_bound=attempt.candidate.bound_m,
            required_friction=float(required_friction(poses[first], poses[second], a)),
            q=robot.split(sol.theta),
            joint_targets={name: float(v) for name, v in zip(names, sol.theta, strict=True)},
            palm_poses=poses, solver=solver, verification=report, **common)


@dataclass(frozen=True)
class _Attempt:
    candidate: Candidate
    seed: str
    solution: Any
    report: VerificationReport

    @property
    def margin(self) -> float:
        return self.report.margin

    def describe_failure(self) -> str:
        failed = self.report.failures
        if not self.solution.converged:
            return (f"IPOPT {self.solution.status} after {self.solution.iterations} iterations "
                    f"(best seed: {self.seed})")
        return "converged but failed verification: " + ", ".join(
            f"{c.name} ({c.detail}: {c.value if isinstance(c.value, str) else f'{c.value:.3g}'})"
            for c in failed)


def _with_clearance(solution: NLPSolution, clearance: str) -> NLPSolution:
    return dataclasses.replace(solution, clearance=clearance)


def _forced_faces(faces: Sequence[str] | Mapping[str, str] | None, arms: tuple[str, str]) -> dict[str, str] | None:
    if faces is None:
        return None
    if isinstance(faces, Mapping):
        if set(faces) != set(arms):
            raise InputError("faces", f"a mapping must name exactly the arms {list(arms)}, got {sorted(faces)}")
        chosen = {arm: faces[arm] for arm in arms}
    else:
        values = list(faces) if not isinstance(faces, str) else [faces]
        if len(values) != 2:
            raise InputError("faces", f"expected two faces (one per arm, order {list(arms)}), got {faces!r}")
        chosen = dict(zip(arms, values, strict=True))
    for name in chosen.values():
        if name not in FACE_NAMES:
            raise InputError("faces", f"unknown face {name!r}; valid faces: {', '.join(FACE_NAMES)}")
    first, second = (chosen[arm] for arm in arms)
    if first[1] != second[1] or first[0] == second[0]:
        raise InputError("faces", f"the two faces must be opposite (e.g. '+y' and '-y'), got {first!r} and {second!r}")
    return chosen


def _replace(candidate: Candidate, **changes: Any) -> Candidate:
    values = dict(candidate.__dict__)
    values.update(changes)
    return Candidate(**values)
