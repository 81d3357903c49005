"""A value computed when first read: what a result holds in place of a number it may never be asked for.

A plan is built on a hot path (a tracking loop re-plans every few milliseconds) and holds a few values that only
a report reads: the required friction (:class:`planner.grasp_plan.GraspPlan`), the load's free squeeze and payload
(:class:`planner.load.LoadBounds`). Each is a :class:`Deferred`: its ``compute`` runs on the first :meth:`get`,
once (a lock: a plan may be read from several threads), and the value is kept.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["Deferred"]

T = TypeVar("T")


class Deferred(Generic[T]):
    """``compute()``'s value, computed on the first :meth:`get` and kept.

    A copy or a pickle holds ``compute`` (which must then pickle: a module-level function, or a
    ``functools.partial`` of one) until the value is computed, and the value after.
    """

    def __init__(self, compute: Callable[[], T]) -> None:
        self._compute: Callable[[], T] | None = compute
        self._value: T | None = None
        self._lock = threading.Lock()

    @property
    def computed(self) -> bool:
        """Whether :meth:`get` has computed the value."""
        return self._compute is None

    def get(self) -> T:
        """The value, computed now if no call has yet (if ``compute`` raises, the next call tries again)."""
        with self._lock:
            if self._compute is not None:
                self._value, self._compute = self._compute(), None
            return self._value

    def __reduce__(self):
        with self._lock:
            if self._compute is None:
                return _known, (self._value,)
            return Deferred, (self._compute,)


def _known(value):
    """A :class:`Deferred` already holding ``value`` (how a computed one pickles)."""
    out = Deferred(lambda: value)
    out.get()
    return out
