"""The ``palmgrasp`` command line.

Each sub-command lives in its own module under :mod:`planner.commands` and provides
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``. Commands are
discovered from that package, so adding one is adding a module.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from . import commands
from .exceptions import PlannerError


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per module in :mod:`planner.commands`."""
    parser = argparse.ArgumentParser(
        prog="palmgrasp",
        description="Force-closure grasps of large objects with two flat palms on two robot arms.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        cmd = sub.add_parser(info.name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``palmgrasp`` script; returns the process exit status.

    Exit status: whatever the command returns (0 for a completed run), 2 with a one-line
    message on stderr for bad input or any other :class:`PlannerError`.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args))
    except PlannerError as e:
        print(f"palmgrasp {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `palmgrasp plan | head`: the reader left, nothing to report
        sys.stderr.close()
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
