"""Benchmarks, runnable as ``python -m planner.benchmarks.<name>``.

Each prints medians and ratios against a baseline measured in the same process. Each module
ends in ``raise SystemExit(run_main(main))``: a missing extra or bad input ends the run as the
``palmgrasp`` commands end it, in one line on stderr with exit status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from ..exceptions import PlannerError


def run_main(main: Callable[[], int | None]) -> int:
    """Run a benchmark's ``main()``; its exit status (0 for None), or 2 after one line on stderr
    for a :class:`~planner.exceptions.PlannerError` (a missing extra, bad input)."""
    from ..cli import one_line

    try:
        return int(main() or 0)
    except PlannerError as e:
        stem = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else "<name>"
        print(f"python -m planner.benchmarks.{stem}: error: {one_line(str(e))}", file=sys.stderr)
        return 2
