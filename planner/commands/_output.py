"""What the commands share about their output: JSON error objects under ``--json``, the viewer options.

A command run with ``--json`` promises JSON on stdout, so a failure prints a JSON error
object there too (and, as without ``--json``, one line on stderr and exit status 2)::

    {"success": false, "error": {"type": "InputError", "field": "mu",
                                 "message": "must be > 0, got -1.0", "text": "mu: must be > 0, got -1.0"},
     "command": "plan", "exit_status": 2}

(``field`` is null for errors that are not about one input value.) This module's name
starts with ``_``, so :mod:`planner.cli` does not take it for a command.
"""

from __future__ import annotations

import argparse
import functools
import json
from collections.abc import Callable

from ..exceptions import InputError, PlannerError

EXIT_ERROR = 2
"""Exit status of a run that failed with a :class:`PlannerError` (see :func:`planner.cli.main`)."""


def error_object(error: PlannerError, command: str) -> dict:
    """The JSON error object of ``error`` raised by ``palmgrasp COMMAND``."""
    field = error.field if isinstance(error, InputError) else None
    message = error.message if isinstance(error, InputError) else str(error)
    return {"success": False,
            "error": {"type": type(error).__name__, "field": field, "message": message, "text": str(error)},
            "command": command, "exit_status": EXIT_ERROR}


def json_errors(command: str) -> Callable[[Callable[[argparse.Namespace], int]], Callable[[argparse.Namespace], int]]:
    """Decorate a command's ``run(args)``: under ``args.json`` a :class:`PlannerError` is also
    printed as a JSON error object on stdout, then re-raised for the CLI's one-line message."""

    def decorate(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
        @functools.wraps(run)
        def wrapper(args: argparse.Namespace) -> int:
            try:
                return run(args)
            except PlannerError as e:
                if getattr(args, "json", False):
                    print(json.dumps(error_object(e, command), indent=2), flush=True)
                raise

        return wrapper

    return decorate


def add_viewer_arguments(parser: argparse.ArgumentParser, what: str, *, meshes: bool = True) -> None:
    """``--view``, ``--port``, ``--html FILE`` and (with a robot: ``meshes``) ``--meshes`` for a
    command that draws ``what`` (e.g. "the plan")."""
    parser.add_argument("--view", action="store_true", help=f"show {what} in meshcat (served on 127.0.0.1) "
                                                             "until Ctrl-C")
    parser.add_argument("--port", type=int, default=None, help="port of the --view server (default: a free one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the --view server binds to (default 127.0.0.1: this machine only; "
                             "0.0.0.0: every interface, anyone on the network can open the scene)")
    parser.add_argument("--html", metavar="FILE", help=f"write {what} as a self-contained HTML page")
    if meshes:
        from ..viz.primitives import MESHES
        from ..viz.scene import HTML_MESHES, VIEW_MESHES

        parser.add_argument("--meshes", choices=MESHES, default=None,
                            help=f"robot geometry drawn by --view (default {VIEW_MESHES}) and --html (default "
                                 f"{HTML_MESHES}: a small page; visual: the real meshes, tens of MB for Baxter)")


def check_outputs(args: argparse.Namespace) -> None:
    """``--html FILE`` writable, ``--port`` valid and free on ``--host``: checked before anything is computed.

    Raises:
        InputError: The first output target that cannot work.
    """
    if args.html:
        from ..viz.export import check_output_file

        check_output_file(args.html, "--html")
    if args.view or args.port is not None or args.host != "127.0.0.1":
        from ..viz.server import check_port_free

        check_port_free(args.port, args.host)
