"""Sharing built CasADi functions between threads.

A built planner is meant to be shared: one :class:`~planner.plan.GraspPlanner` (or the one
:func:`~planner.plan.plan_grasp` caches) may plan from several threads at once. CasADi does
not make that safe by itself:

- calling one IPOPT ``nlpsol`` Function from two threads at once crashes the process
  (SIGSEGV or SIGABRT inside ``Function.call``; CasADi releases the GIL while it runs, and
  separate ``nlpsol`` instances do run in parallel), and ``Function.stats()`` reports on
  one memory slot, not on the caller's solve;
- CasADi's symbolic graphs (SX nodes) are reference-counted without atomics, so building
  expressions or Functions must not overlap with another thread doing the same.

So every symbolic construction holds :data:`SYMBOLIC_LOCK` (:func:`symbolic`), and the
numeric Functions of an NLP are handed out by a :class:`FunctionPool`: a caller checks out
a set no other thread is using, built on demand up to the pool's size (default: the
number of cores this process may run on, at most four); beyond it, callers wait for a set
to come back.
A pool of one is a lock; an unbounded pool is a copy per concurrent thread. Every copy is
a new ``nlpsol`` of the same expressions, so every set gives the same result bit for bit.
``python -m planner.benchmarks.threads`` measures the three (README, "Threads").
"""

from __future__ import annotations

import contextlib
import functools
import os
import queue
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from typing import Generic, TypeVar

from .validation import as_integer

__all__ = ["DEFAULT_POOL_LIMIT", "SYMBOLIC_LOCK", "Background", "FunctionPool", "default_pool_size", "pool_size",
           "symbolic"]

T = TypeVar("T")

SYMBOLIC_LOCK = threading.RLock()
"""Held while CasADi symbolic expressions and Functions are built (re-entrant: builds nest)."""

pool_size: int | None = None
"""Size of the pools made from now on: None for :func:`default_pool_size` (the threads benchmark sets it)."""


DEFAULT_POOL_LIMIT = 4
"""Most sets a pool makes by default: each copy costs about one NLP build's memory (up to ~200 MB
on Baxter), so a 64-core machine should not make 64 of every NLP unless told (:data:`pool_size`)."""


def default_pool_size() -> int:
    """The cores this process may run on (more sets than that cannot run at once), at most
    :data:`DEFAULT_POOL_LIMIT`."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, DEFAULT_POOL_LIMIT))


def symbolic(build: Callable[..., T]) -> Callable[..., T]:
    """Decorator: run ``build`` holding :data:`SYMBOLIC_LOCK`."""

    @functools.wraps(build)
    def locked(*args, **kwargs):
        with SYMBOLIC_LOCK:
            return build(*args, **kwargs)

    return locked


class FunctionPool(Generic[T]):
    """Hands out sets of built Functions, each to one caller at a time.

    Args:
        first: The set built with the object.
        copy: Builds another set with the same numerics (a new ``nlpsol`` of the same NLP);
            called holding :data:`SYMBOLIC_LOCK` when every set is in use and the pool is
            not full.
        size: Most sets, ``first`` included (1: a lock); None for :data:`pool_size`, or
            :func:`default_pool_size`.

    Raises:
        InputError: ``size`` is not an integer >= 1.
    """

    def __init__(self, first: T, copy: Callable[[], T], size: int | None = None) -> None:
        size = pool_size if size is None else size
        self.size = default_pool_size() if size is None else as_integer(size, "size", minimum=1)
        self._copy = copy
        self._free = [first]
        self._made = 1
        self._ready = threading.Condition(threading.Lock())

    @property
    def built(self) -> int:
        """How many sets exist (1 until two callers overlap)."""
        return self._made

    def reserve(self, count: int) -> None:
        """Build sets now, before any caller needs them, until ``count`` exist (at most the pool's size): for
        callers known to overlap (:mod:`planner.speculation`), whose first overlap would otherwise wait for a
        build."""
        while True:
            with self._ready:
                if self._made >= min(count, self.size):
                    return
                self._made += 1
            self._give_back(self._build())

    def _build(self) -> T:
        """A new set, counted in ``_made`` by the caller already (uncounted again if the build fails)."""
        try:
            with SYMBOLIC_LOCK:
                return self._copy()
        except BaseException:
            with self._ready:
                self._made -= 1
                self._ready.notify()
            raise

    def _give_back(self, functions: T) -> None:
        with self._ready:
            self._free.append(functions)
            self._ready.notify()

    @contextlib.contextmanager
    def checkout(self) -> Iterator[T]:
        """A set that only the caller uses until the ``with`` block ends."""
        with self._ready:
            while not self._free and self._made >= self.size:
                self._ready.wait()
            functions = self._free.pop() if self._free else None
            if functions is None:
                self._made += 1
        if functions is None:
            functions = self._build()
        try:
            yield functions
        finally:
            self._give_back(functions)


_START_WAIT_S = 1.0
"""Longest a :meth:`Background.submit` waits for its worker to reach the call [s] (it reaches it in microseconds;
the call's result comes through its future all the same)."""


class Background:
    """One worker thread that runs a call beside its caller's work, for calls that release the GIL (clarabel's
    conic solves: :mod:`planner.load.statics`), so the two run on two cores.

    :meth:`submit` hands the call to the worker and returns its :class:`~concurrent.futures.Future`, or None
    when the worker is busy with another thread's call: the caller then runs the call itself, so threads that plan
    at once never queue behind one worker. The worker starts with the first call (a daemon thread named ``name``,
    idle on its queue between calls) and again in a forked child, which has none of its parent's threads.

    Why a worker that stays (and not one per plan, like :class:`planner.speculation.Speculation`'s): starting and
    joining a thread took about 0.2 ms (a one-off timing, the machine busy), half or more of what running the load's
    solve beside a verification's checks saves (0.3-0.5 ms, README "Speed", stop 39).
    """

    def __init__(self, name: str) -> None:
        self._name = name
        self._forked()
        os.register_at_fork(after_in_child=self._forked)

    def _forked(self) -> None:
        self._busy = threading.Lock()  # held from a submit until its call has run
        self._queue: queue.SimpleQueue | None = None  # (the worker's, once started in this process)

    def submit(self, call: Callable[..., T], *args) -> Future | None:
        """Run ``call(*args)`` in the worker: its future, or None if the worker is busy (run it yourself)."""
        if not self._busy.acquire(blocking=False):
            return None
        try:
            if self._queue is None:
                self._queue = queue.SimpleQueue()
                threading.Thread(target=self._run, args=(self._queue,), name=self._name, daemon=True).start()
            future: Future = Future()
            started = threading.Event()
            self._queue.put((future, call, args, started))
        except BaseException:
            self._busy.release()
            raise
        # Wait (the GIL released) until the worker is at the call, which gives the GIL back at once: otherwise the
        # worker would wait for it while this thread runs Python (up to the interpreter's 5 ms switch interval).
        started.wait(_START_WAIT_S)
        return future

    def _run(self, calls: queue.SimpleQueue) -> None:
        while True:
            future, call, args, started = calls.get()
            started.set()
            try:
                result = call(*args)
            except BaseException as e:  # the caller's error, raised where it reads the result
                self._busy.release()
                future.set_exception(e)
            else:
                self._busy.release()
                future.set_result(result)
