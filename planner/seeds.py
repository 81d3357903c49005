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
residual, its errors and the damped, bounded, clipped step, in one call; the accept/reject logic around it
(:meth:`FaceIKStep.run`) runs in C, compiled into the step's library, where the step is compiled (else in
Python: the same operations, the same results bit for bit). Far from reach (most of the planner's
candidates) the iteration amplifies rounding: a one-ulp change of the start moves the result
by ~1e-6 rad, so its results are reproducible bit for bit only by the same arithmetic.
"""

from __future__ import annotations

import ctypes
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .box import Face
from .compiled import compiled_library
from .kinematics import FramePoseEvaluator, frame_jacobian_expressions
from .threads import symbolic

if TYPE_CHECKING:
    from .robot_model import RobotModel

logger = logging.getLogger(__name__)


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
    if not compile:
        return FaceIKStep(step)
    loop = _LOOP_SOURCE.replace("@STEP@", step.name()).replace("@PARAMETERS@", str(_PARAMETERS))
    function, library = compiled_library(step, loop)
    out = FaceIKStep(function, None if library is None else _native_loop(library))
    if out.loop is not None and not out.same_runs(robot):
        logger.warning("the face IK's loop in C differs from its loop in Python (compiler %s): the Python loop is "
                       "used", library)
        out = FaceIKStep(function)
    return out


class FaceIKStep(FramePoseEvaluator):
    """The face IK's step (:func:`face_ik_step`) and the Levenberg-Marquardt loop around it (:meth:`run`): in C
    where the step is compiled (``loop``: the library's ``palmgrasp_face_ik``, :data:`_LOOP_SOURCE`), else in
    Python (:meth:`run_python`). The two are the same operations on the same doubles, so the same results bit for
    bit (:meth:`same_runs` checks it when the library is loaded; ``tests/test_compiled.py`` on random runs).

    A whole run in C takes 0.36-0.41x the time of the same run in Python on the built-in robots (``python -m
    planner.benchmarks.kinematics``, its last table: Baxter 42 against 116 us converging in 22 iterations). The loop
    in C releases the GIL while it runs.
    """

    def __init__(self, function: ca.Function, loop: Callable | None = None) -> None:
        super().__init__(function)
        self.loop = loop
        self._native = threading.local()

    def run(self, theta: np.ndarray, parameters: np.ndarray, max_iter: int, tolerance: float, damping: float,
            relax: bool) -> tuple[np.ndarray, float, float, int, bool]:
        """:func:`face_ik`'s loop from ``theta`` (within the joint limits) with the step's ``parameters``
        (:func:`_parameters`): the final posture, its position and normal errors, the iterations and whether it
        relaxed its target to the inset face rectangles."""
        if self.loop is None:
            return self.run_python(theta, parameters, max_iter, tolerance, damping, relax)
        nv = theta.size
        native = getattr(self._native, "buffers", None)
        if native is None:  # this thread's: the arrays and their addresses (reading an address costs 2.4 us)
            arrays = (np.empty(nv + _PARAMETERS), np.empty(nv), np.empty(4))
            native = self._native.buffers = (*arrays, *(a.ctypes.data for a in arrays))
        x, out, info, x_at, out_at, info_at = native
        x[:nv] = theta
        x[nv:] = parameters
        if self.loop(x_at, nv, max_iter, tolerance, damping, int(relax), out_at, info_at):  # (no memory for it)
            return self.run_python(theta, parameters, max_iter, tolerance, damping, relax)
        pos_err, nrm_err, iterations, relaxed = info.tolist()
        return out.copy(), pos_err, nrm_err, int(iterations), relaxed != 0.0

    def run_python(self, theta: np.ndarray, parameters: np.ndarray, max_iter: int, tolerance: float,
                   damping: float, relax: bool) -> tuple[np.ndarray, float, float, int, bool]:
        """:meth:`run` in Python (where the step runs in CasADi's virtual machine; and the reference of the loop
        in C)."""
        nv = theta.size
        # This thread's buffers, bound once per run: an iteration writes theta and lambda in place, runs the
        # step and copies the new posture out (a call through the evaluator per iteration cost 2-3x the step).
        x, (out,), evaluate = self.bound()
        x[:nv] = theta
        x[nv:] = parameters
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
        return theta, pos_err, nrm_err, iterations, relaxed

    def same_runs(self, robot: RobotModel, count: int = 16) -> bool:
        """Whether :meth:`run` (the loop in C) gives :meth:`run_python`'s results bit for bit on ``count`` runs of
        ``robot`` (a fixed seed): from random postures within its joint limits, half of them towards faces at the
        palms of another random posture (runs that converge, or relax onto the faces), half with random parameter
        blocks (runs that stall and stop), relaxing or not."""
        rng = np.random.default_rng(0xFACE)
        lower, upper = robot.sampling_limits
        for k in range(count):
            theta = rng.uniform(lower, upper)
            if k % 2:
                poses = robot.palm_poses(rng.uniform(lower, upper))
                faces = tuple(Face(arm, poses[arm], (0.1, 0.1), 0.3) for arm in robot.arms)
                parameters = _parameters(faces, 0.02, 1e-3, 1.0)
            else:
                parameters = rng.normal(size=_PARAMETERS) * 0.5
                parameters[-3:] = (0.0, 1e-3, 1.0)
            args = (theta, parameters, 30, 1e-10, 1e-3, k % 4 != 3)
            a, b = self.run(*args), self.run_python(*args)
            if a[0].tobytes() != b[0].tobytes() or a[1:] != b[1:]:
                return False
        return True


def _native_loop(library: Path) -> Callable:
    """The library's ``palmgrasp_face_ik`` (:data:`_LOOP_SOURCE`) as a :mod:`ctypes` function."""
    function = ctypes.CDLL(str(library)).palmgrasp_face_ik
    function.argtypes = [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_longlong, ctypes.c_double, ctypes.c_double,
                         ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    function.restype = ctypes.c_int
    return function


_LOOP_SOURCE = """
/* palmgrasp: the face IK's Levenberg-Marquardt loop (planner.seeds.FaceIKStep.run_python, operation for
   operation) around the generated step @STEP@. x: the step's input [theta; parameters] (theta the start,
   within the joint limits; overwritten); out: the final theta (nv); info: its position and normal errors, the
   iterations and whether it relaxed. Returns 0, or 1 where it could not allocate its work arrays. */
#include <stdlib.h>
#include <string.h>
CASADI_SYMBOL_EXPORT int palmgrasp_face_ik(casadi_real* x, casadi_int nv, casadi_int max_iter, casadi_real tolerance,
                                           casadi_real damping, int relax, casadi_real* out, casadi_real* info) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, it, iterations = 0;
  casadi_int relaxed_at = nv + @PARAMETERS@ - 3, lam_at = nv + @PARAMETERS@ - 2;
  casadi_real *block, *theta, *candidate, *next, *tmp, *result, *w, cost, pos_err, nrm_err, lam, lam_accepted, c, p, n;
  casadi_int* iw;
  const casadi_real** arg;
  casadi_real** res;
  int relaxed = 0, stalled = 0, have_candidate, failed;
  @STEP@_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = malloc(sizeof(const casadi_real*) * (sz_arg > 1 ? sz_arg : 1));
  res = malloc(sizeof(casadi_real*) * (sz_res > 1 ? sz_res : 1));
  iw = malloc(sizeof(casadi_int) * (sz_iw > 1 ? sz_iw : 1));
  w = malloc(sizeof(casadi_real) * (sz_w > 1 ? sz_w : 1));
  block = malloc(sizeof(casadi_real) * (4 * nv + 3));
  failed = !arg || !res || !iw || !w || !block;
  if (!failed) {
    theta = block;
    candidate = theta + nv;
    next = candidate + nv;
    result = next + nv;
    memcpy(theta, x, sizeof(casadi_real) * nv);
    arg[0] = x;
    res[0] = result;
#define ITERATE(at, damping_, into) do { memcpy(x, (at), sizeof(casadi_real) * nv); x[lam_at] = (damping_); \
    @STEP@(arg, res, iw, w, 0); memcpy((into), result + 3, sizeof(casadi_real) * nv); } while (0)
    lam = damping;
    ITERATE(theta, lam, candidate);
    cost = result[0]; pos_err = result[1]; nrm_err = result[2];
    have_candidate = 1;
    for (it = 1; it <= max_iter; ++it) {
      iterations = it;
      if (pos_err < tolerance && nrm_err < tolerance) break;
      if (!have_candidate) { ITERATE(theta, lam, candidate); have_candidate = 1; }
      lam_accepted = lam * 0.3;
      if (1e-7 > lam_accepted) lam_accepted = 1e-7;  /* Python's max(lam * 0.3, 1e-7) */
      ITERATE(candidate, lam_accepted, next);
      c = result[0]; p = result[1]; n = result[2];
      if (c < cost) {
        stalled = c < 0.9 * cost ? 0 : stalled + 1;
        tmp = theta; theta = candidate; candidate = next; next = tmp;
        pos_err = p; nrm_err = n; cost = c; lam = lam_accepted;
      } else {
        stalled += 1;
        lam = lam * 10.0;
        if (1e2 < lam) lam = 1e2;  /* Python's min(lam * 10.0, 1e2) */
        have_candidate = 0;
      }
      if (relaxed && stalled >= 5) break;
      if (relax && stalled >= 3 && !relaxed) {
        relaxed = 1;
        x[relaxed_at] = 1.0;
        lam = damping; stalled = 0;
        ITERATE(theta, lam, candidate);
        cost = result[0]; pos_err = result[1]; nrm_err = result[2];
        have_candidate = 1;
      }
    }
#undef ITERATE
    memcpy(out, theta, sizeof(casadi_real) * nv);
    info[0] = pos_err; info[1] = nrm_err; info[2] = (casadi_real) iterations; info[3] = relaxed;
  }
  free(arg); free(res); free(iw); free(w); free(block);
  return failed;
}
"""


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


def _frame_entries() -> np.ndarray:
    """Where :func:`_parameters`' normals, origins and rotations are in the two face frames, flattened one after
    the other (2 x 16 entries, row-major): the z columns, the origins, then each frame's x, y and z columns."""
    at = [[16 * f + 4 * i + k for i in range(3)] for f in range(2) for k in range(4)]  # (face, column) rows
    z, o = [at[4 * f + 2] for f in range(2)], [at[4 * f + 3] for f in range(2)]
    rotations = [at[4 * f + k] for f in range(2) for k in range(3)]
    return np.array([i for column in (*z, *o, *rotations) for i in column])


_FRAME_ENTRIES = _frame_entries()
_ORIGIN_ENTRIES = _FRAME_ENTRIES[6:12]


def _parameters(faces: tuple[Face, Face], inset: float, damping: float, max_step_rad: float,
                offsets_m: tuple[tuple[float, float], tuple[float, float]] | None = None) -> np.ndarray:
    """The parameter block of :func:`face_ik_step` (not relaxed, ``lambda = damping``); the
    arguments are :func:`face_ik`'s. The frames' entries are copied by one index (:data:`_FRAME_ENTRIES`)."""
    first, second = faces[0].T_world_face, faces[1].T_world_face
    frames = np.concatenate((first.ravel(), second.ravel()))
    out = np.empty(_PARAMETERS)
    if offsets_m is None:  # the face centres
        out[:6] = frames[_ORIGIN_ENTRIES]
    else:
        for k, (T, (x, y)) in enumerate(zip((first, second), offsets_m, strict=True)):
            out[3 * k:3 * k + 3] = T[:3, 3] + T[:3, :3] @ np.array([x, y, 0.0])
    out[6:36] = frames[_FRAME_ENTRIES]
    (hx0, hy0), (hx1, hy1) = faces[0].half_extents, faces[1].half_extents
    out[36:] = (max(hx0 - inset, 0.0), max(hy0 - inset, 0.0), max(hx1 - inset, 0.0), max(hy1 - inset, 0.0), 0.0,
                damping, max_step_rad)
    return out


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
    theta = np.minimum(np.maximum(np.asarray(theta_start, dtype=float), robot.lower), robot.upper)  # (np.clip: 2x)
    theta, pos_err, nrm_err, iterations, relaxed = robot.face_ik_step.run(
        theta, _parameters(faces, inset, damping, max_step_rad, offsets_m), max_iter, tolerance, damping, relax)
    converged = bool(pos_err < tolerance and nrm_err < tolerance)
    return IKResult(theta=theta, position_error_m=pos_err, normal_error=nrm_err, iterations=iterations,
                    converged=converged, centred=converged and not relaxed)
