"""The squeeze and the payload of a grasp, as second-order cone programs (clarabel).

For two palms with contact variables ``x_1, x_2`` (:mod:`planner.load.contact`) the object
is in equilibrium when the palms' wrenches about its centre of mass cancel the load::

    sum_i [f_i ; m_i + (c_i - com) x f_i] + L = 0,      L = s (m [g ; 0] + d)

with ``s`` the safety factor, ``m`` the mass, ``g`` gravity and ``d`` the disturbance
wrench at the centre of mass. Every rim point's force lies in its Coulomb cone (a
second-order cone) with a non-negative normal load, and the joint torques
``tau = g(q) + sum_i J_i^T w_i`` (:mod:`planner.load.torques`) are linear in ``x``, so:

- :func:`hold`: the least squeeze ``max_i N_i`` (``N_i`` the palm's total normal force)
  that holds a given load, optionally with ``|tau_j| <= limit_j``; a ``1e-6 (N_1 + N_2)``
  term picks the least total among equal maxima.
- :func:`max_payload`: the largest ``m`` for which some contact forces hold the load
  within every joint's limit (the internal forces chosen by the solver, not fixed).

Each palm's wrench on the object, in the palm's own axes, is a variable ``w_i = W_i x_i`` of the programs
(``W_i`` :attr:`~planner.load.contact.PalmContacts.local_wrench_rows`, the same sparse map for every pose):
the equilibrium and the torques are written over the twelve ``w`` (each palm's turn into the world a 6x6
block), not over the seventy ``x``. The same optimum (an auxiliary variable), with 502 instead of 1118
non-zeros on ``baxter_carton``'s least squeeze: clarabel's time 0.67x there (its own timers, a one-off).

The programs hold no row for a rim point's normal load (its cone ``|f_t| <= mu f_n`` keeps it
non-negative) and, with torque limits, the limited joints' torques as variables ``tau = g + T w``
within ``[-limit, limit]``, so ``T w`` enters once (as two inequalities per joint it entered twice):
on the built-in problems' postures, 23 % less time for the three programs of a load analysis than
with those rows, the same verdicts, squeezes and payloads to 2e-7 relative (a one-off comparison).

**Solver: clarabel** (the interior-point conic solver CVXPY uses by default). Measured on
``baxter_carton`` with 16 rim points per palm (``python -m planner.benchmarks.load
--solvers``): clarabel solves the exact-cone SOCP (70 contact variables) in about 0.8 ms; scipy's
HiGHS needs the cones replaced by inscribed pyramids (16 facets: 1.3 % more squeeze) and
took 12-50 ms on the same LP (the machine loaded). Exact cones and 15x less time decided it;
casadi's conic interface would tie the numpy-only load layer to casadi.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import clarabel
import numpy as np
import scipy.sparse as sp

from ..exceptions import SolverError
from .contact import PalmContacts
from .torques import ArmStatics

__all__ = ["ContactForces", "hold", "load_wrench", "max_payload"]

_TIE = 1e-6  # weight of the total squeeze among equal maxima
_SOLVED = ("Solved", "AlmostSolved")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")


def _quiet_settings() -> clarabel.DefaultSettings:
    """clarabel's defaults, quiet, without iterative refinement of the KKT solves: on 1141 programs of the
    load analysis (111 verified postures of the suites and the built-in problems, four random loads each, every
    program of :func:`hold` and :func:`max_payload` they need; a one-off comparison) the same verdicts (906
    solved, 234 infeasible, one "AlmostSolved" now "Solved"), the same iterations, objectives within 9e-10
    relative, in 0.71x the time."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.iterative_refinement_enable = False
    return settings


_SETTINGS = _quiet_settings()  # clarabel copies them into each solver: one object serves every solve


@lru_cache(maxsize=8)
def _zeros(size: int) -> sp.csc_matrix:
    """The (size, size) zero cost Hessian (clarabel only reads it)."""
    return sp.csc_matrix((size, size))


def _csc(A: np.ndarray) -> sp.csc_matrix:
    """``scipy.sparse.csc_matrix(A)`` of a dense ``A`` (the same entries in the same order, so clarabel
    solves bit for bit the same program), built without scipy's COO round trip (a third of the
    Python time of a solve)."""
    cols, rows = np.nonzero(A.T)  # column-major order, rows ascending within a column
    indptr = np.zeros(A.shape[1] + 1, dtype=np.int32)
    np.cumsum(np.bincount(cols, minlength=A.shape[1]), out=indptr[1:])
    return sp.csc_matrix((A.T[cols, rows], rows.astype(np.int32), indptr), shape=A.shape)


@dataclass(frozen=True)
class ContactForces:
    """Contact forces holding a load (the solution of :func:`hold` or :func:`max_payload`).

    Attributes:
        feasible: Whether forces exist (False: the load cannot be held, with the torque
            limits if they were imposed).
        squeeze_n: Per arm, the palm's total normal force ``N_i`` [N] (empty if infeasible).
        wrenches: Per arm, the palm's wrench on the object ``(f, m)`` about the palm
            centre, world axes [N, N m].
        point_forces: Per arm, the (K, 3) force of each rim point on the object [N].
        mass_kg: The mass the forces hold [kg] (the solver's for :func:`max_payload`).
        status: clarabel's status.
    """

    feasible: bool
    squeeze_n: dict[str, float]
    wrenches: dict[str, np.ndarray]
    point_forces: dict[str, np.ndarray]
    mass_kg: float
    status: str


def load_wrench(mass_kg: float, gravity: np.ndarray, disturbance: np.ndarray | None,
                safety_factor: float) -> np.ndarray:
    """(6,) the load ``s (m [g ; 0] + d)`` the contacts must cancel, at the centre of mass [N, N m]."""
    d = np.zeros(6) if disturbance is None else np.asarray(disturbance, dtype=float)
    return safety_factor * (np.r_[mass_kg * np.asarray(gravity, dtype=float), 0.0, 0.0, 0.0] + d)


def _equilibrium(palms: dict[str, PalmContacts], com: np.ndarray) -> np.ndarray:
    """(6, n1 + n2) the palms' total wrench on the object about ``com`` over their contact variables ``x`` (the
    programs here write it over the palms' wrenches, :func:`_equilibrium_w`; the linear programs of
    :mod:`planner.benchmarks.load` over ``x``): per palm ``m about com = m about c + (c - com) x f``, the cross
    product written out (the same operations as ``numpy.cross``, so the same
    entries bit for bit, in 0.4x its time on two palms: 24 against 60 us, a one-off timing)."""
    out = np.empty((6, sum(p.n for p in palms.values())))
    offset = 0
    for p in palms.values():
        W, (d0, d1, d2) = p.wrench_rows, (p.centre - com).tolist()
        f0, f1, f2 = W[0], W[1], W[2]
        block = out[:, offset:offset + p.n]
        block[:3] = W[:3]
        block[3] = W[3] + (d1 * f2 - d2 * f1)
        block[4] = W[4] + (d2 * f0 - d0 * f2)
        block[5] = W[5] + (d0 * f1 - d1 * f0)
        offset += p.n
    return out


def _equilibrium_w(palms: dict[str, PalmContacts], com: np.ndarray) -> np.ndarray:
    """(6, 6 per palm) the palms' total wrench on the object about ``com`` over their wrenches ``w_i`` in their
    own axes: per palm ``f = R f_i``, ``m = R m_i + (c - com) x R f_i``."""
    out = np.zeros((6, 6 * len(palms)))
    for i, p in enumerate(palms.values()):
        R, (d0, d1, d2) = p.rotation, (p.centre - com).tolist()
        block = out[:, 6 * i:6 * i + 6]
        block[:3, :3] = block[3:, 3:] = R
        block[3:, :3] = np.array([[0.0, -d2, d1], [d2, 0.0, -d0], [-d1, d0, 0.0]]) @ R
    return out


def _squeeze_rows_w(palms: dict[str, PalmContacts]) -> np.ndarray:
    """(2, 6 per palm) each palm's total normal force ``N_i`` (its wrench's force along its own z) as a row over
    the palms' wrenches ``w``."""
    out = np.zeros((len(palms), 6 * len(palms)))
    for i in range(len(palms)):
        out[i, 6 * i + 2] = 1.0
    return out


class _Program:
    """``min q.z`` subject to ``A z + s = b``, ``s`` in zero, non-negative and second-order cones.

    Variables ``z = [x, extra..., w, tau...]``: the palms' contact variables, the program's own
    ``extra`` ones, each palm's wrench on the object in its own axes (``w_i = W_i x_i``: the
    module docstring), then, with ``statics``, the torques ``tau = g + T w`` of the limited joints,
    each within its limit (so ``T w`` enters once, not twice as the two sides of each limit would
    have it). A rim point's normal load needs no row of its own: its cone (``|f_t| <= mu f_n``)
    holds it non-negative.

    The rows are kept as blocks over ``x``, the extra variables, ``w`` and the torques (None: zero) and
    written into one matrix when solved (padding each block to the full width and stacking them took a
    third of a least-squeeze solve's Python time).
    """

    def __init__(self, palms: dict[str, PalmContacts], extra: int, statics: ArmStatics | None = None) -> None:
        self.palms, self.extra = palms, extra
        self.n = sum(p.n for p in palms.values())
        self.n_w = 6 * len(palms)
        maps = np.zeros((self.n_w, self.n))
        offset = 0
        for i, p in enumerate(palms.values()):
            maps[6 * i:6 * i + 6, offset:offset + p.n] = p.local_wrench_rows
            offset += p.n
        self.zero: list[_Rows] = [_Rows(maps, None, -np.eye(self.n_w), None, np.zeros(self.n_w))]  # W x - w = 0
        self.nonneg: list[_Rows] = []
        idx = np.zeros(0, dtype=int) if statics is None else statics.limited()
        self.n_tau = len(idx)
        if self.n_tau:
            T = np.zeros((self.n_tau, self.n_w))
            for i, (arm, p) in enumerate(palms.items()):
                J, R = statics.jacobians[arm][:, idx].T, p.rotation  # tau = g + J^T (R f_i, R m_i)
                T[:, 6 * i:6 * i + 3], T[:, 6 * i + 3:6 * i + 6] = J[:, :3] @ R, J[:, 3:] @ R
            g, e = statics.gravity[idx], statics.effort[idx]
            eye = np.eye(self.n_tau)
            self.zero.append(_Rows(None, None, T, -eye, -g))  # T w - tau = -g
            self.nonneg.append(_Rows(None, None, None, np.vstack([eye, -eye]), np.concatenate([e, e])))  # |tau| <= e

    def solve(self, q: np.ndarray) -> tuple[str, np.ndarray]:
        """Solve with the cost ``q`` over ``[x, extra]`` (none on the wrenches and the torques)."""
        n, w_at = self.n, self.n + self.extra
        size = w_at + self.n_w + self.n_tau
        cone_count = sum(p.cone_rows.shape[0] for p in self.palms.values())
        zero = sum(r.b.size for r in self.zero)
        nonneg = sum(r.b.size for r in self.nonneg)
        A = np.zeros((zero + nonneg + 3 * cone_count, size))
        b = np.zeros(A.shape[0])
        at = 0
        for rows in (*self.zero, *self.nonneg):
            k = rows.b.size
            for block, start in ((rows.x, 0), (rows.extra, n), (rows.w, w_at), (rows.tau, w_at + self.n_w)):
                if block is not None:
                    A[at:at + k, start:start + block.shape[1]] = block
            b[at:at + k] = rows.b
            at += k
        offset = 0
        for p in self.palms.values():  # every rim point's (mu f_n, f_t) in its second-order cone (b = 0 there)
            k = 3 * p.cone_rows.shape[0]
            A[at:at + k, offset:offset + p.n] = -p.cone_rows.reshape(-1, p.n)
            at += k
            offset += p.n
        cones = [clarabel.ZeroConeT(zero), clarabel.NonnegativeConeT(nonneg),
                 *[clarabel.SecondOrderConeT(3)] * cone_count]
        try:
            solution = clarabel.DefaultSolver(_zeros(size), np.concatenate([q, np.zeros(self.n_w + self.n_tau)]),
                                              _csc(A), b, cones, _SETTINGS).solve()
        except Exception as e:  # a malformed program is a bug, reported as the library's error
            raise SolverError(f"clarabel failed on the load statics: {e}") from e
        return str(solution.status), np.asarray(solution.x)


@dataclass(frozen=True)
class _Rows:
    """Rows of a :class:`_Program`: their blocks over ``x``, the extra variables, the palms' wrenches ``w`` and
    the torques (None: zero there), and their right-hand side."""

    x: np.ndarray | None
    extra: np.ndarray | None
    w: np.ndarray | None
    tau: np.ndarray | None
    b: np.ndarray


def _forces(palms: dict[str, PalmContacts], x: np.ndarray, mass_kg: float, status: str) -> ContactForces:
    out_w, out_n, out_p = {}, {}, {}
    offset = 0
    for arm, p in palms.items():
        xi = x[offset:offset + p.n]
        offset += p.n
        out_w[arm] = p.wrench_rows @ xi
        out_n[arm] = float(p.squeeze_row() @ xi)
        out_p[arm] = np.einsum("kin,n->ki", p.force_rows, xi)
    return ContactForces(True, out_n, out_w, out_p, mass_kg, status)


def _result(palms: dict[str, PalmContacts], status: str, z: np.ndarray, mass_kg: float | None) -> ContactForces:
    if status in _SOLVED:
        n = sum(p.n for p in palms.values())
        return _forces(palms, z[:n], float(z[n]) if mass_kg is None else mass_kg, status)
    if status in _INFEASIBLE:
        return ContactForces(False, {}, {}, {}, 0.0 if mass_kg is None else mass_kg, status)
    raise SolverError(f"clarabel did not settle the load statics: {status}", status=status)


def hold(palms: dict[str, PalmContacts], com: np.ndarray, load: np.ndarray,
         statics: ArmStatics | None = None, *, mass_kg: float = 0.0) -> ContactForces:
    """The least squeeze that holds ``load`` (see the module docstring).

    Args:
        palms: Per arm, the palm's contact variables.
        com: (3,) the centre of mass, world frame [m].
        load: (6,) the load at the centre of mass (:func:`load_wrench`).
        statics: If given, the joint torques must stay within the effort limits.
        mass_kg: Recorded in the result.

    Raises:
        SolverError: clarabel stopped without a verdict (not an infeasible load: that is a
            result with ``feasible=False``).
    """
    prog = _Program(palms, extra=1, statics=statics)  # variables [x, t, tau]
    prog.zero.append(_Rows(None, None, _equilibrium_w(palms, com), None, -np.asarray(load, dtype=float)))
    prog.nonneg.append(_Rows(None, -np.ones((len(palms), 1)), _squeeze_rows_w(palms), None,
                             np.zeros(len(palms))))  # N_i <= t
    tie = np.concatenate([p.squeeze_row() for p in palms.values()])
    status, z = prog.solve(np.concatenate([_TIE * tie, [1.0]]))
    return _result(palms, status, z, mass_kg)


def max_payload(palms: dict[str, PalmContacts], com: np.ndarray, statics: ArmStatics, gravity: np.ndarray,
                disturbance: np.ndarray | None, safety_factor: float, *, cap_kg: float = 1e4) -> ContactForces:
    """The largest mass the palms hold within the joints' effort limits, with its contact forces.

    The load is ``s (m [g ; 0] + d)`` with ``m`` a variable in ``[0, cap_kg]``. Infeasible
    when even ``m = 0`` breaks a limit (the arms' own weight, or the disturbance).

    Raises:
        SolverError: clarabel stopped without a verdict.
    """
    prog = _Program(palms, extra=1, statics=statics)  # variables [x, m, tau]
    unit = load_wrench(1.0, gravity, None, safety_factor)
    rest = load_wrench(0.0, gravity, disturbance, safety_factor)
    prog.zero.append(_Rows(None, unit[:, None], _equilibrium_w(palms, com), None, -rest))
    prog.nonneg.append(_Rows(None, np.array([[-1.0], [1.0]]), None, None, np.array([0.0, cap_kg])))  # 0 <= m <= cap
    status, z = prog.solve(np.concatenate([np.zeros(prog.n), [-1.0]]))
    return _result(palms, status, z, None)
