"""planner.deferred.Deferred: computed once, on the first read, from any number of threads; a failed compute is
tried again; a pickle holds the compute or the value."""

from __future__ import annotations

import functools
import pickle
import threading
import time

import pytest

from planner.deferred import Deferred

CALLS: list[int] = []


def _slow_square(x: int) -> int:
    CALLS.append(x)
    time.sleep(0.01)  # long enough for every thread below to be waiting on the lock
    return x * x


def test_the_value_is_computed_once_by_the_first_of_many_threads():
    CALLS.clear()
    value = Deferred(functools.partial(_slow_square, 7))
    assert not value.computed
    results = []
    threads = [threading.Thread(target=lambda: results.append(value.get())) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [49] * 8 and CALLS == [7] and value.computed


def test_a_failed_compute_is_tried_again():
    attempts = []

    def flaky() -> str:
        attempts.append(1)
        if len(attempts) == 1:
            raise RuntimeError("solver stopped")
        return "ok"

    value = Deferred(flaky)
    with pytest.raises(RuntimeError, match="solver stopped"):
        value.get()
    assert not value.computed and value.get() == "ok" and len(attempts) == 2


def test_a_pickle_holds_the_compute_before_the_read_and_the_value_after():
    CALLS.clear()
    value = Deferred(functools.partial(_slow_square, 3))
    early = pickle.loads(pickle.dumps(value))
    assert not early.computed and CALLS == []
    assert value.get() == 9
    late = pickle.loads(pickle.dumps(value))
    assert late.computed and late.get() == 9 and CALLS == [3]  # the late copy did not compute again
    assert early.get() == 9 and CALLS == [3, 3]
