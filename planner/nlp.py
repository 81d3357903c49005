"""The grasp NLP: joint angles of both arms that put the palms on two box faces in an FCGC.

Built once per robot model, structural options and obstacle layout (the planner holds
its NLPs, :class:`planner.plan.GraspPlanner`); the box faces, the friction coefficient,
the palm radius, the obstacles' poses and the preferred posture are NLP *parameters*,
so solving for another problem costs no rebuild.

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

The contact and closure rows are written in the palms' poses (:mod:`planner.grasp_rows`: the closure rows of a
cone through six invariants of the two poses), and IPOPT's Jacobian of them and Hessian of the Lagrangian are
built through the kinematic chain, not by AD of the kinematics (``NLPOptions.chain_derivatives``).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin

from .box import Face
from .clearance import ClearanceOptions, clearance_layout, clearance_terms, softmin
from .clearance_hessian import RowCurvature, pruned_constraint_jacobian, pruned_lagrangian_hessian
from .exceptions import InputError, SolverError
from .grasp_rows import GraspRows, rim_radius
from .kinematics import frame_expressions
from .obstacles import MAX_BOXES, Obstacles
from .threads import FunctionPool, symbolic
from .validation import as_finite, as_integer, as_positive, describe, short_repr

if TYPE_CHECKING:
    from .problem import GraspProblem
    from .robot_model import RobotModel

_PERP_EPS_M = 1e-6
_SIGN_LOWER = 0.5
SUCCESS_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
"""IPOPT return statuses that count as a converged solve (verification still decides)."""
DEADLINE_STATUS = "User_Requested_Stop"
"""IPOPT's status when :class:`Deadline` stopped a solve (the planner's time budget ran out)."""


CAP_STATUS = "Maximum_Iterations_Exceeded"
"""The status of a solve stopped by its ``max_iter`` cap (:meth:`GraspNLP.solve`): IPOPT's own name."""


STALL_STATUS = "Infeasibility_Stalled"
"""The status of a solve that :class:`Deadline` stopped by its :class:`Stall` rule: its rows still far from
holding and hardly nearer than some iterations before (not converged)."""


@dataclass(frozen=True)
class Stall:
    """When a capped solve has stalled: from iteration ``after`` on, its largest row violation (the
    amount by which a row leaves its bounds, [m or rad]) is above ``violation`` and above ``ratio``
    times its violation ``window`` iterations before. :class:`Deadline` then stops it
    (:data:`STALL_STATUS`). A rule on iterations, so the solve's result does not depend on the machine.

    Attributes:
        after: First iteration the rule reads.
        window: Iterations back to the violation it is compared with (``<= after``).
        violation: Above this [m or rad] a violation counts as far from holding.
        ratio: A violation above this fraction of its value ``window`` iterations before has stalled.
    """

    after: int = 18
    window: int = 8
    violation: float = 1e-2
    ratio: float = 0.8

    def __post_init__(self) -> None:
        as_integer(self.after, "after", minimum=1)
        as_integer(self.window, "window", minimum=1)
        if self.window > self.after:
            raise InputError("window", f"must be <= after ({self.after}), got {self.window!r}")
        as_positive(self.violation, "violation")
        as_positive(self.ratio, "ratio")


BOUND_STATUS = "Relaxation_Bound_Reached"
"""The status of a clearance solve that :class:`Deadline` stopped at an iterate that keeps every row
(to :data:`SLACK_HOLDS_M` or ``constr_viol_tol`` if larger, each elastic slack at most :data:`SLACK_HOLDS_M`;
the verification's tolerances are 1e-6) with a margin within
:data:`BOUND_TOLERANCE_M` of the optimum of the same NLP without the clearance rows, from which it
started (:meth:`GraspNLP.solve`'s ``margin_bound``). That NLP's feasible set contains this one's, so a
larger margin would need a larger local optimum of it than the one IPOPT found from the same start: the
solve is done (a local rule, as IPOPT's own convergence is), and counts as converged
(:data:`CONVERGED_STATUSES`)."""

PAIR_BOUND_STATUS = "Pair_Bound_Reached"
"""The status of a solve without clearance rows that :class:`Deadline` stopped at an iterate that keeps every
row (to :data:`SLACK_HOLDS_M` or ``constr_viol_tol`` if larger) with a margin within :data:`BOUND_TOLERANCE_M`
of :meth:`GraspNLP.pair_bound`, the most any posture with the palms on those faces reaches in these rows: the
solve is done, at an optimum (:data:`CONVERGED_STATUSES`). With the regularization at 0 (the default) the
optimal postures form a set (coaxial palms anywhere on the faces), along which IPOPT kept moving after it had
reached the bound: ``NLPOptions.pair_bound_stop``."""

CONVERGED_STATUSES = SUCCESS_STATUSES | {BOUND_STATUS, PAIR_BOUND_STATUS}
"""The statuses of a solve whose result is an optimum (:attr:`NLPSolution.converged`)."""

BOUND_TOLERANCE_M = 1e-9
"""How far below the relaxation's margin a bound-reached iterate may be [m]."""

SLACK_HOLDS_M = 1e-8
"""An elastic slack at most this [m] counts as zero: its clearance row holds to within it (IPOPT's
interior point leaves a slack at its lower bound 0 about ``tol`` above it). Both the bound stop and the planner's
reading of an elastic solve (:class:`planner.lazy_clearance.ClearanceUse`) use it; the bound stop also takes
every row within it as holding (at IPOPT's 1e-9 ``constr_viol_tol`` a solve at the bound ran on, 16 of its 42
iterations on dual_panda-0047, with rows 1e-9 to 9e-9 short; the verification's tolerances are 1e-6)."""


def _violation(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """The largest amount [m or rad] by which the rows ``g`` leave their bounds (0: every row holds)."""
    return float(max(np.max(lbg - g, initial=0.0), np.max(g - ubg, initial=0.0)))


@dataclass(frozen=True)
class _Bound:
    """What :class:`Deadline` checks for the bound stop: the margin variable's index, the margin to
    reach, the constraint bounds and their tolerance, and where the elastic slacks are in ``x``."""

    s_index: int
    margin_m: float
    lbg: np.ndarray
    ubg: np.ndarray
    tolerance: float
    slack_from: int | None = None

    def reached(self, x: np.ndarray, g: np.ndarray) -> bool:
        if x[self.s_index] < self.margin_m - BOUND_TOLERANCE_M:
            return False
        if self.slack_from is not None and np.max(x[self.slack_from:], initial=0.0) > SLACK_HOLDS_M:
            return False
        return _violation(g, self.lbg, self.ubg) <= self.tolerance


class Deadline(ca.Callback):
    """IPOPT's iteration callback that stops a solve at a wall-clock deadline, an iteration cap, a
    margin bound, when its rows' violation stalls (:class:`Stall`), or when another thread cancels it.

    IPOPT calls it after every iteration; it returns 1 (stop: ``User_Requested_Stop``)
    once ``time.perf_counter()`` has passed the deadline of the calling thread, once
    the solve has run its iteration cap, or once the iterate reaches a margin bound while keeping
    every constraint (:meth:`set`; by default none of them); :attr:`reason` says which. One IPOPT
    iteration of the grasp NLP takes about 0.5 ms, so a solve ends at most one iteration
    past its deadline. The options of a built casadi solver cannot change between calls,
    so IPOPT's own ``max_wall_time`` and ``max_iter`` cannot follow a per-plan budget or a
    per-solve cap; this callback can. Measured on the grasp NLP, it costs under 5 % of a solve.

    Args:
        nx: Number of decision variables. ng: Number of constraint rows.
        n_params: Number of parameters (the callback's inputs are casadi's nlpsol outputs).
    """

    _X, _G = ca.nlpsol_out().index("x"), ca.nlpsol_out().index("g")

    def __init__(self, nx: int, ng: int, n_params: int) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_params, "f": 1}
        self._local = threading.local()
        self.construct("deadline", {})

    def set(self, deadline: float, max_iter: int | None = None, bound: _Bound | None = None,
            cancel: threading.Event | None = None, stall: tuple[Stall, np.ndarray, np.ndarray] | None = None) -> None:
        """Stop this thread's next solve once ``time.perf_counter()`` passes ``deadline`` [s], after
        ``max_iter`` iterations (None: IPOPT's own limit), at an iterate that reaches ``bound``, once another
        thread sets ``cancel``, or, with ``stall`` (the rule and the rows' bounds ``lbg``, ``ubg``), once the
        rows' violation has stalled (:class:`Stall`)."""
        local = self._local
        local.deadline = float(deadline)
        local.calls_left = math.inf if max_iter is None else int(max_iter) + 1  # iteration 0 is a call
        local.bound = bound
        local.cancel = cancel
        local.stall = stall
        local.violations = []
        local.reason = None

    @property
    def reason(self) -> str | None:
        """Why this thread's last solve was stopped: "deadline", "cap", "bound", "cancel" or None (IPOPT ended
        it)."""
        return getattr(self._local, "reason", None)

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        return ca.Sparsity.scalar() if name == "f" else ca.Sparsity.dense(self._sizes.get(name, 0), 1)

    def has_eval_buffer(self) -> bool:
        return True  # eval_buffer: the iterate as numpy views of casadi's buffers, no DM copies

    def eval_buffer(self, arg: list, res: list) -> int:
        """IPOPT's iteration: ``arg`` the nlpsol outputs' buffers (valid during the call), ``res[0]`` the
        stop flag."""
        np.frombuffer(res[0], dtype=float)[0] = float(self.stop(np.frombuffer(arg[self._X], dtype=float),
                                                                np.frombuffer(arg[self._G], dtype=float)))
        return 0

    def stop(self, x: np.ndarray, g: np.ndarray) -> bool:
        """Whether to stop this thread's solve at the iterate ``x`` with rows ``g`` (and why: :attr:`reason`)."""
        local = self._local
        local.calls_left = getattr(local, "calls_left", math.inf) - 1
        bound = getattr(local, "bound", None)
        if bound is not None and bound.reached(x, g):
            local.reason = "bound"  # a result, even at the deadline
        elif time.perf_counter() > getattr(local, "deadline", math.inf):
            local.reason = "deadline"
        elif (cancel := getattr(local, "cancel", None)) is not None and cancel.is_set():
            local.reason = "cancel"
        elif local.calls_left <= 0:
            local.reason = "cap"
        elif (stall := getattr(local, "stall", None)) is not None and self._stalled(local.violations, g, *stall):
            local.reason = "stall"
        else:
            return False
        return True

    @staticmethod
    def _stalled(violations: list[float], g: np.ndarray, rule: Stall, lbg: np.ndarray, ubg: np.ndarray) -> bool:
        """Record the iterate's row violation (``violations[k]``: after iteration ``k``) and apply ``rule``."""
        violations.append(_violation(g, lbg, ubg))
        k = len(violations) - 1
        if k < rule.after:
            return False
        return violations[k] > rule.violation and violations[k] > rule.ratio * violations[k - rule.window]


MUMPS_UNSCALED = MappingProxyType({"mumps_permuting_scaling": 0, "mumps_scaling": 0})
"""IPOPT options the grasp NLPs get with MUMPS (:attr:`NLPOptions.ipopt` overrides them): MUMPS neither
permutes nor scales the KKT matrix (IPOPT's defaults are 7 and 77: MUMPS's automatic choices). The NLPs
are small (13-15 variables and 48 rows without the clearance rows) and their rows are in metres and
radians. On the planner's recorded solves of the first 60 suite problems without the clearance rows
(one-off replays, each solve both ways in one process): 9-13 % less time per iteration on each built-in
robot, the same statuses on 177 of 178 solves, converged margins within 1e-12 m. Whole plans: see
``README.md`` (Speed, stop 36)."""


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
        ipopt: Further IPOPT options, passed as they are (e.g. ``{"print_level": 5}``), on top of
            the planner's (:data:`MUMPS_UNSCALED` with MUMPS).
        clearance: Collision avoidance (:mod:`planner.clearance`): the arms' spheres keep
            this clearance from the box, the obstacles, the table and each other. None
            turns it off (the verification still checks collisions).
        chain_derivatives: IPOPT's Jacobian of the contact and closure rows and their share of the
            Lagrangian's Hessian through the kinematic chain (:mod:`planner.grasp_rows`), in the NLP
            without clearance rows and in the pruned derivatives of the one with them; False: casadi's
            AD of the same rows (``python -m planner.benchmarks.solver_options`` compares both).
        pair_bound_stop: A solve without clearance rows (and with ``regularization`` 0) stops at the
            first iterate that keeps every row at :meth:`GraspNLP.pair_bound` (:data:`PAIR_BOUND_STATUS`).
    """

    rim_points: int = 16
    regularization: float = 0.0
    max_iter: int = 200
    tol: float = 1e-8
    constr_viol_tol: float = 1e-9
    linear_solver: str = "mumps"
    ipopt: Mapping[str, object] = field(default_factory=dict)
    clearance: ClearanceOptions | None = field(default_factory=ClearanceOptions)
    chain_derivatives: bool = True
    pair_bound_stop: bool = True

    def __post_init__(self) -> None:
        as_integer(self.rim_points, "rim_points", minimum=6)
        if as_finite(self.regularization, "regularization") < 0.0:
            raise InputError("regularization", f"must be >= 0, got {self.regularization!r}")
        as_integer(self.max_iter, "max_iter", minimum=1)
        for name in ("tol", "constr_viol_tol"):
            as_positive(getattr(self, name), name)
        if self.linear_solver not in ("mumps", "spral"):
            raise InputError("linear_solver", f"{short_repr(self.linear_solver)} is not in this IPOPT build; "
                                              "available: 'mumps', 'spral'")
        if not isinstance(self.ipopt, Mapping):
            raise InputError("ipopt", f"expected a mapping of IPOPT option names to values, got {describe(self.ipopt)}")
        object.__setattr__(self, "ipopt", MappingProxyType(dict(self.ipopt)))
        if self.clearance is not None and not isinstance(self.clearance, ClearanceOptions):
            raise InputError("clearance", f"expected ClearanceOptions or None, got {describe(self.clearance)}")
        for name in ("chain_derivatives", "pair_bound_stop"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(name, f"expected True or False, got {describe(getattr(self, name))}")

    def key(self) -> tuple:
        """Hashable identity, for caching built NLPs."""
        return (self.rim_points, self.regularization, self.max_iter, self.tol, self.constr_viol_tol,
                self.linear_solver, tuple(sorted((k, repr(v)) for k, v in self.ipopt.items())), self.clearance,
                self.chain_derivatives, self.pair_bound_stop)


@dataclass(frozen=True)
class NLPSolution:
    """What IPOPT returned for one solve.

    Attributes:
        theta: Joint vector of both arms at the solver's final point.
        margin_lower_bound: The margin variable ``s`` [m] (a lower bound on the exact
            margin at the solver's palm poses when the constraints hold).
        status: IPOPT's return status.
        converged: ``status`` is one of :data:`CONVERGED_STATUSES` (IPOPT converged, or the
            bound stop of :data:`BOUND_STATUS`).
        iterations: IPOPT iterations.
        time_s: Wall time of the solve [s].
        max_violation: Largest constraint violation at the final point [m or rad] (of the
            elastic rows, slack included, for :meth:`GraspNLP.solve_elastic`).
        clearance_slack_m: The largest clearance slack of an elastic solve [m] (0: every
            clearance row holds; always 0 for :meth:`GraspNLP.solve`).
        function_times_s: Wall time [s] the solve spent in each of casadi's functions, from its
            statistics (:data:`FUNCTION_TIMES`: ``"hess_lag"``, ``"jac_g"``, ``"g"``, ``"callback"``);
            what ``python -m planner.benchmarks.solver_options`` reports per iteration.
    """

    theta: np.ndarray
    margin_lower_bound: float
    status: str
    converged: bool
    iterations: int
    time_s: float
    max_violation: float
    clearance_slack_m: float = 0.0
    function_times_s: Mapping[str, float] = field(default_factory=dict)


FUNCTION_TIMES = {"hess_lag": "t_wall_nlp_hess_l", "jac_g": "t_wall_nlp_jac_g", "g": "t_wall_nlp_g",
                  "callback": "t_wall_callback_fun"}
""":attr:`NLPSolution.function_times_s`'s names -> the keys of casadi's solver statistics they come from."""


class GraspNLP:
    """The grasp NLP for one robot model (see the module docstring for the math).

    Build it once (its structure depends on the robot, ``options`` and the obstacle layout's
    *shape*: :func:`obstacle_layout`); call :meth:`solve` for each problem.
    """

    @symbolic
    def __init__(self, robot: RobotModel, options: NLPOptions | None = None, *, table: bool = False,
                 n_obstacles: int = 0) -> None:
        t0 = time.perf_counter()
        self.robot = robot
        self.options = options or NLPOptions()
        self.table = bool(table)
        self.n_obstacles = int(n_obstacles)
        if self.options.clearance is None and (self.table or self.n_obstacles):
            raise InputError("clearance", "obstacles and a table need collision avoidance (clearance is None)")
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

        clearance = self.options.clearance
        spheres = robot.spheres if clearance is not None else None
        sphere_joints = sorted({sp.joint for sp in spheres.spheres}) if spheres is not None else []
        joint_frames = [robot.model.getFrameId(robot.model.names[j], pin.FrameType.JOINT) for j in sphere_joints]
        frames = frame_expressions(robot.model, [robot.palms[arm].frame_id for arm in robot.arms] + joint_frames,
                                   theta)
        palms = [frame.pose() for frame in frames[:2]]
        joint_poses = dict(zip(sphere_joints, (frame.pose() for frame in frames[2:]), strict=True))
        grasp_rows = GraspRows(frames[:2], face_p, mu, a, K, _PERP_EPS_M)
        contact, closure_expr = grasp_rows.contact, grasp_rows.closure
        self._closure = ca.Function("rim_margins", [theta, params], [closure_expr])
        rows = [contact, closure_expr - s]
        self.clearance_names: tuple[str, ...] = ()
        if clearance is not None:
            box_p = ca.SX.sym("box", 15)  # B (column-major, 9), centre (3), half sizes (3)
            table_p = ca.SX.sym("table_height") if self.table else None
            obstacle_p = [ca.SX.sym(f"obstacle_{k}", 15) for k in range(self.n_obstacles)]

            def box_of(v: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
                return ca.reshape(v[:9], 3, 3), v[9:12], v[12:15]

            layout = clearance_layout(robot, spheres, clearance)
            families = clearance_terms(spheres, layout, joint_poses, palms, box_of(box_p), table_p,
                                       [box_of(v) for v in obstacle_p], a,
                                       [robot.palms[arm].thickness_m for arm in robot.arms], clearance)
            named = [(name, softmin(ca.vertcat(*terms), clearance.sharpness)) for name, terms in families]
            self.clearance_names = tuple(name for name, _ in named)
            self._first_clearance_row = sum(r.numel() for r in rows)
            clearance_rows, intermediates = {}, None
            if clearance.pruned_hessian or clearance.pruned_jacobian:  # the terms again, of symbolic poses
                z, z_of_theta, blocks = [], [], []

                def symbolic(label: str, T: ca.SX) -> ca.SX:
                    R, t = ca.SX.sym(f"{label}_R", 3, 3), ca.SX.sym(f"{label}_t", 3)
                    blocks.append(range(12 * len(blocks), 12 * len(blocks) + 12))
                    z.extend([ca.vec(R), t])
                    z_of_theta.extend([ca.vec(T[:3, :3]), T[:3, 3]])
                    return ca.vertcat(ca.horzcat(R, t), ca.DM([[0.0, 0.0, 0.0, 1.0]]))

                posed = clearance_terms(spheres, layout, {j: symbolic(f"joint{j}", T) for j, T in joint_poses.items()},
                                        [symbolic(f"palm{k}", T) for k, T in enumerate(palms)], box_of(box_p),
                                        table_p, [box_of(v) for v in obstacle_p], a,
                                        [robot.palms[arm].thickness_m for arm in robot.arms], clearance)
                intermediates = (ca.vertcat(*z), ca.vertcat(*z_of_theta), blocks)
                clearance_rows = {self._first_clearance_row + i: terms for i, (_, terms) in enumerate(posed)}
            rows += [expr for _, expr in named]
            params = ca.vertcat(params, box_p, *([table_p] if table_p is not None else []), *obstacle_p)
            self._clearance = ca.Function("clearances", [theta, params], [ca.vertcat(*(e for _, e in named))])
        g = ca.vertcat(*rows)
        objective = -s / a + self.options.regularization * ca.sumsqr(theta - rest) / n

        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "mu_strategy": "adaptive",
            "tol": self.options.tol,
            "constr_viol_tol": self.options.constr_viol_tol,
            "max_iter": self.options.max_iter,
            "linear_solver": self.options.linear_solver,
        }
        if self.options.linear_solver == "mumps":
            ipopt.update(MUMPS_UNSCALED)
        ipopt.update(self.options.ipopt)
        x = ca.vertcat(theta, s)
        nlp = {"x": x, "p": params, "f": objective, "g": g}
        self._deadline = Deadline(x.numel(), g.numel(), params.numel())  # per calling thread: shared by the copies
        # calc_lam_p: casadi's multipliers of the parameters, an extra derivative evaluation after every solve that
        # nothing reads (one-off A/Bs: the same solves and plans; summed plan time on the first 60 suite problems -5 %
        # on dual_ur5, -1.5 % on dual_panda, 0 on Baxter)
        solver_options: dict = {"print_time": False, "error_on_fail": False, "ipopt": ipopt,
                                "iteration_callback": self._deadline, "calc_lam_p": False}
        closure_f, clearance_f = self._closure, getattr(self, "_clearance", None)
        n_clear = len(self.clearance_names)
        weight = clearance.elastic_weight if clearance is not None and n_clear else None
        elastic, elastic_deadline = None, None
        if weight is not None:  # the same rows, each clearance row short by a penalized slack (solve_elastic)
            sigma = ca.SX.sym("sigma", n_clear)
            n_hard = g.numel() - n_clear
            elastic = {"x": ca.vertcat(theta, s, sigma), "p": params, "f": objective + weight * ca.sum1(sigma),
                       "g": g + ca.vertcat(ca.SX(n_hard, 1), sigma)}
            elastic_deadline = Deadline(x.numel() + n_clear, g.numel(), params.numel())
        self._elastic_deadline = elastic_deadline
        pruned_hessian = clearance is not None and clearance.pruned_hessian and bool(self.clearance_names)
        pruned_jacobian = clearance is not None and clearance.pruned_jacobian and bool(self.clearance_names)
        chained = self.options.chain_derivatives and not self.clearance_names
        chain = grasp_rows if self.options.chain_derivatives else None  # (the pruned rows' functions take it too)

        def solvers() -> tuple[ca.Function, ca.Function | None, RowCurvature | None]:
            """The IPOPT solver of the NLP, that of its elastic form (None without one) and, with the pruned
            Hessian or Jacobian, the row curvature both share, built here: no two sets of solvers share a Function (a
            serialized copy of the first set's Hessian planned baxter_on_table differently in the last bits,
            tests/test_threads.py)."""
            hard = dict(solver_options)
            soft = None if elastic is None else {**solver_options, "iteration_callback": elastic_deadline}
            curvature = None
            if pruned_hessian or pruned_jacobian:
                curvature = RowCurvature(theta, params, clearance_rows, clearance.sharpness,
                                         intermediates=intermediates)
            if chained:  # the rows alone: their derivatives through the chain (planner.grasp_rows)
                hard["jac_g"], hard["hess_lag"] = grasp_rows.functions(x, params, objective, s)
            forms = [(hard, x, objective, g, "grasp")]
            if soft is not None:
                forms.append((soft, elastic["x"], elastic["f"], elastic["g"], "grasp_elastic"))
            for options, variables, f, rows_g, label in forms:
                if pruned_hessian:
                    options["hess_lag"] = pruned_lagrangian_hessian(variables, params, f, rows_g, theta, curvature,
                                                                    f"{label}_hess_lag", grasp=chain)
                if pruned_jacobian:
                    options["jac_g"] = pruned_constraint_jacobian(variables, params, rows_g, theta, curvature,
                                                                  f"{label}_jac_g", grasp=chain)
            try:
                return (ca.nlpsol("grasp", "ipopt", nlp, hard),
                        None if soft is None else ca.nlpsol("grasp_elastic", "ipopt", elastic, soft), curvature)
            except RuntimeError as e:
                raise SolverError(f"could not build the IPOPT solver: {e}") from e

        def copy():
            solver, elastic_solver, _ = solvers()
            return solver, closure_f.expand(), clearance_f and clearance_f.expand(), elastic_solver

        self._solver, first_elastic, self._curvature = solvers()
        self._functions = FunctionPool(  # one nlpsol must never run twice at once: copies for threads
            (self._solver, closure_f, clearance_f, first_elastic), copy)  # (no reference to self: no cycle)
        self._n_contact = contact.numel()
        self._n_closure = closure_expr.numel()
        self._n_clearance = n_clear
        self.lbx = np.r_[robot.lower, -np.inf]
        self.ubx = np.r_[robot.upper, np.inf]
        self.build_time_s = time.perf_counter() - t0

    @property
    def function(self) -> ca.Function:
        """The NLP as a CasADi Function ``(x, p) -> (f, g)``, ``x = (theta, s)``: what IPOPT solves, for
        composing it into a larger problem (the pick's key postures, :mod:`planner.pick.postures`)."""
        return self._solver.oracle()

    def pair_bound(self, faces: tuple[Face, Face], mu: float, palm_radius: float) -> float | None:
        """The largest margin ``s`` [m] the closure rows admit with the palms on ``faces`` (None unless the faces
        face each other, parallel, apart): on their faces the palms are parallel, ``w`` apart, and each row of a
        vertex ``v`` of the other palm's polygon (radius ``r = a / cos(pi/K)``) is
        ``(mu w - a - sqrt(|delta + v|^2 + eps^2)) / sqrt(1 + mu^2)`` with ``delta`` the lateral offset of the
        centres; the mean of ``|delta + v_k|^2`` over the polygon's vertices is ``|delta|^2 + r^2``, so some
        vertex has ``|delta + v_k| >= r`` and ``s <= (mu w - a - sqrt(r^2 + eps^2)) / sqrt(1 + mu^2)``, which
        coaxial palms reach."""
        n0, n1 = faces[0].T_world_face[:3, 2], faces[1].T_world_face[:3, 2]
        if float(n0 @ n1) > -1.0 + 1e-12:
            return None
        w = float(n0 @ (faces[1].T_world_face[:3, 3] - faces[0].T_world_face[:3, 3]))
        if w <= 0.0:
            return None
        r = rim_radius(palm_radius, self.options.rim_points)
        return (mu * w - palm_radius - math.sqrt(r * r + _PERP_EPS_M * _PERP_EPS_M)) / math.sqrt(1.0 + mu * mu)

    @staticmethod
    def parameters(faces: tuple[Face, Face], mu: float, palm_radius: float, rest: np.ndarray) -> np.ndarray:
        """The NLP parameter vector for two faces (in the robot's arm order)."""
        face_values = []
        for face in faces:
            T = face.T_world_face
            face_values += [T[:3, :3].reshape(-1, order="F"), T[:3, 3]]
        return np.concatenate([*face_values, [mu, palm_radius], rest])

    def environment_parameters(self, faces: tuple[Face, Face], obstacles: Obstacles) -> np.ndarray:
        """Parameters of the collision-avoidance rows: the object box (rebuilt from the first
        face: its frame, centre and half sizes), the table height and the obstacle boxes."""
        if self.options.clearance is None:
            return np.zeros(0)
        if obstacle_layout(obstacles) != (self.table, self.n_obstacles):
            raise InputError("obstacles", f"this NLP was built for table={self.table} and {self.n_obstacles} "
                                          "obstacle box slots; build one for this layout (obstacle_layout)")
        face = faces[0]
        T = face.T_world_face
        half = np.r_[face.half_extents, 0.5 * face.width]
        values = [T[:3, :3].reshape(-1, order="F"), T[:3, 3] + half[2] * T[:3, 2], half]
        if self.table:
            values.append([obstacles.table_height_m])
        for box in obstacles.boxes:
            values += [box.pose[:3, :3].reshape(-1, order="F"), box.pose[:3, 3], box.half_size]
        values += [_PARKED_BOX] * (self.n_obstacles - len(obstacles.boxes))
        return np.concatenate(values)

    def parameter_vector(self, problem: GraspProblem, faces: tuple[Face, Face]) -> np.ndarray:
        """Every NLP parameter for ``problem`` with the palms on ``faces`` (the rest posture preferred)."""
        problem = problem.for_robot(self.robot)  # no-op for a planner's problem: its palm radius is resolved
        return np.r_[self.parameters(faces, problem.mu, problem.palm_radius, self.robot.rest),
                     self.environment_parameters(faces, problem.obstacles)]

    def pruned_groups(self, theta: np.ndarray, problem: GraspProblem,
                      faces: tuple[Face, Face]) -> dict[str, tuple[int, int]]:
        """Per clearance row whose Hessian is pruned (:mod:`planner.clearance_hessian`): how many of its term
        groups IPOPT's Hessian evaluates at ``theta``, and how many it has (empty: no pruned row)."""
        if self._curvature is None:
            return {}
        counts = self._curvature.evaluated_groups(theta, self.parameter_vector(problem, faces))
        return {self.clearance_names[r - self._first_clearance_row]: n for r, n in counts.items()}

    def clearances(self, theta: np.ndarray, problem: GraspProblem, faces: tuple[Face, Face]) -> dict[str, float]:
        """Values of the clearance rows (:attr:`clearance_names`) at ``theta`` [m]."""
        if not self.clearance_names:
            return {}
        with self._functions.checkout() as (_, _, clearance, _):
            values = np.asarray(clearance(theta, self.parameter_vector(problem, faces))).ravel()
        return dict(zip(self.clearance_names, (float(v) for v in values), strict=True))

    def clearance_satisfied(self, theta: np.ndarray, problem: GraspProblem, faces: tuple[Face, Face]) -> bool:
        """Every clearance row holds at ``theta`` (to 1e-9 m)."""
        required = self.options.clearance.clearance_m if self.options.clearance is not None else 0.0
        return all(v >= required - 1e-9 for v in self.clearances(theta, problem, faces).values())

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
        if self._n_clearance:
            lb += [self.options.clearance.clearance_m] * self._n_clearance
            ub += [np.inf] * self._n_clearance
        return np.asarray(lb), np.asarray(ub)

    def solve(self, problem: GraspProblem, faces: tuple[Face, Face], theta0: np.ndarray, *,
              deadline: float = math.inf, max_iter: int | None = None,
              margin_bound: float | None = None, cancel: threading.Event | None = None,
              stall: Stall | None = None) -> NLPSolution:
        """Maximize the closure margin of ``problem`` with the palms on ``faces``, starting from ``theta0``.

        Args:
            problem: The problem (mu, palm radius, face inset, obstacles matching the NLP's layout).
            faces: The faces of the first and second arm (``robot.arms`` order), of ``problem.box``.
            theta0: Initial joint vector (clipped into the joint limits).
            deadline: ``time.perf_counter()`` value [s] after which IPOPT stops
                (:data:`DEADLINE_STATUS`); default: none.
            max_iter: Stop after this many iterations (:data:`CAP_STATUS`; None: the
                options' ``max_iter``): a cheap try from a doubtful start.
            margin_bound: The optimal margin [m] of this problem on ``faces`` without the
                clearance rows, from the optimum ``theta0`` is (or None): a clearance solve
                stops (:data:`BOUND_STATUS`, converged) at the first iterate that keeps every
                row and reaches it. Measured on the benchmark suite, such iterates came
                after 17-42 of the 50-150 iterations IPOPT took to converge, at the same margin.
            cancel: An event another thread may set to stop the solve at its next iteration
                (:data:`DEADLINE_STATUS`): a solve run ahead of the search that the search does not need
                (:mod:`planner.speculation`).
            stall: Stop once the rows' violation has stalled (:class:`Stall`, :data:`STALL_STATUS`); None:
                never (the planner's capped solves from seeds off the faces get
                :attr:`~planner.plan.PlannerOptions.screen_stall`).

        Returns:
            The solver's result, converged or not (a failed solve is a result, not an error).

        Raises:
            InputError: The inset leaves no room for the palm centre on a face, or the
                obstacles do not match the NLP's layout.
        """
        return self._solve(problem, faces, theta0, deadline, max_iter, margin_bound, elastic=False, cancel=cancel,
                           stall=stall)

    @property
    def elastic(self) -> bool:
        """Whether :meth:`solve_elastic` is available (clearance rows and ``elastic_weight`` set)."""
        return self._elastic_deadline is not None

    def solve_elastic(self, problem: GraspProblem, faces: tuple[Face, Face], theta0: np.ndarray, *,
                      deadline: float = math.inf, max_iter: int | None = None,
                      margin_bound: float | None = None) -> NLPSolution:
        """:meth:`solve` with each clearance row allowed to fall short by a slack ``sigma_r >= 0``,
        at a cost of ``elastic_weight * sum(sigma)`` (the elastic mode of an exact-penalty method).

        Always feasible, so IPOPT does not stop at "infeasible" from a seed deep in a collision:
        it trades the margin against the slack, and the sphere rows, conservative by design,
        no longer reject a posture the meshes show is free. The verification's meshes decide.
        Measured on the benchmark problems whose optimum without the rows collides, it
        verified grasps the hard clearance NLP stopped on as infeasible, in fewer iterations.
        The result's ``clearance_slack_m`` is the largest slack (0: every row holds).

        Raises:
            InputError: As :meth:`solve`; or the NLP has no elastic form (:attr:`elastic`).
        """
        if not self.elastic:
            raise InputError("elastic_weight", "this NLP has no clearance rows or was built with "
                                               "elastic_weight=None: it has no elastic form")
        return self._solve(problem, faces, theta0, deadline, max_iter, margin_bound, elastic=True)

    def _solve(self, problem: GraspProblem, faces: tuple[Face, Face], theta0: np.ndarray, deadline: float,
               max_iter: int | None, margin_bound: float | None, *, elastic: bool,
               cancel: threading.Event | None = None, stall: Stall | None = None) -> NLPSolution:
        problem = problem.for_robot(self.robot)  # no-op for a planner's problem: its palm radius is resolved
        base = self.parameters(faces, problem.mu, problem.palm_radius, self.robot.rest)
        p = np.r_[base, self.environment_parameters(faces, problem.obstacles)]
        lbg, ubg = self.bounds(faces, problem.inset_m)
        theta0 = np.minimum(np.maximum(np.asarray(theta0, dtype=float), self.robot.lower), self.robot.upper)
        m = self._n_clearance
        with self._functions.checkout() as (solver, closure, clearance, elastic_solver):
            s0 = float(np.min(np.asarray(closure(theta0, base)).ravel()))
            if elastic:  # each slack starts where its row stands: the seed is feasible
                short = self.options.clearance.clearance_m - np.asarray(clearance(theta0, p)).ravel()
                args = dict(x0=np.r_[theta0, s0, np.maximum(short, 0.0)], lbx=np.r_[self.lbx, np.zeros(m)],
                            ubx=np.r_[self.ubx, np.full(m, np.inf)])
                solver, callback = elastic_solver, self._elastic_deadline
            else:
                args = dict(x0=np.r_[theta0, s0], lbx=self.lbx, ubx=self.ubx)
                callback = self._deadline
            bound, top = None, None
            tolerance = max(self.options.constr_viol_tol, SLACK_HOLDS_M)
            if margin_bound is not None and m:  # (without clearance rows the solve is that optimum)
                bound = _Bound(self.nv, float(margin_bound), lbg, ubg, tolerance, self.nv + 1 if elastic else None)
            elif not m and self.options.pair_bound_stop and self.options.regularization == 0.0:
                top = self.pair_bound(faces, problem.mu, problem.palm_radius)
                bound = None if top is None else _Bound(self.nv, top, lbg, ubg, tolerance)
            t0 = time.perf_counter()
            callback.set(deadline, max_iter, bound, cancel, None if stall is None else (stall, lbg, ubg))
            result = solver(p=p, lbg=lbg, ubg=ubg, **args)
            elapsed = time.perf_counter() - t0
            stats = solver.stats()
            reason = callback.reason
        x = np.asarray(result["x"]).ravel()
        g = np.asarray(result["g"]).ravel()
        slack = 0.0
        if elastic:
            slack = float(max(np.max(x[self.nv + 1:], initial=0.0), 0.0))
            x = x[:self.nv + 1]
        violation = _violation(g, lbg, ubg)
        status = str(stats.get("return_status", "unknown"))
        if status == DEADLINE_STATUS and reason not in ("deadline", "cancel"):  # the callback's cap, bound or stall
            status = {"bound": BOUND_STATUS if top is None else PAIR_BOUND_STATUS,
                      "stall": STALL_STATUS}.get(reason, CAP_STATUS)
        return NLPSolution(
            theta=x[:-1].copy(),
            margin_lower_bound=float(x[-1]),
            status=status,
            converged=status in CONVERGED_STATUSES,
            iterations=int(stats.get("iter_count", 0)),
            time_s=elapsed,
            max_violation=violation,
            clearance_slack_m=slack,
            function_times_s={name: float(stats.get(key, 0.0)) for name, key in FUNCTION_TIMES.items()},
        )


OBSTACLE_SLOTS = (0, 1, 2, 4, 8, 16, MAX_BOXES)
"""The obstacle box slots an NLP is built with: a problem with ``n`` boxes is solved by the NLP
with the fewest slots ``>= n``, its unused slots holding a box parked far from the robot
(its clearance row is then about 2 km and inactive). So a planner builds at most
``2 x len(OBSTACLE_SLOTS)`` NLP structures however many distinct box counts it sees (one
per count grew without limit, about 6 MB and 0.1 s per box each on Baxter), and the
counts a problem file usually holds (0 or 1) get an NLP of exactly their size."""

_PARKED_BOX = np.r_[np.eye(3).reshape(-1, order="F"), [0.0, 0.0, -2000.0], [0.01, 0.01, 0.01]]
"""An unused obstacle slot: a 2 cm cube 2 km below the world origin (inputs stay within 1 km)."""


def obstacle_layout(obstacles: Obstacles) -> tuple[bool, int]:
    """The *shape* of an NLP that holds ``obstacles``: ``(has a table, obstacle box slots)``,
    the slots the fewest of :data:`OBSTACLE_SLOTS` that hold its boxes."""
    n = len(obstacles.boxes)
    return obstacles.table_height_m is not None, next(k for k in OBSTACLE_SLOTS if k >= n)
