"""The ``palmgrasp`` command line.

Each sub-command lives in its own module under :mod:`planner.commands` and provides
``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``. Commands are
discovered from that package, so adding one is adding a module.

Options every command takes (before or after the command's name): ``-v``/``--verbose``
(repeatable: INFO, then DEBUG messages of the library's loggers) and ``-q``/``--quiet``
(only errors); ``palmgrasp --version`` prints the version. The library logs through the
standard :mod:`logging` module (``logging.getLogger(__name__)`` in each module, under the
``planner`` logger); the CLI sends those records to stderr as ``palmgrasp: LEVEL: message``.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Sequence

from . import __version__, commands
from .exceptions import PlannerError

LOG_FORMAT = "palmgrasp: %(levelname)s: %(message)s"
"""How the CLI prints the library's log records (on stderr)."""


def _add_verbosity(parser: argparse.ArgumentParser, default: object) -> None:
    """``-v``/``-q``; on the sub-commands with ``default=SUPPRESS`` so they do not reset the top level's."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-v", "--verbose", action="count", default=default,
                       help="say more: -v the planner's progress (INFO), -vv every solve (DEBUG)")
    group.add_argument("-q", "--quiet", action="count", default=default,
                       help="say less: only errors (no warnings)")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per module in :mod:`planner.commands`."""
    parser = argparse.ArgumentParser(
        prog="palmgrasp",
        description="Force-closure grasps of large objects with two flat palms on two robot arms.",
    )
    parser.add_argument("--version", action="version", version=f"palmgrasp {__version__}")
    _add_verbosity(parser, 0)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        cmd = sub.add_parser(info.name, help=module.HELP, description=module.HELP)
        _add_verbosity(cmd, argparse.SUPPRESS)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def log_level(verbose: int, quiet: int) -> int:
    """The level of the ``planner`` logger for ``-v`` x ``verbose`` / ``-q`` x ``quiet``:
    WARNING by default, INFO with ``-v``, DEBUG with ``-vv``, ERROR with ``-q``."""
    if quiet:
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)


def configure_logging(level: int) -> logging.Handler:
    """Send the ``planner`` loggers' records at ``level`` and above to stderr; returns the handler.

    Only the library's own logger is configured (not the root logger), and only once per
    process: a second call replaces the handler of the first.
    """
    logger = logging.getLogger("planner")
    for old in [h for h in logger.handlers if getattr(h, "_palmgrasp_cli", False)]:
        logger.removeHandler(old)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    handler._palmgrasp_cli = True  # type: ignore[attr-defined]
    logger.addHandler(handler)
    logger.setLevel(level)
    return handler


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``palmgrasp`` script; returns the process exit status.

    Exit status: whatever the command returns (0 for a completed run), 2 with a one-line
    message on stderr for bad input or any other :class:`PlannerError`, and when the output
    cannot be written (a full disk); 0 when the reader of a pipe left.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(log_level(args.verbose or 0, args.quiet or 0))
    try:
        status = int(args._run(args))
        sys.stdout.flush()  # a full disk or a closed pipe shows here, not after main returns
        return status
    except PlannerError as e:
        print(f"palmgrasp {args.command}: error: {one_line(str(e))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `palmgrasp plan | head`: the reader left, nothing to report
        _silence_stdout()
        return 0
    except OSError as e:
        if e.errno not in (errno.ENOSPC, errno.EIO, errno.EDQUOT, errno.EFBIG):
            raise
        _silence_stdout()  # the output cannot be written: say so once, on stderr
        print(f"palmgrasp {args.command}: error: cannot write the output: {e.strerror}", file=sys.stderr)
        return 2


MESSAGE_CHARS = 1000
"""Longest error line the CLI prints [characters]."""


def one_line(text: str) -> str:
    """An error message on one line of at most :data:`MESSAGE_CHARS` characters."""
    text = " ".join(text.split())
    return text if len(text) <= MESSAGE_CHARS else text[:MESSAGE_CHARS - 3] + "..."


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush at exit cannot fail again."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
