"""The load's conic solves in a process of their own: solved beside the plan, with no handover of the GIL.

A warm re-plan with a mass solves one least squeeze (:mod:`planner.load.statics`, about 0.6 ms of clarabel)
while its geometric checks run. In a worker thread (:class:`planner.threads.Background`) the solve itself runs
beside them (clarabel releases the GIL), but its start and its end are handovers of the GIL: the caller waits
for the worker to wake and reach the solve, and at the end the worker waits for the GIL until the caller blocks on
the result, then the caller waits for the worker to hand it back. On the warm re-plans of ``python -m
planner.benchmarks.planning`` those waits took 75-87 us at the start and 87-106 us at the end, and the solver's
update 61-73 us, in every plan (``baxter_carton`` and ``dual_ur5_crossed``, a one-off timing of each step).

:class:`SolverProcess` is a child Python process that holds each program's clarabel solver and solves what the
planner sends it through a pipe: the posture (the palms' axes and centres, the centre of mass, the load, the
Jacobians and gravity torques: about 1.7 kB), from which it computes the program's entries with the planner's own
code (:meth:`ProgramData.entries`), answered with clarabel's status and solution (with torque limits, also the
palms' wrenches in world axes and the joint torques, which the planner reads next: :func:`turned_wrenches`,
:func:`joint_torques`). The planner's side of a solve is one write; reading it is one read of a
result that is usually there already. The child imports only numpy, scipy and clarabel (this file, run as a
script), solves with the same settings as the planner's own solvers (:func:`quiet_settings`), and so gives the
same solutions bit for bit (``tests/test_load.py``).

The child starts with the first solve sent to it, in the background: until it is ready (a few hundred
milliseconds of imports), and while it is busy with another thread's solve, the planner solves as before. It ends
when the planner's process does: at exit (stopped by its PID), or when it reads the end of its pipe (the planner
died). It ignores the terminal's interrupt, which is the planner's to handle. ``PALMGRASP_SOLVER_PROCESS=0`` in
the environment, or ``SOLVER_PROCESS.enabled = False``, keeps every solve in the planner's process.
"""

from __future__ import annotations

import atexit
import dataclasses
import multiprocessing.spawn
import os
import pickle
import select
import signal
import struct
import subprocess
import threading
from collections import OrderedDict
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

__all__ = ["PROGRAM_LIMIT", "SOLVED", "SOLVER_PROCESS", "ProgramData", "SolverProcess", "joint_torques",
           "posture_bytes", "quiet_settings", "torque_rows", "turned_wrenches"]

PROGRAM_LIMIT = 64
"""Programs the child keeps (the least recently used goes first; the planner's side mirrors the same order, so
it knows which programs it must send again)."""

_DEFINE, _SOLVE = 1, 2
_HEADER = struct.Struct("<BQI")  # kind, program key, payload bytes
_ANSWER = struct.Struct("<HI")  # status bytes, solution entries
_READY = b"R"
SOLVED = ("Solved", "AlmostSolved")
"""clarabel's statuses of a solved program."""
_ANSWER_TIMEOUT_S = 10.0
"""Longest the planner waits for an answer [s] (a solve takes about a millisecond): past it the child is stopped as
hung, and the planner solves the program itself."""


def quiet_settings() -> clarabel.DefaultSettings:
    """clarabel's defaults, quiet, without iterative refinement of the KKT solves, equilibration or presolve.

    Without iterative refinement: on 1141 programs of the load analysis (111 verified postures of the suites and the
    built-in problems, four random loads each, every program of :func:`~planner.load.statics.hold` and
    :func:`~planner.load.statics.max_payload` they need; a one-off comparison) the same verdicts (906 solved, 234
    infeasible, one "AlmostSolved" now "Solved"), the same iterations, objectives within 9e-10 relative, in 0.71x
    the time.

    Without equilibration and presolve, a solver whose data is updated solves bit for bit what a new one does:
    clarabel scales updated data by the equilibration of the program it was built with, and presolve would bar
    updates. On 1087 programs (57 verified postures of the suites and the built-in problems with four random loads,
    disturbances and contact models each; and the warm re-plans of ``python -m planner.benchmarks.planning``; a
    one-off comparison) the same verdicts (825 solved, 262 infeasible), objectives within 9.7e-8 relative
    (clarabel's tolerances), iterations within 0 (676), +-1 (316) and at most 6 of the equilibrated solves'.
    """
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.iterative_refinement_enable = False
    settings.equilibrate_enable = False
    settings.presolve_enable = False
    return settings


_SETTINGS = quiet_settings()  # clarabel copies them into each solver: one object serves every solve


@dataclass(frozen=True)
class ProgramData:
    """What a clarabel solver of one program is built from, the same for every posture: ``min q.z`` subject to
    ``A z + s = b``, ``s`` in ``zero`` zero cones, ``nonneg`` non-negative ones and ``cone_count`` 3-D second-order
    cones. A posture gives the matrix entries at ``variable_at`` (in the order of ``data``, the matrix's entries in
    its pattern's order) and the right-hand side's rows ``b_at`` (the others are ``b``'s in every posture):
    :meth:`entries` computes them from the posture (:meth:`planner.load.statics._Program.posed`), here or in the
    child. The layout: ``palms`` palms' equilibrium rows ``equilibrium_rows`` (start, stop) over their wrenches, the
    payload's unit load (``payload``), and with torque limits the torque rows ``torque_rows`` of the joints
    ``limited`` (of ``nv``), whose entries are where ``chains`` is True; the palms' wrenches are the variables
    from ``w_at`` on.

    Plain arrays and numbers: the child rebuilds it from :meth:`fields` (a pickle of the object itself would
    import :mod:`planner` there, its casadi and pinocchio with it).
    """

    q: np.ndarray
    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    b: np.ndarray
    zero: int
    nonneg: int
    cone_count: int
    variable_at: np.ndarray
    b_at: np.ndarray
    palms: int = 2
    equilibrium_rows: tuple[int, int] = (0, 0)
    payload: bool = False
    torque_rows: tuple[int, int] = (0, 0)
    limited: np.ndarray | None = None
    chains: np.ndarray | None = None
    nv: int = 0
    w_at: int = 0

    def __post_init__(self) -> None:
        # clarabel's update takes index lists faster than arrays (24 against 56 us for a least squeeze's, a
        # one-off timing): computed once
        object.__setattr__(self, "_variable_list", self.variable_at.tolist())
        object.__setattr__(self, "_b_list", self.b_at.tolist())

    def fields(self) -> dict:
        """The fields, by name (``ProgramData(**fields)`` is the same program)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @property
    def size(self) -> int:
        return self.q.size

    def entries(self, rotations, centres, com: np.ndarray, rhs: np.ndarray, unit: np.ndarray | None,
                jacobians, gravity: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The entries a posture gives the matrix (at :attr:`variable_at`, in its order) and the right-hand side:
        the palms' equilibrium (their ``rotations``, ``centres`` [m]) about ``com`` [m] with ``rhs`` (and the
        payload's ``unit`` load); with torque limits, the limited joints' torque rows ``J^T (R f_i, R m_i)`` of the
        palms' ``jacobians`` ((6, nv) each) and their gravity torques ``gravity`` ((nv,))."""
        values = np.empty(self.variable_at.size)
        # The equilibrium's entries in its pattern's order (``_equilibrium_w(palms, com)[_equilibrium_pattern]`` of
        # :mod:`planner.load.statics`, written without the zeros): its force rows hold each palm's R, its moment rows
        # each palm's [c - com]x R, R.
        k = self.palms
        top, bottom = values[:9 * k].reshape(3, k, 3), values[9 * k:27 * k].reshape(3, 2 * k, 3)
        for i, (R, centre) in enumerate(zip(rotations, centres, strict=True)):
            d0, d1, d2 = (centre - com).tolist()
            top[:, i] = bottom[:, 2 * i + 1] = R
            bottom[:, 2 * i] = np.array([[0.0, -d2, d1], [d2, 0.0, -d0], [-d1, d0, 0.0]]) @ R
        at = 27 * k
        if unit is not None:
            values[at:at + 6] = unit
            at += 6
        b = self.b.copy()
        b[slice(*self.equilibrium_rows)] = rhs
        if self.limited is not None:
            idx = self.limited
            values[at:] = torque_rows(rotations, jacobians, idx)[self.chains]
            b[slice(*self.torque_rows)] = -gravity[idx]
        return values, b

    def new_solver(self, values: np.ndarray, b_rows: np.ndarray) -> clarabel.DefaultSolver:
        """A solver of this program with a posture's entries ``values`` and right-hand side rows ``b_rows``."""
        data = self.data.copy()
        data[self.variable_at] = values
        b = self.b.copy()
        b[self.b_at] = b_rows
        cones = [clarabel.ZeroConeT(self.zero), clarabel.NonnegativeConeT(self.nonneg),
                 *[clarabel.SecondOrderConeT(3)] * self.cone_count]
        matrix = sp.csc_matrix((data, self.indices, self.indptr), shape=(self.b.size, self.size))
        return clarabel.DefaultSolver(sp.csc_matrix((self.size, self.size)), self.q, matrix, b, cones, _SETTINGS)

    def update(self, solver: clarabel.DefaultSolver, values: np.ndarray, b_rows: np.ndarray) -> None:
        """Give a solver this program built another posture's entries (it then solves as a new one would)."""
        solver.update(A=(self._variable_list, values.tolist()), b=(self._b_list, b_rows.tolist()))


def torque_rows(rotations, jacobians, idx: np.ndarray) -> np.ndarray:
    """``T`` of the torques ``tau = g + T w`` of the joints ``idx`` (``J^T (R f_i, R m_i)`` per palm, of its rotation
    and its (6, nv) Jacobian)."""
    T = np.empty((idx.size, 6 * len(rotations)))
    for i, (R, jacobian) in enumerate(zip(rotations, jacobians, strict=True)):
        J = jacobian[:, idx].T
        T[:, 6 * i:6 * i + 3], T[:, 6 * i + 3:6 * i + 6] = J[:, :3] @ R, J[:, 3:] @ R
    return T


def turned_wrenches(rotations, w: np.ndarray) -> list[np.ndarray]:
    """Each palm's wrench ``(f, m)`` on the object in world axes, of its wrench in its own axes (``w``: 6 per palm,
    in order; ``rotations``: the palms' axes)."""
    out = []
    for i, R in enumerate(rotations):
        turned = np.empty(6)
        np.matmul(R, w[6 * i:6 * i + 3], out=turned[:3])
        np.matmul(R, w[6 * i + 3:6 * i + 6], out=turned[3:])
        out.append(turned)
    return out


def joint_torques(gravity: np.ndarray, jacobians, wrenches) -> np.ndarray:
    """(nv,) the joint torques ``g + sum_i J_i^T w_i`` holding the palms' world-axes ``wrenches`` (their
    (6, nv) ``jacobians``, the arms' ``gravity`` torques; :meth:`planner.load.torques.ArmStatics.torques`)."""
    tau = gravity.copy()
    for J, w in zip(jacobians, wrenches, strict=True):
        tau += J.T @ w
    return tau


def posture_bytes(rotations, centres, com: np.ndarray, rhs: np.ndarray, unit: np.ndarray | None, jacobians,
                  gravity: np.ndarray | None) -> bytes:
    """:meth:`ProgramData.entries`' arguments as the child reads them (:func:`_posture`): float64, in that order."""
    parts = [x for pair in zip(rotations, centres, strict=True) for x in pair]
    parts += [com, rhs, *([] if unit is None else [unit]), *([] if gravity is None else [*jacobians, gravity])]
    return b"".join(np.ascontiguousarray(x, dtype=float).tobytes() for x in parts)


def _posture(program: ProgramData, payload: bytes) -> tuple:
    """The arguments of :meth:`ProgramData.entries` in ``payload`` (:func:`posture_bytes`)."""
    x = np.frombuffer(payload, dtype=float)
    at, rotations, centres = 0, [], []
    for _ in range(program.palms):
        rotations.append(x[at:at + 9].reshape(3, 3))
        centres.append(x[at + 9:at + 12])
        at += 12
    com, rhs = x[at:at + 3], x[at + 3:at + 9]
    at += 9
    unit = None
    if program.payload:
        unit, at = x[at:at + 6], at + 6
    jacobians, gravity = None, None
    if program.limited is not None:
        nv = program.nv
        jacobians = [x[at + 6 * nv * i:at + 6 * nv * (i + 1)].reshape(6, nv) for i in range(program.palms)]
        gravity = x[at + 6 * nv * program.palms:]
    return rotations, centres, com, rhs, unit, jacobians, gravity


# --- the child ---------------------------------------------------------------------------------------------------


def _read_exact(fd: int, size: int) -> bytes | None:
    """``size`` bytes from ``fd`` (None at the end of the pipe)."""
    chunks, left = [], size
    while left:
        chunk = os.read(fd, left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def serve(inp: int, out: int) -> None:
    """The child's loop: read programs and postures from ``inp``, write each solve's status and solution to
    ``out``, until ``inp`` ends."""
    programs: OrderedDict[int, tuple[ProgramData, list]] = OrderedDict()
    _write_all(out, _READY)
    while True:
        header = _read_exact(inp, _HEADER.size)
        if header is None:
            return
        kind, key, length = _HEADER.unpack(header)
        payload = _read_exact(inp, length)
        if payload is None:
            return
        if kind == _DEFINE:
            programs[key] = (ProgramData(**pickle.loads(payload)), [])
            while len(programs) > PROGRAM_LIMIT:
                programs.popitem(last=False)
            continue
        programs.move_to_end(key)
        program, kept = programs[key]
        try:
            posture = _posture(program, payload)
            values, b = program.entries(*posture)
            b_rows = b[program.b_at]
            if kept:
                program.update(kept[0], values, b_rows)
            else:
                kept.append(program.new_solver(values, b_rows))
            solution = kept[0].solve()
            status, x = str(solution.status).encode(), np.asarray(solution.x, dtype=float)
            if program.limited is not None and not program.payload and str(solution.status) in SOLVED:  # (read next)
                rotations, jacobians, gravity = posture[0], posture[5], posture[6]
                turned = turned_wrenches(rotations, x[program.w_at:program.w_at + 6 * program.palms])
                x = np.concatenate([x, *turned, joint_torques(gravity, jacobians, turned)])
        except BaseException as e:  # (a malformed program is the planner's bug: raised there, as its own solves
            if isinstance(e, (KeyboardInterrupt, SystemExit)):  # raise; clarabel's panics are BaseExceptions)
                raise
            kept.clear()
            status, x = f"error: {e}".encode()[:60000], np.zeros(0)
        _write_all(out, _ANSWER.pack(len(status), x.size) + status + x.tobytes())


# --- the planner's side ------------------------------------------------------------------------------------------


class _Request:
    """One solve sent to the child: :meth:`__call__` gives clarabel's status and ``z`` (read when first asked for:
    blocking until the child answers), or ``None`` if the child died before answering."""

    def __init__(self, channel: SolverProcess, key: int) -> None:
        self._channel, self.key = channel, key
        self.answer: tuple[str, np.ndarray] | None = None

    def __call__(self) -> tuple[str, np.ndarray] | None:
        channel = self._channel
        with channel._lock:
            if channel._pending is self:
                channel._read_answer()
        return self.answer


class SolverProcess:
    """The child process that solves the load's programs (the module docstring), started on first use.

    :meth:`submit` sends a posture's program and data and returns the call that reads the answer, or None where
    the child cannot take it now (not started yet, starting, busy with another thread's solve, disabled or dead):
    the caller then solves it itself. One solve at a time; threads that plan at once never wait for one another.
    """

    def __init__(self) -> None:
        self.enabled = os.environ.get("PALMGRASP_SOLVER_PROCESS", "1") != "0"
        self._lock = threading.Lock()
        self._forked()
        os.register_at_fork(after_in_child=self._forked)
        atexit.register(self.stop)

    def _forked(self) -> None:
        """A forked child has none of its parent's threads and must not write to its parent's solver process."""
        process = getattr(self, "_process", None)
        if process is not None:  # (the pipes' ends the fork copied: closed, so the parent's child still sees the end)
            for pipe in (process.stdin, process.stdout):
                pipe.close()
        self._lock = threading.Lock()
        self._process: subprocess.Popen | None = None
        self._ready = False
        self._dead = False
        self._pending: _Request | None = None
        self._known: OrderedDict[int, None] = OrderedDict()  # the child's programs, in its order

    @property
    def pid(self) -> int | None:
        """The child's process id (None before it started)."""
        return None if self._process is None else self._process.pid

    @property
    def ready(self) -> bool:
        """Whether the child is up and answering."""
        return self._ready and not self._dead

    def start(self) -> None:
        """Start the child now, if it is not running (:meth:`submit` does it on first use)."""
        with self._lock:
            self._start()

    def wait_ready(self, timeout_s: float = 30.0) -> bool:
        """Start the child and wait until it is ready or ``timeout_s`` passed; whether it is ready (False where
        it is disabled or could not start)."""
        with self._lock:
            self._start()
            if self._process is not None and not self._ready and not self._dead:
                self._poll_ready(timeout_s)
            return self.ready

    def _start(self) -> None:
        if self._process is not None or self._dead or not self.enabled:
            return
        boot = "import runpy, sys; del sys.path[0]; runpy.run_path(sys.argv[1], run_name='__main__')"
        try:  # (the interpreter multiprocessing starts its children with: an embedding application can set it)
            self._process = subprocess.Popen([multiprocessing.spawn.get_executable(), "-c", boot,
                                              os.path.abspath(__file__)],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0,
                                             close_fds=True)
        except OSError:
            self._dead = True

    def _poll_ready(self, timeout_s: float) -> None:
        out = self._process.stdout.fileno()
        try:
            if select.select([out], [], [], timeout_s)[0]:
                self._ready = os.read(out, 1) == _READY
                self._dead = not self._ready
        except OSError:
            self._dead = True

    def submit(self, key: int, program: ProgramData, posture: bytes) -> _Request | None:
        """Send a posture of ``program`` (known to the child by ``key``, a number no other program of this process
        has; ``posture``: :func:`posture_bytes`) to the child, which computes its entries
        (:meth:`ProgramData.entries`) and solves it: the call that reads its answer, or None (solve it yourself)."""
        if not self.enabled or not self._lock.acquire(blocking=False):
            return None
        try:
            if not self._ready:
                self._start()
                if self._dead or self._process is None:
                    return None
                self._poll_ready(0.0)
                if not self._ready:
                    return None
            if self._dead or (self._pending is not None and not self._answered()):
                return None
            if self._pending is not None:
                self._read_answer()
            message = []
            if key in self._known:
                self._known.move_to_end(key)
            else:
                definition = pickle.dumps(program.fields(), protocol=pickle.HIGHEST_PROTOCOL)
                message += [_HEADER.pack(_DEFINE, key, len(definition)), definition]
                self._known[key] = None
                while len(self._known) > PROGRAM_LIMIT:
                    self._known.popitem(last=False)
            message += [_HEADER.pack(_SOLVE, key, len(posture)), posture]
            try:
                _write_all(self._process.stdin.fileno(), b"".join(message))
            except OSError:
                self._died()
                return None
            self._pending = _Request(self, key)
            return self._pending
        finally:
            self._lock.release()

    def _answered(self) -> bool:
        """Whether the pending solve's answer is there to read (without waiting)."""
        try:
            return bool(select.select([self._process.stdout.fileno()], [], [], 0.0)[0])
        except OSError:
            return True  # (read: the read finds the child dead)

    def _read_answer(self) -> None:
        """Read the pending solve's answer into its request (waiting for it), holding the lock."""
        request, self._pending = self._pending, None
        out = self._process.stdout.fileno()
        try:
            if not select.select([out], [], [], _ANSWER_TIMEOUT_S)[0]:
                self._process.kill()  # (hung: its pid, and it ends below as a dead child)
                self._died()
                return
            head = _read_exact(out, _ANSWER.size)
            if head is None:
                self._died()
                return
            n_status, n_x = _ANSWER.unpack(head)
            body = _read_exact(out, n_status + 8 * n_x)
        except OSError:
            body = None
        if body is None:
            self._died()
            return
        request.answer = body[:n_status].decode(), np.frombuffer(body, dtype=float, offset=n_status).copy()

    def _died(self) -> None:
        self._dead = True
        self._pending = None

    def stop(self) -> None:
        """Stop the child (by its PID: the end of its pipe, then a kill if it has not ended within 2 s); the next
        :meth:`submit` starts a new one. (At exit a thread may still be reading an answer: the lock is waited for
        2 s at most, so that the exit is not held up.)"""
        locked = self._lock.acquire(timeout=2.0)
        try:
            process, self._process = self._process, None
            self._ready, self._dead, self._pending = False, False, None
            self._known.clear()
        finally:
            if locked:
                self._lock.release()
        if process is None:
            return
        try:
            process.stdin.close()
            process.wait(timeout=2.0)
        except (OSError, subprocess.TimeoutExpired):
            process.kill()
            process.wait()
        finally:
            process.stdout.close()


SOLVER_PROCESS = SolverProcess()
"""The child every load solve run beside a verification goes to first
(:meth:`planner.load.statics._Program.start_posed`; in the child itself, unused)."""


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # (the terminal's interrupt is the planner's to handle)
    protocol_out = os.dup(1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # a stray print must not reach the pipe
    serve(0, protocol_out)
