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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .box import Face
from .kinematics import FramePoseEvaluator, frame_pose_expressions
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


@symbolic
def palm_ik_terms(robot: RobotModel) -> FramePoseEvaluator:
    """Numeric evaluator of theta -> (c_0, z_0, dc_0, dz_0, c_1, z_1, dc_1, dz_1) (read it as
    ``robot.palm_ik_terms``: built once per model)."""
    theta = ca.SX.sym("theta", robot.nv)
    outputs = []
    for T in frame_pose_expressions(robot.model, [robot.palms[a].frame_id for a in robot.arms], theta):
        c, z = T[:3, 3], T[:3, 2]
        outputs += [c, z, ca.jacobian(c, theta), ca.jacobian(z, theta)]
    return FramePoseEvaluator(ca.Function("palm_ik_terms", [theta], [ca.densify(o) for o in outputs]))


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
    evaluate = robot.palm_ik_terms
    offsets = ((0.0, 0.0), (0.0, 0.0)) if offsets_m is None else offsets_m
    R = [f.T_world_face[:3, :3] for f in faces]
    origin = [f.T_world_face[:3, 3] for f in faces]
    aim = np.concatenate([o + Rk @ np.r_[offset, 0.0] for o, Rk, offset in zip(origin, R, offsets, strict=True)])
    normals = np.concatenate([Rk[:, 2] for Rk in R])
    half = [np.maximum(np.array(f.half_extents) - inset, 0.0) for f in faces]
    theta = np.clip(np.asarray(theta_start, dtype=float).copy(), robot.lower, robot.upper)
    eye = np.eye(12)
    relaxed = False

    def residual(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        c0, z0, dc0, dz0, c1, z1, dc1, dz1 = evaluate(theta)
        centres = np.concatenate([c0.ravel(), c1.ravel()])
        target = aim
        if relaxed:  # the nearest point of each inset face rectangle
            target = np.concatenate([o + Rk[:, :2] @ np.clip((Rk.T @ (c - o))[:2], -h, h)
                                     for o, Rk, h, c in zip(origin, R, half, (centres[:3], centres[3:]), strict=True)])
        dp = centres - target
        dz = np.concatenate([z0.ravel(), z1.ravel()]) - normals
        r = np.concatenate([dp[:3], dz[:3], dp[3:], dz[3:]])
        J = np.concatenate([dc0, dz0, dc1, dz1])
        pos_err = math.sqrt(max(dp[:3] @ dp[:3], dp[3:] @ dp[3:]))
        nrm_err = math.sqrt(max(dz[:3] @ dz[:3], dz[3:] @ dz[3:]))
        return r, J, pos_err, nrm_err

    r, J, pos_err, nrm_err = residual(theta)
    cost = float(r @ r)
    lam = damping
    stalled = 0
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        if pos_err < tolerance and nrm_err < tolerance:
            break
        step = -J.T @ np.linalg.solve(J @ J.T + lam**2 * eye, r)
        norm = math.sqrt(step @ step)
        if norm > max_step_rad:
            step *= max_step_rad / norm
        candidate = np.clip(theta + step, robot.lower, robot.upper)
        r_new, J_new, p_new, n_new = residual(candidate)
        cost_new = float(r_new @ r_new)
        if cost_new < cost:
            stalled = 0 if cost_new < 0.9 * cost else stalled + 1  # progress of 10 % or more
            theta, r, J, pos_err, nrm_err, cost = candidate, r_new, J_new, p_new, n_new, cost_new
            lam = max(lam * 0.3, 1e-7)
        else:
            stalled += 1
            lam = min(lam * 10.0, 1e2)
        if relaxed and stalled >= 5:  # no progress towards the faces either: more iterations will not help
            break
        if relax and stalled >= 3 and not relaxed:
            relaxed = True  # the centres are out of reach: settle for anywhere on the faces
            r, J, pos_err, nrm_err = residual(theta)
            cost = float(r @ r)
            lam, stalled = damping, 0
    converged = bool(pos_err < tolerance and nrm_err < tolerance)
    return IKResult(theta=theta, position_error_m=pos_err, normal_error=nrm_err, iterations=iterations,
                    converged=converged, centred=converged and not relaxed)
