"""``palmgrasp plan``: plan a verified two-palm grasp for a problem file or built-in problem.

Exit status: 0 when a verified grasp was found, 1 when none was (the summary says why),
2 for bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

HELP = "plan a verified force-closure grasp for a problem (default: the built-in carton for Baxter)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp plan``."""
    from ..problem import DEFAULT_PROBLEM

    parser.add_argument("problem", nargs="?", default=DEFAULT_PROBLEM,
                        help=f"a built-in problem name or a .toml problem file (default: {DEFAULT_PROBLEM}); "
                             "--list shows the built-in ones")
    parser.add_argument("--list", action="store_true", help="list the built-in problems and exit")
    parser.add_argument("--faces", metavar="F1,F2",
                        help="force the face of each arm, in the robot's arm order, e.g. --faces=+y,-y")
    parser.add_argument("--json", action="store_true", help="print the plan as JSON (GraspPlan.to_dict())")
    parser.add_argument("--view", action="store_true",
                        help="show the plan in meshcat (served on 127.0.0.1) until Ctrl-C")
    parser.add_argument("--port", type=int, default=None, help="port of the --view server (default: a free one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the --view server binds to (default 127.0.0.1: this machine only; "
                             "0.0.0.0: every interface, anyone on the network can open the scene)")
    parser.add_argument("--html", metavar="FILE", help="write the plan's scene as a self-contained HTML page")


def run(args: argparse.Namespace) -> int:
    """Plan, print, optionally show; returns 0 for a verified grasp, 1 otherwise."""
    from ..exceptions import InputError
    from ..plan import GraspPlanner
    from ..problem import available_problems, load_problem

    if args.list:
        for name in available_problems():
            print(f"{name:24s} {load_problem(name).description}")
        return 0
    problem = load_problem(args.problem)
    if args.faces:
        problem = dataclasses.replace(problem, faces=tuple(f.strip() for f in args.faces.split(",")))
    if problem.robot is None:
        raise InputError(f"{problem.source_file}: robot", "missing: name the robot setup the problem is for")
    check_outputs(args)  # bad output targets and ports fail before planning
    plan = GraspPlanner(problem.robot).plan(problem)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
    else:
        print(f"problem {problem.name}: {problem.description}")
        print(plan.summary())
    if args.html:
        from ..viz.scene import save_plan_html

        size = save_plan_html(plan, args.html)
        if not args.json:
            print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
    if args.view:
        from ..viz.scene import view_plan

        view_plan(plan, port=args.port, host=args.host)
    return 0 if plan.success else 1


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
