"""What the C++ libraries print, kept off the user's terminal.

pinocchio's URDF parser (urdfdom, through console_bridge) writes its complaints about a
malformed URDF straight to the process's standard error (file descriptor 2), two lines
each (``Error:   child link [x] of joint [y] not found`` and ``at line 262 in
.../model.cpp``), before pinocchio raises its own, vaguer ``ValueError``. Python cannot
silence that from its side (``sys.stderr`` is not involved), so :func:`captured_stderr`
points descriptor 2 at a temporary file for the duration of such a call and hands back
what was written; the caller puts the library's first message into its own one-line
error. The redirection is process-wide while it lasts (a parse: milliseconds), so it is
taken under a lock and only around calls that print.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
import threading
from collections.abc import Iterator

__all__ = ["CapturedOutput", "captured_stderr"]

_LOCK = threading.Lock()
_URDFDOM_LINE = re.compile(r"^\s*(Error|Warning):\s+(.*?)\s*$")
_LOCATION = re.compile(r"^\s*at line \d+ in ")


class CapturedOutput:
    """The text a C++ library wrote to standard error during :func:`captured_stderr` (filled on exit)."""

    def __init__(self) -> None:
        self.text = ""

    def messages(self) -> list[str]:
        """The library's messages, one per entry: urdfdom's ``Error:``/``Warning:`` lines without
        their source locations, or else every non-empty line."""
        lines = [line for line in self.text.splitlines() if line.strip()]
        tagged = [m.group(2) for m in map(_URDFDOM_LINE.match, lines) if m]
        return tagged or [line.strip() for line in lines if not _LOCATION.match(line)]

    def first(self) -> str:
        """The first message, or ``""``."""
        messages = self.messages()
        return messages[0] if messages else ""


@contextlib.contextmanager
def captured_stderr() -> Iterator[CapturedOutput]:
    """Capture what native code writes to file descriptor 2 inside the ``with`` block.

    Without a usable descriptor 2 (closed, or not a real file), the block runs uncaptured.
    """
    output = CapturedOutput()
    with _LOCK:
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError, AttributeError):
            yield output
            return
        with tempfile.TemporaryFile() as capture:
            os.dup2(capture.fileno(), 2)
            try:
                yield output
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                capture.seek(0)
                output.text = capture.read(100_000).decode("utf-8", errors="replace")
