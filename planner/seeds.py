"""Starting points for the grasp NLP: a cheap inverse kinematics onto the faces.

From poor starting points IPOPT often stops at ``Infeasible_Problem_Detected`` on grasp
problems that have solutions, so the planner seeds it with a posture whose palms sit on
their faces. :func:`face_ik` solves, for both arms at once, the task "palm centre at the
target point of its face, palm normal along the face's inward normal" (the spin about
the normal is free) by Levenberg-Marquardt on the residual

    r(theta) = [c_k(theta) - t_k ; z_k(theta) - n_k]   for both palms k,

with the palm centres ``c_k`` and normals ``z_k`` and their exact Jacobians from the
CasADi kinematics, joint limits enforced by clipping, and steps accepted only when they
lower ``|r|``. The target ``t_k`` is the face centre (aligned palms, the best margin) and,
once that stalls, the nearest point of the face's inset rectangle: any such posture is
feasible for the NLP. It stops when that stalls too (5 steps without 10 % progress). It
is a seed, not a plan: the NLP and the verification decide.

Build and solve are split: one CasADi SX Function per robot model (:func:`face_ik_step`,
read as ``robot.face_ik_step``) evaluates everything an iteration needs at a posture, the
residual, its errors and the damped, bounded, clipped step, in one call; :func:`face_ik`
keeps only the accept/reject logic in Python. Far from reach (most of the planner's
candidates) the iteration amplifies rounding: a one-ulp change of the start moves the result
by ~1e-6 rad, so its results are reproducible bit for bit only by the same arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .box import Face
from .compiled import compiled
from .kinematics import FramePoseEvaluator, frame_jacobian_expressions
from .threads import symbolic

if TYPE_CHECKING:
    from .robot_model import RobotModel


@dataclass(frozen=True)
class IKResult:
    """Result of :func:`face_ik`.

    Attributes:
        theta: Joint vector of both arms.
        position_error_m: Largest distance between a palm centre and the face's inset
            rectangle [m] (0 when the palm centre may serve as an NLP start).
        normal_error: Largest ``|z_k - n_k|`` (about the angle in rad when small).
        iterations: Iterations used.
        converged: Both errors are below the tolerance.
        centred: The palms reached the face centres themselves.
    """

    theta: np.ndarray
    position_error_m: float
    normal_error: float
    iterations: int
    converged: bool
    centred: bool


_PARAMETERS = 43
"""Length of :func:`face_ik_step`'s parameter block: the aim points (6), inward normals (6), face
origins (6) and rotations (18, column-major), inset half extents (4), the relaxed flag, ``lambda``
and the step bound [rad]."""


@symbolic
def face_ik_step(robot: RobotModel, *, differentiated: bool = False, compile: bool = True) -> FramePoseEvaluator:
    """Numeric evaluator of one Levenberg-Marquardt iteration of :func:`face_ik` (read it as
    ``robot.face_ik_step``: built once per model).

    Its input is ``[theta; p]`` with the parameter block ``p`` of :data:`_PARAMETERS`; its output
    is ``[|r|^2, pos_err, nrm_err, theta_new]`` at ``theta``: the squared residual, the larger
    distance of a palm centre to its target [m], the larger ``|z_k - n_k|``, and the damped step
    ``-J^T (J J^T + lambda^2 I)^-1 r`` scaled to the step bound, added to ``theta`` and clipped to
    the joint limits. ``J`` is the Jacobian of the palm centres and normals, also when the target
    follows the palm onto the inset rectangle (the target is held fixed for the step): the geometric
    Jacobian, from the joints' world axes and origins (:func:`~planner.kinematics.frame_jacobian_expressions`;
    a normal's derivative is ``w x z``). ``differentiated=True`` builds the same step with ``ca.jacobian``
    of the palm centres and normals instead, what the planner used before (the benchmark's baseline):
    the same values to rounding, 3483 against 2077 SX instructions on Baxter (``python -m
    planner.benchmarks.kinematics`` times both). ``compile`` (the default) runs it as machine code where the
    machine has a C compiler (:func:`planner.compiled.compiled`: the same outputs bit for bit, 4x faster); False
    keeps it in CasADi's virtual machine.
    """
    theta = ca.SX.sym("theta", robot.nv)
    aim, normal, origin = ca.SX.sym("aim", 6), ca.SX.sym("normal", 6), ca.SX.sym("origin", 6)
    rotation, half = ca.SX.sym("R_world_face", 18), ca.SX.sym("half", 4)
    relaxed, lam, max_step = ca.SX.sym("relaxed"), ca.SX.sym("lambda"), ca.SX.sym("max_step_rad")
    residuals, palms, jacobians, dp2, dz2 = [], [], [], [], []
    frames = [robot.palms[a].frame_id for a in robot.arms]
    for k, (T, J_linear, J_angular) in enumerate(frame_jacobian_expressions(robot.model, frames, theta)):
        c, z = T[:3, 3], T[:3, 2]
        palms += [c, z]
        if not differentiated:
            jacobians += [J_linear, ca.horzcat(*(ca.cross(J_angular[:, j], z) for j in range(robot.nv)))]  # w x z
        o, R, h = origin[3 * k:3 * k + 3], ca.reshape(rotation[9 * k:9 * k + 9], 3, 3), half[2 * k:2 * k + 2]
        nearest = o + R[:, :2] @ ca.fmin(ca.fmax((R.T @ (c - o))[:2], -h), h)  # of the inset face rectangle
        dp = c - ca.if_else(relaxed, nearest, aim[3 * k:3 * k + 3])
        dz = z - normal[3 * k:3 * k + 3]
        residuals += [dp, dz]
        dp2.append(ca.sumsqr(dp))
        dz2.append(ca.sumsqr(dz))
    r = ca.vertcat(*residuals)
    J = ca.jacobian(ca.vertcat(*palms), theta) if differentiated else ca.vertcat(*jacobians)
    step = -J.T @ _cholesky_solve(J @ J.T + lam**2 * ca.SX.eye(r.numel()), r)
    norm = ca.norm_2(step)
    step = ca.if_else(norm > max_step, step * (max_step / norm), step)
    theta_new = ca.fmin(ca.fmax(theta + step, robot.lower), robot.upper)
    out = ca.vertcat(ca.sumsqr(r), ca.sqrt(ca.fmax(dp2[0], dp2[1])), ca.sqrt(ca.fmax(dz2[0], dz2[1])), theta_new)
    x = ca.vertcat(theta, aim, normal, origin, rotation, half, relaxed, lam, max_step)
    step = ca.Function("face_ik_step", [x], [ca.densify(out)])
    return FramePoseEvaluator(compiled(step) if compile else step)


def _cholesky_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """``A^-1 b`` for a symmetric positive definite SX matrix ``A``, by Cholesky factorisation.

    CasADi folds products with structural zeros, so the block-diagonal ``J J^T`` of two arms
    without shared joints costs two 6x6 factorisations: about half the SX instructions of
    ``ca.solve`` (QR), the same result to rounding.
    """
    n = A.shape[0]
    L = [[ca.SX(0)] * n for _ in range(n)]
    for j in range(n):
        L[j][j] = ca.sqrt(A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0)))
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    y = [ca.SX(0)] * n
    for i in range(n):  # L y = b
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [ca.SX(0)] * n
    for i in reversed(range(n)):  # L^T x = y
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


def _parameters(faces: tuple[Face, Face], inset: float, damping: float, max_step_rad: float,
                offsets_m: tuple[tuple[float, float], tuple[float, float]] | None = None) -> np.ndarray:
    """The parameter block of :func:`face_ik_step` (not relaxed, ``lambda = damping``); the
    arguments are :func:`face_ik`'s."""
    # In Python lists (numpy's small-array calls were most of its time): the face frames' columns
    frames = [f.T_world_face.tolist() for f in faces]
    columns = [[[T[i][k] for i in range(3)] for k in range(4)] for T in frames]  # x, y, z axes, origin
    if offsets_m is None:  # the face centres
        aim = [c[3] for c in columns]
    else:
        aim = [(f.T_world_face[:3, 3] + f.T_world_face[:3, :3] @ np.array([*offset, 0.0])).tolist()
               for f, offset in zip(faces, offsets_m, strict=True)]
    half = [[max(h - inset, 0.0) for h in f.half_extents] for f in faces]
    return np.array([*aim[0], *aim[1], *columns[0][2], *columns[1][2], *columns[0][3], *columns[1][3],
                     *columns[0][0], *columns[0][1], *columns[0][2], *columns[1][0], *columns[1][1], *columns[1][2],
                     *half[0], *half[1], 0.0, damping, max_step_rad])


def face_ik(robot: RobotModel, faces: tuple[Face, Face], theta_start: np.ndarray, inset: float, *,
            max_iter: int = 30, tolerance: float = 1e-10, damping: float = 1e-3,
            max_step_rad: float = 1.0, relax: bool = True,
            offsets_m: tuple[tuple[float, float], tuple[float, float]] | None = None) -> IKResult:
    """Move both palms onto their faces, at the face centres if they can reach them.

    Args:
        robot: The robot model.
        faces: Target face of each arm, in ``robot.arms`` order.
        theta_start: Initial joint vector.
        inset: Distance [m] the palm centre keeps from the face edges (the rectangle the
            relaxed target is taken from).
        max_iter: Iteration limit (both stages together).
        tolerance: Convergence tolerance on the residual's parts [m] / [1].
        damping: Initial Levenberg-Marquardt damping ``lambda``.
        max_step_rad: Largest norm of one step [rad].
        relax: Once the face centres prove out of reach, aim at the nearest point of
            the inset face rectangles instead (False: keep aiming at the centres).
        offsets_m: Aim at these points instead of the face centres: per face, the
            (x, y) offset [m] from the centre along the face frame's axes.

    Returns:
        The final joint vector and its errors.
    """
    nv = robot.nv
    theta = np.clip(np.asarray(theta_start, dtype=float), robot.lower, robot.upper)
    # This thread's buffers, bound once per run: an iteration writes theta and lambda in place, runs the
    # step and copies the new posture out (a call through the evaluator per iteration cost 2-3x the step).
    x, (out,), evaluate = robot.face_ik_step.bound()
    x[:nv] = theta
    x[nv:] = _parameters(faces, inset, damping, max_step_rad, offsets_m)
    relaxed_at, lam_at = nv + _PARAMETERS - 3, nv + _PARAMETERS - 2
    errors, stepped = out[:3], out[3:]

    def iterate(theta: np.ndarray, lam: float) -> tuple[float, float, float, np.ndarray]:
        """|r|^2, pos_err, nrm_err at theta, and where the step with damping lam leads."""
        x[:nv] = theta
        x[lam_at] = lam
        evaluate()
        cost, pos_err, nrm_err = errors.tolist()
        return cost, pos_err, nrm_err, stepped.copy()

    relaxed = False
    lam = damping
    cost, pos_err, nrm_err, candidate = iterate(theta, lam)
    stalled = 0
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        if pos_err < tolerance and nrm_err < tolerance:
            break
        if candidate is None:  # lambda changed at the same theta
            _, _, _, candidate = iterate(theta, lam)
        # The candidate's step is taken with the damping it gets if it is accepted.
        lam_accepted = max(lam * 0.3, 1e-7)
        cost_new, p_new, n_new, next_candidate = iterate(candidate, lam_accepted)
        if cost_new < cost:
            stalled = 0 if cost_new < 0.9 * cost else stalled + 1  # progress of 10 % or more
            theta, pos_err, nrm_err, cost = candidate, p_new, n_new, cost_new
            lam, candidate = lam_accepted, next_candidate
        else:
            stalled += 1
            lam, candidate = min(lam * 10.0, 1e2), None
        if relaxed and stalled >= 5:  # no progress towards the faces either: more iterations will not help
            break
        if relax and stalled >= 3 and not relaxed:
            relaxed = True  # the centres are out of reach: settle for anywhere on the faces
            x[relaxed_at] = 1.0
            lam, stalled = damping, 0
            cost, pos_err, nrm_err, candidate = iterate(theta, lam)
    converged = bool(pos_err < tolerance and nrm_err < tolerance)
    return IKResult(theta=theta, position_error_m=pos_err, normal_error=nrm_err, iterations=iterations,
                    converged=converged, centred=converged and not relaxed)
