"""Plan many problems at once: every core of this machine, or a Dask cluster.

:func:`plan_many` plans an iterable of :class:`~planner.problem.GraspProblem` on an
executor and yields the plans in the order of the problems (or as they complete), with a
progress bar. The executor is any :class:`concurrent.futures.Executor` (default: a
process pool over the machine's cores, started and stopped by the call) or a
``dask.distributed.Client``, so the same call scales from a laptop to a cluster::

    from planner import plan_many
    plans = list(plan_many(problems, "baxter"))                 # every core of this machine
    plans = list(plan_many(problems, "baxter", workers=2))      # two processes

    from dask.distributed import Client
    with Client("tcp://scheduler:8786") as client:              # a Dask cluster
        for plan in plan_many(problems, "baxter", client):
            ...

How the work is split:

- **One planner per worker process, built once.** A worker keeps the
  :class:`~planner.plan.GraspPlanner` of each robot and options it has planned for (at
  most :data:`WORKER_PLANNERS`) and reuses it for every later problem; the default
  pool builds it when each worker starts. Within one process plans run one at a time
  (a lock): a :class:`~planner.plan.GraspPlanner` is not meant to be shared between
  threads, so threads of one worker add nothing; use processes (Dask: one thread per
  worker, ``--nthreads 1``).
- **Nothing large crosses the wire.** A task is the robot's source (a built-in name or a
  setup file's absolute path), the options and a few problems, pickled (about 1 kB
  each); a result is the plan (plain dataclasses, numpy arrays and enums, about 5 kB)
  with its problem as the planner resolved it (the robot's palm radius filled in). Options
  hold read-only mappings (``types.MappingProxyType``), which the standard pickler refuses;
  this module's pickler sends them as dicts and rebuilds the read-only view, without
  changing pickling anywhere else. (A problem, and so a plan, pickles by itself:
  :meth:`GraspProblem.__getstate__ <planner.problem.GraspProblem.__getstate__>`.)
- **Robots by name or setup file.** A setup file must be readable at the same absolute
  path on every worker (always so for the local pool and a ``LocalCluster``; on a
  cluster, a shared file system). ``robot=None`` plans each problem for its own
  ``problem.robot``.
- **Failures.** A problem without a grasp is a plan with ``success=False``, as from
  :meth:`GraspPlanner.plan`. A problem whose planning *raised* (bad input, a robot that
  does not load), or whose worker died, raises :class:`BatchError` naming the problem,
  its index, the original error type and message and the worker's traceback; the
  pending problems are cancelled. Nothing hangs: a dead worker breaks the pool and is
  reported, and the call's own pool is stopped on every exit (the end, an error, a
  ``break`` out of the loop, Ctrl-C): its processes are terminated and joined. Workers
  of the call's pool ignore SIGINT (the caller handles Ctrl-C) and exit on their own if
  the caller dies.

The default pool starts its workers with ``"spawn"`` (fresh interpreters: nothing of the
caller's state, threads or open files is inherited); as with any process pool, a script
that calls :func:`plan_many` at import time needs an ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import copyreg
import dataclasses
import io
import itertools
import multiprocessing
import os
import pickle
import signal
import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Iterable, Iterator, Sized
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from .exceptions import InputError, PlannerError
from .problem import GraspProblem

if TYPE_CHECKING:
    from .grasp_plan import GraspPlan
    from .plan import GraspPlanner, PlannerOptions
    from .robot_model import RobotModel

WORKER_PLANNERS = 4
"""How many built planners (robot and options) a worker process keeps, least recently used first out."""

START_METHODS = ("spawn", "forkserver", "fork")
"""Start methods of the default process pool (``multiprocessing``); the default is the first."""

STOP_TIMEOUT_S = 5.0
"""Wait [s] for a terminated worker of the call's own pool before it is killed."""


class BatchError(PlannerError):
    """Planning one problem of a batch raised an error (or its worker died) instead of returning a plan.

    Attributes:
        index: The problem's position in the iterable given to :func:`plan_many`.
        problem: The problem.
        error_type: The original error's type (``"InputError"``, ``"BrokenProcessPool"``, ...).
        detail: The original error's message.
        worker_traceback: The traceback in the worker ("" when the worker died or the
            executor failed before the planner ran).
        error: The original exception when it could be carried back from the worker
            (also the ``__cause__``), else None.
    """

    def __init__(self, index: int, problem: GraspProblem, error_type: str, detail: str, *,
                 worker_traceback: str = "", error: BaseException | None = None) -> None:
        super().__init__(f"problems[{index}] ({_describe(problem)}): {error_type}: {detail}")
        self.index = index
        self.problem = problem
        self.error_type = error_type
        self.detail = detail
        self.worker_traceback = worker_traceback
        self.error = error


def _describe(problem: GraspProblem) -> str:
    """A few words that find ``problem`` again: its name, else where its box is."""
    if problem.name:
        return repr(problem.name)
    x, y, z = (float(v) for v in problem.box.pose[:3, 3])
    return f"unnamed, box at ({x:.3f}, {y:.3f}, {z:.3f}) m"


# --------------------------------------------------------------------------------------
# The caller's side


def plan_many(problems: Iterable[GraspProblem], robot: str | os.PathLike | RobotModel | None = None,
              executor: Any = None, *, options: PlannerOptions | None = None, workers: int | None = None,
              ordered: bool = True, chunk_size: int = 1, max_in_flight: int | None = None,
              progress: bool = True, start_method: str = START_METHODS[0]) -> Iterator[Any]:
    """Plan every problem on an executor; yield the plans as :meth:`GraspPlanner.plan` returns them.

    The plans equal those of a sequential ``GraspPlanner(robot, options).plan(problem)``
    loop bit for bit (their ``time_s`` aside), each holding its problem as the planner
    resolved it. The iterable is read lazily, a bounded number of tasks ahead
    (``max_in_flight``), so a generator of a million problems is fine.

    Args:
        problems: The problems (any iterable; a sized one gives the progress bar its total).
        robot: A built-in setup name, a setup file path or a loaded
            :class:`~planner.robot_model.RobotModel` (sent by its source); None plans each
            problem for its own ``problem.robot``.
        executor: Where to plan: None starts a process pool of ``workers`` processes
            (stopped when the iteration ends); any :class:`concurrent.futures.Executor`
            (yours: left running); or a ``dask.distributed.Client`` (through
            ``client.get_executor()``).
        options: Planner options (default :class:`~planner.plan.PlannerOptions`).
        workers: Processes of the default pool (default: the CPUs this process may use);
            only with ``executor=None``.
        ordered: True yields plans in the order of ``problems``; False yields
            ``(index, plan)`` pairs as the plans complete.
        chunk_size: Problems per task (more amortizes the per-task overhead of a remote
            cluster; 1 balances best).
        max_in_flight: Most tasks submitted and not yet finished (default: four per worker).
        progress: Draw a progress bar on stderr.
        start_method: How the default pool starts its workers: ``"spawn"``,
            ``"forkserver"`` or ``"fork"``.

    Returns:
        An iterator; the work starts at its first ``next()``. Leaving the loop early
        (``break``, an exception, Ctrl-C) cancels the pending problems and stops the
        call's own pool.

    Raises:
        InputError: Bad arguments (at the call); a problem that is not a
            :class:`GraspProblem`, or names no robot when ``robot`` is None (when it is reached).
        RobotError: ``robot`` is not a known setup name or an existing setup file (at the call).
        BatchError: Planning a problem raised, or its worker died (when that problem's
            result is reached).
    """
    from .benchmarks.progress import Progress
    from .validation import as_integer

    robot_key, options_blob = _wire(robot, options)
    _check_start_method(start_method)
    chunk_size = as_integer(chunk_size, "chunk_size", minimum=1)
    if workers is not None:
        if executor is not None:
            raise InputError("workers", "only for the default process pool (executor=None); "
                                        "an executor you give has its own workers")
        workers = as_integer(workers, "workers", minimum=1)
    if not isinstance(ordered, bool) or not isinstance(progress, bool):
        raise InputError("ordered" if not isinstance(ordered, bool) else "progress", "must be True or False")
    pool = _Pool(executor, workers, start_method, robot_key, options_blob)
    window = pool.window if max_in_flight is None else as_integer(max_in_flight, "max_in_flight", minimum=1)
    total = len(problems) if isinstance(problems, Sized) else None
    bar = Progress(enabled=progress)
    return _run(iter(problems), robot_key, options_blob, pool, window, chunk_size, ordered, total, bar)


def robot_source(robot: str | os.PathLike | RobotModel) -> str:
    """What a worker needs to load ``robot``: a built-in setup's name, or the absolute path of a setup file.

    Raises:
        RobotError: Not a built-in setup name nor an existing setup file.
    """
    from .data import data_dir
    from .robot_setup import available_robots, resolve_setup_file

    source = getattr(robot, "source", None)  # a loaded RobotModel
    if isinstance(source, str):
        return source
    file = resolve_setup_file(robot)
    if file.stem in available_robots() and (data_dir("robots") / f"{file.stem}.toml").resolve() == file:
        return file.stem
    return str(file)


def _wire(robot: str | os.PathLike | RobotModel | None, options: PlannerOptions | None) -> tuple[str | None, bytes]:
    """The robot's source (None: each problem's own) and the pickled options, as every task carries them.

    Raises:
        RobotError: Unknown robot. InputError: ``options`` is not :class:`~planner.plan.PlannerOptions`.
    """
    from .plan import PlannerOptions

    if options is None:
        options = PlannerOptions()
    elif not isinstance(options, PlannerOptions):
        raise InputError("options", f"expected planner.PlannerOptions or None, got {type(options).__name__}")
    return (None if robot is None else robot_source(robot)), dumps(options)


def _check_start_method(start_method: object) -> None:
    if start_method not in START_METHODS:
        raise InputError("start_method", f"must be one of {list(START_METHODS)}, got {start_method!r}")


class _Pool:
    """The executor of one :func:`plan_many` call: the caller's, a Dask client's, or its own process pool."""

    def __init__(self, executor: Any, workers: int | None, start_method: str, robot_key: str | None,
                 options_blob: bytes) -> None:
        self.owned = executor is None
        self.dask = False
        self.executor: cf.Executor | None = None
        self._start = (workers or default_workers(), start_method, robot_key, options_blob)
        if executor is None:
            self.window = 4 * self._start[0]
        elif _is_dask_client(executor):
            self.dask = True
            self.executor = executor.get_executor(pure=False)  # ours to shut down; the client stays the caller's
            self.window = max(8, 4 * sum(executor.nthreads().values()))
        elif isinstance(executor, cf.Executor):
            self.executor = executor
            self.window = max(8, 4 * int(getattr(executor, "_max_workers", 0) or default_workers()))
        else:
            raise InputError("executor", f"expected None, a concurrent.futures.Executor or a "
                                         f"dask.distributed.Client, got {type(executor).__name__}")

    def submit(self, *args: Any) -> cf.Future:
        if self.executor is None:
            n, method, robot_key, options_blob = self._start
            self.executor = _process_pool(n, method, robot_key, options_blob)
        return self.executor.submit(_plan_chunk, *args)

    def close(self, completed: bool) -> None:
        """Release what the call started: its own pool (joined when ``completed``, else
        terminated), or the Dask executor wrapper (its remaining tasks cancelled)."""
        if self.executor is None:
            return
        if self.dask:
            self.executor.shutdown(wait=False)
        elif self.owned:
            _stop_process_pool(self.executor, completed)


def process_pool(workers: int | None = None, robot: str | os.PathLike | RobotModel | None = None, *,
                 options: PlannerOptions | None = None, start_method: str = START_METHODS[0]) -> cf.ProcessPoolExecutor:
    """The process pool :func:`plan_many` starts by default, to hold across many calls (its workers stay warm).

    Each worker ignores SIGINT, exits if this process dies, and builds the planner of
    ``robot`` and ``options`` when it starts (None: on its first problem). Pass it as
    ``executor``; shut it down yourself (``with process_pool(2, "baxter") as pool: ...``).

    Args:
        workers: Processes (default: the CPUs this process may use).
        robot: The robot to build the planner of at start (a name, a setup file, a model) or None.
        options: Planner options of that planner.
        start_method: ``"spawn"``, ``"forkserver"`` or ``"fork"``.

    Raises:
        InputError: Bad ``workers``, ``options`` or ``start_method``.
        RobotError: Unknown robot.
    """
    from .validation import as_integer

    _check_start_method(start_method)
    workers = default_workers() if workers is None else as_integer(workers, "workers", minimum=1)
    robot_key, options_blob = _wire(robot, options)
    return _process_pool(workers, start_method, robot_key, options_blob)


def _process_pool(workers: int, start_method: str, robot_key: str | None,
                  options_blob: bytes) -> cf.ProcessPoolExecutor:
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(start_method),
                                  initializer=_init_worker, initargs=(robot_key, options_blob))


def _is_dask_client(executor: Any) -> bool:
    return type(executor).__module__.split(".")[0] == "distributed" and hasattr(executor, "get_executor")


def default_workers() -> int:
    """Processes of the default pool: the CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _stop_process_pool(pool: cf.ProcessPoolExecutor, completed: bool) -> None:
    """Shut the pool down; unless it completed, terminate its workers first (running
    plans are abandoned), then join them, killing any that outlives :data:`STOP_TIMEOUT_S`."""
    if completed:
        pool.shutdown(wait=True)
        return
    # concurrent.futures offers no way to stop a running worker before Python 3.14
    # (terminate_workers); the processes are the pool's own, listed by pid.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(STOP_TIMEOUT_S)
        if p.is_alive():
            p.kill()
            p.join(STOP_TIMEOUT_S)


def _run(problems: Iterator[GraspProblem], robot_key: str | None, options_blob: bytes, pool: _Pool, window: int,
         chunk_size: int, ordered: bool, total: int | None, bar: Any) -> Iterator[Any]:
    pending: dict[cf.Future, list[tuple[int, GraspProblem]]] = {}
    ready: dict[int, GraspPlan | BatchError] = {}  # ordered: finished plans waiting for their turn
    numbered = enumerate(problems)
    next_index = done = 0
    exhausted = completed = False
    try:
        with bar:
            while True:
                while not exhausted and len(pending) < window:
                    chunk = list(itertools.islice(numbered, chunk_size))
                    if not chunk:
                        exhausted = True
                        break
                    tasks = [(i, dumps(_checked_problem(i, p, robot_key))) for i, p in chunk]
                    pending[pool.submit(robot_key, options_blob, tasks)] = chunk
                if not pending:
                    break
                finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for future in sorted(finished, key=lambda f: pending[f][0][0]):
                    for index, plan in _results(future, pending.pop(future)):
                        done += 1
                        if ordered:
                            ready[index] = plan
                        elif isinstance(plan, BatchError):
                            raise plan
                        else:
                            yield index, plan
                bar.update(done, total if total is not None else done + sum(map(len, pending.values())),
                           "planning")
                while next_index in ready:  # an error is raised at its problem's turn, after the plans before it
                    plan = ready.pop(next_index)
                    if isinstance(plan, BatchError):
                        raise plan
                    yield plan
                    next_index += 1
        completed = True
    finally:
        for future in pending:
            future.cancel()
        pool.close(completed)


def _checked_problem(index: int, problem: object, robot_key: str | None) -> GraspProblem:
    if not isinstance(problem, GraspProblem):
        raise InputError(f"problems[{index}]", f"expected a planner.GraspProblem, got {type(problem).__name__}")
    if robot_key is None and problem.robot is None:
        raise InputError(f"problems[{index}].robot", f"missing ({_describe(problem)}): give plan_many a "
                                                     "robot or name one in each problem")
    return problem


def _results(future: cf.Future,
             chunk: list[tuple[int, GraspProblem]]) -> Iterator[tuple[int, GraspPlan | BatchError]]:
    """The plans of one finished task, each with the caller's problem; a raised or lost one as a :class:`BatchError`."""
    # exception(), not result(): a broken pool gives every pending future the same exception
    # object, whose traceback would grow by a copy of these frames at every raise.
    e = future.exception()
    if e is not None:  # the worker died (BrokenProcessPool, Dask's KilledWorker) or the executor failed
        last = chunk[-1][0]
        for index, problem in chunk:
            others = "" if len(chunk) == 1 else f" (one of problems[{chunk[0][0]}..{last}], planned in one task)"
            error = BatchError(index, problem, type(e).__name__, f"the task ended without a plan{others}: {e}")
            error.__cause__ = e
            yield index, error
        return
    for (index, blob), (_, problem) in zip(future.result(), chunk, strict=True):
        result = loads(blob)
        yield index, result.batch_error(index, problem) if isinstance(result, _Raised) else result


# --------------------------------------------------------------------------------------
# The wire: pickle, with read-only mappings sent as dicts


def _proxy(mapping: dict) -> MappingProxyType:
    return MappingProxyType(mapping)


def _reduce_proxy(proxy: MappingProxyType) -> tuple:
    return _proxy, (dict(proxy),)


class _Pickler(pickle.Pickler):
    dispatch_table = copyreg.dispatch_table.copy()
    dispatch_table[MappingProxyType] = _reduce_proxy


def dumps(obj: object) -> bytes:
    """Pickle ``obj`` (read-only mappings included); :func:`loads` reads it back."""
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buffer.getvalue()


def loads(data: bytes) -> Any:
    """The object :func:`dumps` pickled."""
    return pickle.loads(data)


@dataclass(frozen=True)
class _Raised:
    """What a worker sends back when planning a problem raised."""

    error_type: str
    detail: str
    worker_traceback: str
    error: bytes | None  # the pickled exception, when it survives a round trip

    def batch_error(self, index: int, problem: GraspProblem) -> BatchError:
        error = None
        if self.error is not None:
            try:
                error = loads(self.error)
            except Exception:  # an exception type the caller's process cannot rebuild
                error = None
        batch = BatchError(index, problem, self.error_type, self.detail, worker_traceback=self.worker_traceback,
                           error=error)
        batch.__cause__ = error
        return batch


# --------------------------------------------------------------------------------------
# The worker's side

_WORKER_LOCK = threading.Lock()
_WORKER_PLANNERS: OrderedDict[tuple[str, bytes], GraspPlanner] = OrderedDict()


def worker_planner(robot_key: str, options_blob: bytes) -> GraspPlanner:
    """This process's planner for a robot source and pickled options, built on first use.

    The last :data:`WORKER_PLANNERS` are kept. Call with ``_WORKER_LOCK`` held. Its options do not run solves
    ahead in a second thread (``PlannerOptions.speculative_solves``): the workers already run one plan per core,
    and the plans are the same either way.
    """
    key = (robot_key, options_blob)
    planner = _WORKER_PLANNERS.get(key)
    if planner is None:
        from .plan import GraspPlanner

        planner = GraspPlanner(robot_key, dataclasses.replace(loads(options_blob), speculative_solves=False))
        _WORKER_PLANNERS[key] = planner
        while len(_WORKER_PLANNERS) > WORKER_PLANNERS:
            _WORKER_PLANNERS.popitem(last=False)
    _WORKER_PLANNERS.move_to_end(key)
    return planner


def warm_worker(robot: str | os.PathLike, options: PlannerOptions | None = None) -> int:
    """Build this process's planner of ``robot`` and ``options`` now, as a worker does on its
    first problem (e.g. on every worker of a Dask cluster: ``client.run(warm_worker, "baxter")``).

    Returns:
        This process's id.
    """
    robot_key, options_blob = _wire(robot, options)
    with _WORKER_LOCK:
        worker_planner(robot_key, options_blob)
    return os.getpid()


def _init_worker(robot_key: str | None, options_blob: bytes) -> None:
    """Start of a worker of the default pool: leave Ctrl-C to the caller, exit with it, keep the load's solves in
    this process, build the planner.

    The workers run one plan per core already: a load solver process of their own
    (:mod:`planner.load.solver_process`) would add a process (about 48 MB) per worker and no core to run it on.
    """
    from .load.solver_process import SOLVER_PROCESS

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    SOLVER_PROCESS.enabled = False
    # The parent is the caller (spawn, fork) or the fork server, which exits with the caller.
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True, name="palmgrasp-parent").start()
    if robot_key is not None:
        # A robot that does not build fails again in the first task, which reports it with its problem.
        with contextlib.suppress(Exception), _WORKER_LOCK:
            worker_planner(robot_key, options_blob)


def _exit_with_parent(parent_pid: int, interval_s: float = 0.5) -> None:
    """A worker whose parent died (the caller SIGKILLed: no clean-up ran) exits instead of waiting forever."""
    while True:
        if os.getppid() != parent_pid:
            os._exit(0)
        time.sleep(interval_s)


def _plan_chunk(robot_key: str | None, options_blob: bytes, tasks: list[tuple[int, bytes]]) -> list[tuple[int, bytes]]:
    """A task: plan each pickled problem with this process's planner; each result pickled."""
    with _WORKER_LOCK:
        return [(index, _plan_one(robot_key, options_blob, blob)) for index, blob in tasks]


def _plan_one(robot_key: str | None, options_blob: bytes, problem_blob: bytes) -> bytes:
    try:
        problem = loads(problem_blob)
        planner = worker_planner(robot_key if robot_key is not None else problem.robot, options_blob)
        plan = planner.plan(problem)
        return dumps(plan)  # with its problem as the planner resolved it (the robot's palm radius filled in)
    except Exception as e:
        return dumps(_raised(e))


def _raised(e: Exception) -> _Raised:
    try:
        carried = dumps(e)
        loads(carried)  # e.g. InputError(field, message) cannot be rebuilt from its args
    except Exception:
        carried = None
    text = "".join(traceback.format_exception(e))
    return _Raised(type(e).__name__, str(e), text, carried)

