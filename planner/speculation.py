"""Relaxation solves run ahead of the search, in a second thread (``PlannerOptions.speculative_solves``).

The search tries a candidate's seeds one after another and stops at the first posture that verifies
(:meth:`planner.plan.GraspPlanner.plan`), so the NLP from the next seed is needed only when the current
one fails, and for the seeds whose palms start off their faces that is most of the time (on the
benchmark suites, seeds 0-3, 400 problems per robot: 31 of the 225 capped solves on dual_ur5
converged, 58 of 220 on dual_panda, 26 of 237 on Baxter). A :class:`Speculation` solves the next seed's
relaxation (the NLP without the clearance rows, what :func:`planner.lazy_clearance.solve_lazily`
solves first) in a worker thread while the current one runs; IPOPT releases the GIL (:mod:`planner.threads`).

The search still takes every result in its own order and verifies it in the calling thread, so the plan
is the one it makes without speculation: every solve is a pure function of its problem, faces, seed and
iteration cap, and the pool's copies of an NLP give the same result bit for bit
(:class:`~planner.threads.FunctionPool`); only the wall time changes (``tests/test_speculation.py``
compares plans both ways). A solve the search does not get to is wasted work: :meth:`Speculation.close`
stops the ones still running at their next IPOPT iteration (a cancel event the iteration callback reads,
:class:`planner.nlp.Deadline`) and joins the workers, so no thread of a plan outlives it. A plan whose budget runs
out waits for that iteration too: 1-2 ms past the deadline (33-34 ms on a 30 ms budget against 31-32 ms without
solves run ahead, a one-off on dual_ur5-0014), which matters only for budgets of a few tens of milliseconds.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .box import Face
    from .nlp import GraspNLP, NLPSolution, Stall
    from .problem import GraspProblem

__all__ = ["WORKERS", "Replay", "Speculation"]

WORKERS = 2
"""Worker threads per plan, started by its first solve run ahead: the one the search waits for and the one after
it (a solve the search reaches before any worker started it runs in the calling thread)."""


class Speculation:
    """The relaxation solves of one plan, each started at most once, the next one ahead of the search.

    Args:
        relaxation: The NLP without the clearance rows.
        problem: The plan's problem.
        deadline: ``time.perf_counter()`` value [s] at which every solve stops (the plan's budget).
        stall: The stall rule of every solve with an iteration cap (the search's capped solves,
            :attr:`~planner.plan.PlannerOptions.screen_stall`); None: none.
    """

    def __init__(self, relaxation: GraspNLP, problem: GraspProblem, deadline: float,
                 stall: Stall | None = None) -> None:
        self._nlp, self._problem, self._deadline, self._stall = relaxation, problem, deadline, stall
        self._executor: ThreadPoolExecutor | None = None  # started by the first solve
        self._futures: dict[tuple, Future] = {}
        self._ahead: dict[tuple[str, ...], Replay] = {}
        self._cancel: threading.Event | None = None  # with the executor (most plans start none: no Event to set)

    @property
    def started(self) -> int:
        """How many solves were started ahead, in the workers (run or running)."""
        return len(self._futures)

    def plan_ahead(self, key: tuple[str, ...], starts: Iterable[tuple[np.ndarray, int | None]]) -> None:
        """The solves candidate ``key`` may run next, in the search's order: ``(seed, iteration cap)``, read
        one at a time as the solves before them start (an iterator may compute each seed only then)."""
        self._ahead[key] = Replay(starts)

    def solve(self, key: tuple[str, ...], faces: tuple[Face, Face], seed: np.ndarray,
              cap: int | None, ahead: bool = True) -> NLPSolution:
        """The relaxation's solution on ``faces`` from ``seed`` with iteration cap ``cap`` (what
        ``relaxation.solve`` returns, with the stall rule where ``cap`` is not None): a worker's if it was
        started ahead, else solved in the calling thread; with ``ahead``, the solve that follows it in the
        candidate's :meth:`plan_ahead` starts beside it, in a worker."""
        seed_bytes = np.asarray(seed, dtype=float).tobytes()
        future = self._futures.get((key, seed_bytes, cap))
        if ahead and key in self._ahead:
            found = False
            for following, following_cap in self._ahead[key]:
                following_bytes = np.asarray(following, dtype=float).tobytes()
                if found:
                    self._start(key, faces, following_bytes, following, following_cap)
                    break
                found = following_bytes == seed_bytes and following_cap == cap
        if future is not None:
            return future.result()
        return self._nlp.solve(self._problem, faces, seed, deadline=self._deadline, max_iter=cap,
                               stall=self._stall_of(cap))

    def _stall_of(self, cap: int | None) -> Stall | None:
        return None if cap is None else self._stall

    def _start(self, key: tuple[str, ...], faces: tuple[Face, Face], seed_bytes: bytes, seed: np.ndarray,
               cap: int | None) -> Future:
        entry = (key, seed_bytes, cap)
        future = self._futures.get(entry)
        if future is None:
            if self._executor is None:
                self._executor = ThreadPoolExecutor(WORKERS, thread_name_prefix="palmgrasp-speculation")
                self._cancel = threading.Event()
            future = self._executor.submit(self._nlp.solve, self._problem, faces, np.array(seed, dtype=float),
                                           deadline=self._deadline, max_iter=cap, cancel=self._cancel,
                                           stall=self._stall_of(cap))
            self._futures[entry] = future
        return future

    def close(self) -> None:
        """Stop the solves still running (at their next IPOPT iteration), drop the queued ones, and join the
        workers."""
        if self._executor is not None:
            self._cancel.set()
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None


class Replay:
    """An iterator's items, each computed once, for several readers in turn: the search's loop over a candidate's
    seeds and the look ahead of :meth:`Speculation.solve` read the same face IK runs."""

    def __init__(self, items: Iterable) -> None:
        self._items: Iterator = iter(items)
        self._done: list = []
        self._exhausted = False

    def __iter__(self) -> Iterator:
        k = 0
        while True:
            if k == len(self._done):
                if self._exhausted:
                    return
                try:
                    self._done.append(next(self._items))
                except StopIteration:
                    self._exhausted = True
                    return
            yield self._done[k]
            k += 1
