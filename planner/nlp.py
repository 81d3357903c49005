"""The grasp NLP: joint angles of both arms that put the palms on two box faces in an FCGC.

Built once per robot model and structural options (:func:`grasp_nlp` caches it); the
box faces, the friction coefficient, the palm radius and the preferred posture are NLP
*parameters*, so solving for another box costs no rebuild.

Decision variables ``x = (theta, s)``: the joint vector of both arms (one coordinate
per DOF, see :mod:`planner.kinematics`) and the closure margin ``s`` [m]. For palm ``i``
with world pose ``(R_i, c_i)`` from the symbolic forward kinematics, normal
``n_i = R_i e_z``, and its assigned face with frame ``(F_i, o_i)`` (z = inward normal)
and half extents ``e_i``:

- contact plane: ``F_i[:, 2] . (c_i - o_i) = 0``;
- normal alignment: ``F_i[:, 0] . n_i = 0`` and ``F_i[:, 1] . n_i = 0`` (the tangent dot
  products have useful gradients at the solution; ``F_i[:, 2] . n_i = 1`` does not),
  and the sign separately: ``F_i[:, 2] . n_i >= 1/2``;
- centre inside the face: ``|F_i[:, k] . (c_i - o_i)| <= e_i[k] - inset`` for k = x, y,
  where the inset (default: the palm radius, so the whole palm disk rests on the face)
  is applied by the caller through the bounds;
- closure: for the ``K`` vertices ``v`` of the polygon circumscribed about palm ``j``'s
  rim (radius ``a / cos(pi/K)``), ``m_i(v) >= s``, where ``m_i`` is the signed point
  margin in palm ``i``'s friction cone (ERRATA.md): apex ``c_i + (a/mu) n_i``, and
  ``m(p) = (mu d.n - |d_perp|) / sqrt(1 + mu^2)`` with ``d = p - apex``. The polygon
  contains the disk and the cone is convex, so these constraints imply the exact
  condition: ``s`` never over-estimates the exact margin (it under-estimates it by at
  most ``a (1/cos(pi/K) - 1)``, 0.0196 a at K = 16). ``|d_perp|`` is smoothed as
  ``sqrt(|d_perp|^2 + eps^2)`` with eps = 1e-6 m, which only makes it more conservative.

Objective: ``minimize -s / a + w * mean((theta - theta_rest)^2)``, i.e. maximize the
margin in palm radii, optionally with a pull of weight ``w`` [1/rad^2] towards a
preferred posture. The default is ``w = 0``: the posture among the many that reach the
same margin is the one the solver reaches from its seed (the face inverse kinematics of
:mod:`planner.seeds`, which takes minimum-norm steps from the rest posture). Measured on
Baxter, ``w = 1e-3`` took 5-20x more IPOPT iterations from the same seed for the same
margin, because the pull keeps moving the redundant arms after the margin is reached.
Joint limits are variable bounds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .box import Face
from .exceptions import InputError, SolverError
from .kinematics import frame_pose_expressions
from .validation import as_finite, as_positive

if TYPE_CHECKING:
    from .robot_model import RobotModel

_PERP_EPS_M = 1e-6
_SIGN_LOWER = 0.5
SUCCESS_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
"""IPOPT return statuses that count as a converged solve (verification still decides)."""


@dataclass(frozen=True)
class NLPOptions:
    """Structural and solver options of the grasp NLP.

    Attributes:
        rim_points: Vertices ``K`` of the circumscribed rim polygon per palm (>= 6).
        regularization: Weight ``w`` [1/rad^2] of the mean squared deviation from the
            preferred posture, relative to the margin in palm radii.
        max_iter: IPOPT iteration limit.
        tol: IPOPT's overall (scaled) tolerance.
        constr_viol_tol: IPOPT's absolute constraint-violation tolerance [m, rad].
        linear_solver: IPOPT linear solver; the casadi wheel has ``"mumps"`` and
            ``"spral"`` (HSL solvers are absent).
        ipopt: Further IPOPT options, passed as they are (e.g. ``{"print_level": 5}``).
    """

    rim_points: int = 16
    regularization: float = 0.0
    max_iter: int = 200
    tol: float = 1e-8
    constr_viol_tol: float = 1e-9
    linear_solver: str = "mumps"
    ipopt: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.rim_points, int) or self.rim_points < 6:
            raise InputError("rim_points", f"must be an integer >= 6, got {self.rim_points!r}")
        if as_finite(self.regularization, "regularization") < 0.0:
            raise InputError("regularization", f"must be >= 0, got {self.regularization!r}")
        if not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise InputError("max_iter", f"must be an integer >= 1, got {self.max_iter!r}")
        for name in ("tol", "constr_viol_tol"):
            as_positive(getattr(self, name), name)
        if self.linear_solver not in ("mumps", "spral"):
            raise InputError("linear_solver", f"{self.linear_solver!r} is not in this IPOPT build; "
                                              "available: 'mumps', 'spral'")
        if not isinstance(self.ipopt, Mapping):
            raise InputError("ipopt", f"expected a mapping of IPOPT option names to values, got {self.ipopt!r}")
        object.__setattr__(self, "ipopt", MappingProxyType(dict(self.ipopt)))

    def key(self) -> tuple:
        """Hashable identity, for caching built NLPs."""
        return (self.rim_points, self.regularization, self.max_iter, self.tol, self.constr_viol_tol,
                self.linear_solver, tuple(sorted((k, repr(v)) for k, v in self.ipopt.items())))


@dataclass(frozen=True)
class NLPSolution:
    """What IPOPT returned for one solve.

    Attributes:
        theta: Joint vector of both arms at the solver's final point.
        margin_lower_bound: The margin variable ``s`` [m] (a lower bound on the exact
            margin at the solver's palm poses when the constraints hold).
        status: IPOPT's return status.
        converged: ``status`` is one of :data:`SUCCESS_STATUSES`.
        iterations: IPOPT iterations.
        time_s: Wall time of the solve [s].
        max_violation: Largest constraint violation at the final point [m or rad].
    """

    theta: np.ndarray
    margin_lower_bound: float
    status: str
    converged: bool
    iterations: int
    time_s: float
    max_violation: float


class GraspNLP:
    """The grasp NLP for one robot model (see the module docstring for the math).

    Build it with :func:`grasp_nlp` (cached); call :meth:`solve` for each box.
    """

    def __init__(self, robot: RobotModel, options: NLPOptions | None = None) -> None:
        t0 = time.perf_counter()
        self.robot = robot
        self.options = options or NLPOptions()
        K = self.options.rim_points
        n = robot.model.nv
        self.nv = n

        theta = ca.SX.sym("theta", n)
        s = ca.SX.sym("s")
        face_p = [ca.SX.sym(f"face_{k}", 12) for k in range(2)]  # R (column-major, 9), origin (3)
        mu = ca.SX.sym("mu")
        a = ca.SX.sym("a")
        rest = ca.SX.sym("rest", n)
        params = ca.vertcat(*face_p, mu, a, rest)

        palms = frame_pose_expressions(robot.model, [robot.palm_frame_ids[arm] for arm in robot.arms], theta)
        contact, closure = [], []
        for T, fp in zip(palms, face_p, strict=True):
            F = ca.reshape(fp[:9], 3, 3)
            o = fp[9:12]
            c, normal = T[:3, 3], T[:3, 2]
            d = c - o
            contact += [
                ca.dot(F[:, 2], d),
                ca.dot(F[:, 0], normal),
                ca.dot(F[:, 1], normal),
                ca.dot(F[:, 2], normal),
                ca.dot(F[:, 0], d),
                ca.dot(F[:, 1], d),
            ]
        inv_sq = 1.0 / ca.sqrt(1.0 + mu**2)
        rim_radius = a / math.cos(math.pi / K)
        for i, j in ((0, 1), (1, 0)):
            Ti, Tj = palms[i], palms[j]
            n_i = Ti[:3, 2]
            apex = Ti[:3, 3] + (a / mu) * n_i
            for k in range(K):
                phi = 2.0 * math.pi * k / K
                v = Tj[:3, 3] + rim_radius * (math.cos(phi) * Tj[:3, 0] + math.sin(phi) * Tj[:3, 1])
                dv = v - apex
                dn = ca.dot(dv, n_i)
                perp = ca.sqrt(ca.sumsqr(dv - dn * n_i) + _PERP_EPS_M**2)
                closure.append((mu * dn - perp) * inv_sq)
        closure_expr = ca.vertcat(*closure)
        g = ca.vertcat(*contact, closure_expr - s)
        objective = -s / a + self.options.regularization * ca.sumsqr(theta - rest) / n

        self._closure = ca.Function("rim_margins", [theta, params], [closure_expr])
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "mu_strategy": "adaptive",
            "tol": self.options.tol,
            "constr_viol_tol": self.options.constr_viol_tol,
            "max_iter": self.options.max_iter,
            "linear_solver": self.options.linear_solver,
        }
        ipopt.update(self.options.ipopt)
        try:
            self._solver = ca.nlpsol(
                "grasp", "ipopt", {"x": ca.vertcat(theta, s), "p": params, "f": objective, "g": g},
                {"print_time": False, "error_on_fail": False, "ipopt": ipopt},
            )
        except RuntimeError as e:
            raise SolverError(f"could not build the IPOPT solver: {e}") from e
        self._n_contact = len(contact)
        self._n_closure = len(closure)
        self.lbx = np.r_[robot.lower, -np.inf]
        self.ubx = np.r_[robot.upper, np.inf]
        self.build_time_s = time.perf_counter() - t0

    @staticmethod
    def parameters(faces: tuple[Face, Face], mu: float, palm_radius: float, rest: np.ndarray) -> np.ndarray:
        """The NLP parameter vector for two faces (in the robot's arm order)."""
        face_values = []
        for face in faces:
            T = face.T_world_face
            face_values += [T[:3, :3].reshape(-1, order="F"), T[:3, 3]]
        return np.concatenate([*face_values, [mu, palm_radius], rest])

    def bounds(self, faces: tuple[Face, Face], inset: float) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds ``(lbg, ubg)``; the face extents minus ``inset`` bound the centres."""
        lb, ub = [], []
        for face in faces:
            ex, ey = (h - inset for h in face.half_extents)
            if min(ex, ey) < 0.0:
                raise InputError("inset", f"{inset!r} m is more than face {face.name}'s half extents "
                                          f"{face.half_extents} m: no palm centre fits")
            lb += [0.0, 0.0, 0.0, _SIGN_LOWER, -ex, -ey]
            ub += [0.0, 0.0, 0.0, np.inf, ex, ey]
        lb += [0.0] * self._n_closure
        ub += [np.inf] * self._n_closure
        return np.asarray(lb), np.asarray(ub)

    def solve(self, faces: tuple[Face, Face], mu: float, palm_radius: float, inset: float,
              theta0: np.ndarray, rest: np.ndarray) -> NLPSolution:
        """Maximize the closure margin with the palms on ``faces``, starting from ``theta0``.

        Args:
            faces: The faces of the first and second arm (``robot.arms`` order).
            mu: Friction coefficient (> 0).
            palm_radius: Palm radius ``a`` [m].
            inset: Distance [m] the palm centre keeps from the face edges.
            theta0: Initial joint vector (clipped into the joint limits).
            rest: Preferred posture (the regularization's target).

        Returns:
            The solver's result, converged or not (a failed solve is a result, not an error).

        Raises:
            InputError: ``inset`` leaves no room for the palm centre on a face.
        """
        p = self.parameters(faces, mu, palm_radius, rest)
        lbg, ubg = self.bounds(faces, inset)
        theta0 = np.clip(np.asarray(theta0, dtype=float), self.robot.lower, self.robot.upper)
        s0 = float(np.min(np.asarray(self._closure(theta0, p)).ravel()))
        x0 = np.r_[theta0, s0]
        t0 = time.perf_counter()
        result = self._solver(x0=x0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=lbg, ubg=ubg)
        elapsed = time.perf_counter() - t0
        stats = self._solver.stats()
        x = np.asarray(result["x"]).ravel()
        g = np.asarray(result["g"]).ravel()
        violation = float(max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0)))
        status = str(stats.get("return_status", "unknown"))
        return NLPSolution(
            theta=x[:-1].copy(),
            margin_lower_bound=float(x[-1]),
            status=status,
            converged=status in SUCCESS_STATUSES,
            iterations=int(stats.get("iter_count", 0)),
            time_s=elapsed,
            max_violation=violation,
        )


_CACHE: dict[tuple, GraspNLP] = {}


def grasp_nlp(robot: RobotModel, options: NLPOptions | None = None) -> GraspNLP:
    """The :class:`GraspNLP` for ``robot`` and ``options``, built on first use and cached.

    The cache key holds the robot model object itself (models from
    :func:`planner.robot_model.load_robot` are cached per process too).
    """
    options = options or NLPOptions()
    key = (id(robot), options.key())
    nlp = _CACHE.get(key)
    if nlp is None or nlp.robot is not robot:
        nlp = GraspNLP(robot, options)
        _CACHE[key] = nlp
    return nlp
