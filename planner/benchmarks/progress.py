"""A small progress bar on stderr (no dependency): ``label [#####.....] 12/40 0:03 eta 0:07``."""

from __future__ import annotations

import sys
import time


class Progress:
    """Progress bar on a stream, redrawn at most every ``interval_s``.

    On a terminal it redraws one line; elsewhere (a log file) it writes a line per
    redraw, at most every ``interval_s`` (default 0.2 s on a terminal, 30 s otherwise).

    Args:
        stream: Where to draw (default ``sys.stderr``).
        interval_s: Smallest time between two redraws [s].
        enabled: False draws nothing.
    """

    def __init__(self, stream=None, interval_s: float | None = None, enabled: bool = True) -> None:
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s if interval_s is not None else (0.2 if self.tty else 30.0)
        self.enabled = enabled
        self._label = None
        self._start = self._last = 0.0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, done: int, total: int, label: str) -> None:
        """Report ``done`` of ``total`` steps of the task ``label``."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if label != self._label:
            if self._label is not None and self.tty:
                self.stream.write("\n")
            self._label, self._start, self._last = label, now, 0.0
        if now - self._last < self.interval_s and done < total:
            return
        self._last = now
        elapsed = now - self._start
        eta = elapsed / done * (total - done) if done else 0.0
        width = 30
        filled = int(width * done / total) if total else width
        line = (f"{label:28s} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} "
                f"{_clock(elapsed)} eta {_clock(eta)}")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        self.stream.flush()

    def close(self) -> None:
        """End the current bar's line."""
        if self.enabled and self._label is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()
        self._label = None


def _clock(seconds: float) -> str:
    minutes, s = divmod(int(seconds), 60)
    return f"{minutes}:{s:02d}"
