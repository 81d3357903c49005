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

Each program's rows are built once per robot, palm and contact model and kept (:class:`_Program`, with its sparse
pattern and its constant entries); a solve writes only what the posture changes (the equilibrium, the torque rows,
the loads), and the clarabel solvers a program built are kept and given each posture's data. On the
warm re-plans of ``python -m planner.benchmarks.planning`` that took a least squeeze from 1.24 to 0.83 ms on
``baxter_carton`` (one-off timings, each code in its own process). On 440 load analyses (88 verified postures of the
suites and the built-in problems, five random loads, disturbances and contact models each; a one-off comparison)
the same verdicts (196 hold, 244 exceed the limits), squeezes within 1.5e-7 and payloads within 1.6e-7 relative; the
largest effort use within 0.6 %: where several contact forces need the least squeeze, the solver's path picks one.

A verification's least squeeze is solved beside its geometric checks (:func:`start_hold` with a worker): in the
load's solver process (:mod:`planner.load.solver_process`), which computes the posture's entries itself with this
module's code (:meth:`_Program.posed` is :meth:`~planner.load.solver_process.ProgramData.entries`) and keeps its
own solvers of each program, so the same bits; where the process cannot take it (starting, busy with another
thread's solve, disabled), in the worker thread, as before.
"""

from __future__ import annotations

import functools
import itertools
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import clarabel
import numpy as np

from ..exceptions import SolverError
from ..threads import Background
from .contact import PalmContacts
from .solver_process import SOLVED, SOLVER_PROCESS, ProgramData, posture_bytes, turned_wrenches
from .torques import ArmStatics

__all__ = ["ContactForces", "hold", "load_wrench", "max_payload", "start_hold"]

_Out = TypeVar("_Out")

_TIE = 1e-6  # weight of the total squeeze among equal maxima
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")




@dataclass(frozen=True)
class ContactForces:
    """Contact forces holding a load (the solution of :func:`hold` or :func:`max_payload`).

    Attributes:
        feasible: Whether forces exist (False: the load cannot be held, with the torque
            limits if they were imposed).
        squeeze_n: Per arm, the palm's total normal force ``N_i`` [N] (empty if infeasible).
        wrenches: Per arm, the palm's wrench on the object ``(f, m)`` about the palm
            centre, world axes [N, N m].
        mass_kg: The mass the forces hold [kg] (the solver's for :func:`max_payload`).
        status: clarabel's status.
        point_forces: Per arm, the (K, 3) force of each rim point on the object [N] (computed when first read).
        joint_torques: (nv,) the joint torques holding these forces, ``g + sum_i J_i^T w_i`` [N m], where the solve
            computed them (the load's solver process does, for a torque-limited least squeeze); else None
            (:meth:`~planner.load.torques.ArmStatics.torques` gives them, the same bits).
    """

    feasible: bool
    squeeze_n: dict[str, float]
    wrenches: dict[str, np.ndarray]
    mass_kg: float
    status: str
    rim: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False,
                                                                      compare=False)
    """Per arm, what :attr:`point_forces` is computed from: the palm's rim-point force rows in its own axes, its
    contact variables and its rotation."""
    joint_torques: np.ndarray | None = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def point_forces(self) -> dict[str, np.ndarray]:
        return {arm: np.einsum("kin,n->ki", rows, x) @ R.T for arm, (rows, x, R) in self.rim.items()}


def load_wrench(mass_kg: float, gravity: np.ndarray, disturbance: np.ndarray | None,
                safety_factor: float) -> np.ndarray:
    """(6,) the load ``s (m [g ; 0] + d)`` the contacts must cancel, at the centre of mass [N, N m]."""
    out = np.zeros(6)
    out[:3] = mass_kg * np.asarray(gravity, dtype=float)
    if disturbance is not None:
        out += np.asarray(disturbance, dtype=float)
    return safety_factor * out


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


@functools.lru_cache(maxsize=4)
def _equilibrium_pattern(palms: int) -> np.ndarray:
    """(6, 6 per palm) where :func:`_equilibrium_w` may be non-zero: per palm its three 3x3 blocks (``R``, ``R``
    and ``[c - com]x R``; the moment's block over the palm's force, ``f`` over ``m``, is 0)."""
    out = np.zeros((6, 6 * palms), dtype=bool)
    for i in range(palms):
        out[:3, 6 * i:6 * i + 3] = out[3:, 6 * i:6 * i + 6] = True
    out.flags.writeable = False
    return out


def _squeeze_rows_w(palms: dict[str, PalmContacts]) -> np.ndarray:
    """(2, 6 per palm) each palm's total normal force ``N_i`` (its wrench's force along its own z) as a row over
    the palms' wrenches ``w``."""
    out = np.zeros((len(palms), 6 * len(palms)))
    for i in range(len(palms)):
        out[i, 6 * i + 2] = 1.0
    return out


class _Program:
    """One program's rows, the same for every posture of a robot, palm and contact model: ``min q.z`` subject to
    ``A z + s = b``, ``s`` in zero, non-negative and second-order cones.

    Variables ``z = [x, m or t, w, tau...]``: the palms' contact variables, the program's own one (the payload
    ``m`` of :func:`max_payload`, the largest squeeze ``t`` of :func:`hold`), each palm's wrench on the object in its
    own axes (``w_i = W_i x_i``: the module docstring), then, with torque limits, the torques ``tau = g + T w`` of the
    limited joints, each within its limit (so ``T w`` enters once, not twice as the two sides of each limit would
    have it). A rim point's normal load needs no row of its own: its cone (``|f_t| <= mu f_n``) holds it
    non-negative. Rows: ``W x - w = 0``, ``T w - tau = -g``, the equilibrium ``E w (+ m s [g ; 0]) = -L``; then
    ``|tau| <= e`` and ``N_i <= t`` (or ``0 <= m <= cap``); then every rim point's cone.

    Built once per robot (its effort limits and palm joints: the limited joints and their chains) and palm model
    (:func:`_program`) and kept, with the sparse matrix's pattern and its constant entries; a solve gives a kept
    solver only the posture's entries (``E``, ``T``, the payload's unit load: :meth:`posed`) and the right-hand
    side's rows it writes (:attr:`b_at`: the equilibrium, the torques and the payload's bounds; the rest are the
    same in every posture, 0 or the program's effort limits), and a new solver those written into a copy of the
    constant ones. The pattern is each
    block's structural non-zeros, not the entries 0 in one posture, so an entry that is 0 in this posture stays in
    the matrix as an explicit zero. The program keeps the clarabel solvers it built and gives a free one each new
    posture's data (``solver.update``): building one (ordering and factoring its KKT system's pattern symbolically)
    was 0.15 of the 0.6 ms a least squeeze took in clarabel on the warm re-plans of ``python -m
    planner.benchmarks.planning`` (clarabel's timers, a one-off). With ``quiet_settings`` an updated solver
    solves a program bit for bit as a new one does, whatever it solved before (``tests/test_load.py``), so a plan
    does not depend on what was planned before it; a solver serves one solve at a time.
    """

    def __init__(self, palms: dict[str, PalmContacts], payload: bool, statics: ArmStatics | None) -> None:
        chains = _chains(palms, statics)
        self.limited = None if chains is None else statics.limited()  # (the joints of the torque rows)
        self.n = sum(p.n for p in palms.values())
        self.n_w = 6 * len(palms)
        self.n_tau = 0 if chains is None else chains.shape[0]
        self.w_at = self.n + 1
        self.size = self.w_at + self.n_w + self.n_tau
        n, w_at, tau_at, n_tau = self.n, self.w_at, self.w_at + self.n_w, self.n_tau
        self.cone_count = sum(p.cone_rows.shape[0] for p in palms.values())
        self.zero = self.n_w + n_tau + 6
        self.nonneg = 2 * n_tau + 2
        A = np.zeros((self.zero + self.nonneg + 3 * self.cone_count, self.size))
        variable = np.zeros(A.shape, dtype=bool)  # the entries a solve writes
        b = np.zeros(A.shape[0])
        offset = 0
        for i, p in enumerate(palms.values()):  # W x - w = 0
            A[6 * i:6 * i + 6, offset:offset + p.n] = p.local_wrench_rows
            offset += p.n
        A[:self.n_w, w_at:tau_at] = -np.eye(self.n_w)
        self.torque_rows = slice(self.n_w, self.n_w + n_tau)  # T w - tau = -g
        if n_tau:
            A[self.torque_rows, tau_at:] = -np.eye(n_tau)
            variable[self.torque_rows, w_at:tau_at] = chains
        self.equilibrium_rows = slice(self.n_w + n_tau, self.zero)
        variable[self.equilibrium_rows, w_at:tau_at] = _equilibrium_pattern(len(palms))
        if payload:
            variable[self.equilibrium_rows, n] = True  # + m s [g ; 0]
        self.limit_rows = slice(self.zero, self.zero + 2 * n_tau)  # |tau| <= e
        if n_tau:
            A[self.limit_rows, tau_at:] = np.vstack([np.eye(n_tau), -np.eye(n_tau)])
            e = statics.effort[self.limited]  # (the program's effort limits: the same in every posture)
            b[self.limit_rows] = np.concatenate((e, e))
        last = slice(self.zero + 2 * n_tau, self.zero + self.nonneg)
        if payload:  # 0 <= m <= cap
            A[last, n] = [-1.0, 1.0]
        else:  # N_i <= t: each palm's normal force, its wrench's force along its own z
            A[last, n] = -1.0
            A[last, w_at:tau_at] = _squeeze_rows_w(palms)
        at, offset = self.zero + self.nonneg, 0
        for p in palms.values():  # every rim point's (mu f_n, f_t) in its second-order cone (b = 0 there)
            k = 3 * p.cone_rows.shape[0]
            A[at:at + k, offset:offset + p.n] = -p.cone_rows.reshape(-1, p.n)
            at += k
            offset += p.n
        self.b = b
        self.last_rows = last
        self.q = np.zeros(self.size)  # the payload's -m, or the least squeeze's t + 1e-6 (N_1 + N_2) over x
        if payload:
            self.q[n] = -1.0
        else:
            self.q[:n] = _TIE * np.concatenate([p.squeeze_row() for p in palms.values()])
            self.q[n] = 1.0
        pattern = (A != 0.0) | variable
        cols, rows = np.nonzero(pattern.T)  # column-major order, rows ascending within a column
        self.indices = rows.astype(np.int32)
        self.indptr = np.zeros(self.size + 1, dtype=np.int32)
        np.cumsum(np.bincount(cols, minlength=self.size), out=self.indptr[1:])
        self.data = A[rows, cols]
        where = np.full(A.shape, -1)
        where[rows, cols] = np.arange(rows.size)
        self.torque_at = where[self.torque_rows, w_at:tau_at][chains] if n_tau else np.zeros(0, dtype=int)
        self.equilibrium_at = where[self.equilibrium_rows, w_at:tau_at][_equilibrium_pattern(len(palms))]
        self.unit_at = where[self.equilibrium_rows, n] if payload else None
        self.variable_at = np.concatenate([self.equilibrium_at, *([self.unit_at] if payload else []), self.torque_at])
        # the right-hand side's rows a posture writes (:meth:`posed`); the rest are the same in every posture (0, or
        # the effort limits)
        self.b_at = np.r_[self.torque_rows.start:self.zero, *([np.arange(last.start, last.stop)] if payload else [])]
        self.chains = chains
        self.key = next(_PROGRAM_KEYS)  # (what the solver process knows it by)
        self.definition = ProgramData(
            q=self.q, data=self.data, indices=self.indices, indptr=self.indptr, b=self.b, zero=self.zero,
            nonneg=self.nonneg, cone_count=self.cone_count, variable_at=self.variable_at, b_at=self.b_at,
            palms=len(palms), equilibrium_rows=(self.equilibrium_rows.start, self.equilibrium_rows.stop),
            payload=payload, torque_rows=(self.torque_rows.start, self.torque_rows.stop), limited=self.limited,
            chains=chains, nv=0 if statics is None else statics.gravity.size, w_at=self.w_at)
        self._solvers: list[clarabel.DefaultSolver] = []  # built ones no solve is using
        self._solvers_lock = threading.Lock()

    def solve(self, values: np.ndarray, b: np.ndarray) -> tuple[str, np.ndarray]:
        """clarabel's status and ``z`` for the posture's matrix entries ``values`` and right-hand side ``b``
        (:meth:`posed`)."""
        return self.start(values, b)()

    def start(self, values: np.ndarray, b: np.ndarray,
              worker: Background | None = None) -> Callable[[], tuple[str, np.ndarray]]:
        """:meth:`solve` in two steps: a solver given the data now and its solve run in ``worker`` (where it is free;
        else in the call that reads the result), which returns the result.

        The data goes in here, in the calling thread (clarabel's ``update`` holds the GIL: in the worker, it would
        keep the caller waiting), and the worker runs clarabel's solve alone, which releases it. A solver serves one
        solve at a time: one in use makes another (every one solves bit for bit as a new one would).
        """
        if worker is None:
            return functools.partial(self._inline, values, b)
        solver = self._checkout(values, b)
        future = worker.submit(solver.solve)
        if future is None:  # the worker is busy (another thread's solve)
            self._checkin(solver)
            return functools.partial(self._inline, values, b)
        future.add_done_callback(lambda _: self._checkin(solver))  # (read or not)
        return functools.partial(_solution, future.result)

    def _answer(self, request: Callable[[], tuple[str, np.ndarray] | None], posture: tuple) -> tuple:
        """The solver process's answer to ``request``: status, ``z`` and, with torque limits and solved, the turned
        wrenches and the joint torques (posed and solved here if the process died before answering; ``posture``:
        :meth:`_posture`'s)."""
        answer = request()
        if answer is None:
            return *self._inline(*self.definition.entries(*posture)), None
        status, x = answer
        if status.startswith("error: "):
            raise SolverError(f"clarabel failed on the load statics: {status[len('error: '):]}")
        if x.size == self.size:
            return status, x, None
        k, at = len(posture[0]), self.size
        return status, x[:at], ([x[at + 6 * i:at + 6 * i + 6] for i in range(k)], x[at + 6 * k:])

    def _inline(self, values: np.ndarray, b: np.ndarray) -> tuple[str, np.ndarray]:
        solver = self._checkout(values, b)
        try:
            return _solution(solver.solve)
        finally:
            self._checkin(solver)

    def _checkout(self, values: np.ndarray, b: np.ndarray) -> clarabel.DefaultSolver:
        """A solver no other solve is using, given this posture's data (built with it if none is free). A kept
        solver is given only the entries that change with the posture (the rest are the program's, the same in
        every solver it built): half the time of updating them all (a one-off timing, 32 against 59 us)."""
        with self._solvers_lock:
            solver = self._solvers.pop() if self._solvers else None
        if solver is not None:
            _clarabel(functools.partial(self.definition.update, solver, values, b[self.b_at]))
            return solver
        return _clarabel(functools.partial(self.definition.new_solver, values, b[self.b_at]))

    def _checkin(self, solver: clarabel.DefaultSolver) -> None:
        with self._solvers_lock:
            self._solvers.append(solver)

    def posed(self, palms: dict[str, PalmContacts], com: np.ndarray, statics: ArmStatics | None, rhs: np.ndarray,
              unit: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The entries this posture gives the matrix (at :attr:`variable_at`, in its order) and the right-hand side:
        the equilibrium about ``com`` with ``rhs`` (and the payload's ``unit`` load), the limited joints' torque rows
        of ``statics`` (:meth:`~planner.load.solver_process.ProgramData.entries`)."""
        return self.definition.entries(*self._posture(palms, com, statics, rhs, unit))

    def _posture(self, palms: dict[str, PalmContacts], com: np.ndarray, statics: ArmStatics | None,
                 rhs: np.ndarray, unit: np.ndarray | None) -> tuple:
        """The arguments of :meth:`~planner.load.solver_process.ProgramData.entries` for this posture."""
        limited = self.n_tau > 0
        return ([p.rotation for p in palms.values()], [p.centre for p in palms.values()], com, rhs, unit,
                [statics.jacobians[arm] for arm in palms] if limited else None, statics.gravity if limited else None)

    def start_posed(self, palms: dict[str, PalmContacts], com: np.ndarray, statics: ArmStatics | None,
                    rhs: np.ndarray, worker: Background | None = None) -> Callable[[], tuple]:
        """:meth:`start` of this posture (:meth:`posed`): with a ``worker``, the posture goes to the solver
        process first, which computes its entries itself (the same code, so the same bits), so this thread spends
        on it only the sending; else (the process declines it) it is posed here and started as :meth:`start` does.
        Returns the call that gives clarabel's status, ``z`` and what the process computed beside (the turned
        wrenches and the joint torques; None where this process solved it)."""
        if worker is not None:
            posture = self._posture(palms, com, statics, rhs, None)
            request = SOLVER_PROCESS.submit(self.key, self.definition, posture_bytes(*posture))
            if request is not None:
                return functools.partial(self._answer, request, posture)
        return functools.partial(_unknown, self.start(*self.posed(palms, com, statics, rhs), worker))

    def matrix_data(self, values: np.ndarray) -> np.ndarray:
        """The matrix's entries (in its pattern's order) with the posture's ``values`` (:meth:`posed`)."""
        data = self.data.copy()
        data[self.variable_at] = values
        return data


def _clarabel(call: Callable[[], _Out]) -> _Out:
    """``call()``, a clarabel error raised as the library's (a malformed program is a bug)."""
    try:
        return call()
    except Exception as e:
        raise SolverError(f"clarabel failed on the load statics: {e}") from e


def _unknown(solved: Callable[[], tuple[str, np.ndarray]]) -> tuple[str, np.ndarray, None]:
    """``solved()`` and nothing computed beside (:meth:`_Program.start_posed`)."""
    return *solved(), None


def _solution(solve: Callable[[], object]) -> tuple[str, np.ndarray]:
    """clarabel's status and ``z`` of ``solve()`` (a solver's solve, or the future of one run in a worker)."""
    solution = _clarabel(solve)
    return str(solution.status), np.asarray(solution.x)


_PROGRAM_KEYS = itertools.count()

PROGRAMS = 32
"""Programs :func:`_program` keeps (the least recently used goes first): a plan needs two or three per robot,
palm radius, friction and contact model."""

_PROGRAMS: OrderedDict[tuple, tuple[tuple, _Program]] = OrderedDict()
_PROGRAMS_LOCK = threading.Lock()


def _chains(palms: dict[str, PalmContacts], statics: ArmStatics | None) -> np.ndarray | None:
    """(limited joints, 6 per palm) True where a limited joint moves the palm (:attr:`ArmStatics.palm_joints`);
    None without torque limits."""
    if statics is None or not statics.limited().size:
        return None
    idx = statics.limited()
    return np.repeat(np.column_stack([statics.palm_joints[arm][idx] for arm in palms]), 6, axis=1)


def _program(palms: dict[str, PalmContacts], payload: bool, statics: ArmStatics | None) -> _Program:
    """The :class:`_Program` of these palms' contact model (their maps in their own axes, the same objects for every
    pose), the payload's or the least squeeze's, with ``statics``' limited joints (its robot's effort limits and palm
    joints, the same arrays in every posture), built on first use."""
    maps = tuple(p.local_wrench_rows for p in palms.values())
    limits = None if statics is None else (statics.palm_joints, statics.effort)
    # The arrays by identity: the entry holds them, so no other array can take their ids while it is kept.
    key = (payload, tuple(id(m) for m in maps), None if limits is None else tuple(map(id, limits)))
    with _PROGRAMS_LOCK:
        entry = _PROGRAMS.get(key)
        if entry is not None:
            _PROGRAMS.move_to_end(key)
            return entry[1]
    program = _Program(palms, payload, statics)
    with _PROGRAMS_LOCK:
        _PROGRAMS[key] = ((maps, limits), program)
        while len(_PROGRAMS) > PROGRAMS:
            _PROGRAMS.popitem(last=False)
    return program


def _result(palms: dict[str, PalmContacts], program: _Program, status: str, z: np.ndarray,
            mass_kg: float | None, known: tuple[list[np.ndarray], np.ndarray] | None = None) -> ContactForces:
    """The forces of a solved program (its wrenches ``w``, turned into the world), or its infeasible verdict;
    ``known``: the turned wrenches and the joint torques, where the solver process computed them."""
    if status in SOLVED:
        w = z[program.w_at:program.w_at + 6 * len(palms)]
        turned, tau = known if known is not None else (turned_wrenches([p.rotation for p in palms.values()], w), None)
        out_w, out_n, rim = {}, {}, {}
        offset = 0
        for i, (arm, p) in enumerate(palms.items()):
            out_w[arm] = turned[i]
            out_n[arm] = float(w[6 * i + 2])
            rim[arm] = (p.local_force_rows, z[offset:offset + p.n], p.rotation)
            offset += p.n
        return ContactForces(True, out_n, out_w, float(z[program.n]) if mass_kg is None else mass_kg, status, rim,
                             tau)
    if status in _INFEASIBLE:
        return ContactForces(False, {}, {}, 0.0 if mass_kg is None else mass_kg, status)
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
    return start_hold(palms, com, load, statics, mass_kg=mass_kg)()


def start_hold(palms: dict[str, PalmContacts], com: np.ndarray, load: np.ndarray,
               statics: ArmStatics | None = None, *, mass_kg: float = 0.0,
               worker: Background | None = None) -> Callable[[], ContactForces]:
    """:func:`hold` in two steps: the posture now, its solve beside the caller where ``worker`` is given (in the
    solver process, :mod:`planner.load.solver_process`, else in ``worker`` where it is free; else, and without one,
    in the call that reads it); returns the call that gives the result (raising as :func:`hold` does)."""
    program = _program(palms, False, statics)
    solved = program.start_posed(palms, com, statics, -np.asarray(load, dtype=float), worker)

    def result() -> ContactForces:
        status, z, known = solved()
        return _result(palms, program, status, z, mass_kg, known)

    return result


def max_payload(palms: dict[str, PalmContacts], com: np.ndarray, statics: ArmStatics, gravity: np.ndarray,
                disturbance: np.ndarray | None, safety_factor: float, *, cap_kg: float = 1e4) -> ContactForces:
    """The largest mass the palms hold within the joints' effort limits, with its contact forces.

    The load is ``s (m [g ; 0] + d)`` with ``m`` a variable in ``[0, cap_kg]``. Infeasible
    when even ``m = 0`` breaks a limit (the arms' own weight, or the disturbance).

    Raises:
        SolverError: clarabel stopped without a verdict.
    """
    program = _program(palms, True, statics)
    unit = load_wrench(1.0, gravity, None, safety_factor)
    rest = load_wrench(0.0, gravity, disturbance, safety_factor)
    values, b = program.posed(palms, com, statics, -rest, unit)
    b[program.last_rows] = [0.0, cap_kg]
    status, z = program.solve(values, b)
    return _result(palms, program, status, z, None)
