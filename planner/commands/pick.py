"""``palmgrasp pick``: plan a verified pick (reach, approach, squeeze, lift, hold) for a problem.

Exit status: 0 when every stage verified, 1 when not (the summary names the failed stage
and why), 2 for bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

HELP = "plan a pick (reach, approach, squeeze, lift, hold) as timed joint trajectories of both arms"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp pick``."""
    from ..pick.motion import ReachEngine
    from ..problem import DEFAULT_PROBLEM

    parser.add_argument("problem", nargs="?", default=DEFAULT_PROBLEM,
                        help=f"a built-in problem name or a .toml problem file (default: {DEFAULT_PROBLEM})")
    parser.add_argument("--faces", metavar="F1,F2", help="force the face of each arm, e.g. --faces=+y,-y")
    parser.add_argument("--start", default="home",
                        help="start posture: 'home' (the setup's, the default), 'rest', or a JSON file "
                             "{arm: [joint values]}")
    parser.add_argument("--standoff", type=float, default=0.08, metavar="M",
                        help="pre-grasp distance of the palms from their faces [m] (default 0.08)")
    parser.add_argument("--min-standoff", type=float, default=None, metavar="M",
                        help="smallest standoff accepted near the edge of reach [m] (default: a quarter of --standoff)")
    parser.add_argument("--squeeze", type=float, default=0.005, metavar="M",
                        help="how far the palms press past the faces [m] (default 0.005)")
    parser.add_argument("--lift", type=float, default=0.10, metavar="M", help="lift height [m] (default 0.10)")
    parser.add_argument("--hold", type=float, default=1.0, metavar="S", help="how long to hold the box up [s]")
    parser.add_argument("--retreat", action="store_true", help="set the box down and retreat instead of holding")
    parser.add_argument("--engine", default="auto", choices=[e.value for e in ReachEngine],
                        help="how the reach is planned when the straight joint path collides (default: auto)")
    parser.add_argument("--json", action="store_true", help="print the plan as JSON (PickPlan.to_dict())")
    parser.add_argument("--save", metavar="FILE", help="write the plan with its trajectories as JSON (load_pick)")
    parser.add_argument("--view", action="store_true", help="play the pick in meshcat (127.0.0.1) until Ctrl-C")
    parser.add_argument("--port", type=int, default=None, help="port of the --view server (default: a free one)")
    parser.add_argument("--html", metavar="FILE", help="write the pick's animation as a self-contained HTML page")


def _start(args: argparse.Namespace, robot) -> dict | None:
    from ..fields import Fields, read_document

    if args.start == "home":
        return None
    if args.start == "rest":
        return robot.split(robot.rest)
    doc = Fields(read_document(args.start, what="start posture"), args.start)
    doc.allowed(robot.arms)
    return {arm: doc.vector(arm, len(robot.arm_joints[arm])) for arm in robot.arms}


def run(args: argparse.Namespace) -> int:
    """Plan, print, optionally save and show; returns 0 for a verified pick, 1 otherwise."""
    from ..exceptions import InputError
    from ..pick import PickOptions, PickParameters, ReachOptions, pick_planner
    from ..plan import GraspPlanner
    from ..problem import load_problem
    from ..robot_model import load_robot

    problem = load_problem(args.problem)
    if args.faces:
        problem = dataclasses.replace(problem, faces=tuple(f.strip() for f in args.faces.split(",")))
    if problem.robot is None:
        raise InputError(f"{problem.source_file}: robot", "missing: name the robot setup the problem is for")
    params = PickParameters(standoff_m=args.standoff, min_standoff_m=args.min_standoff, squeeze_m=args.squeeze,
                            lift_m=args.lift, retreat=args.retreat, hold_s=args.hold)
    if args.port is not None:
        from ..viz.server import check_port

        check_port(args.port)
    start = _start(args, load_robot(problem.robot))  # a bad start file fails before anything is built
    grasp_planner = GraspPlanner(problem.robot)
    picker = pick_planner(grasp_planner, PickOptions(reach=ReachOptions(engine=args.engine)))
    plan = picker.plan(problem, q_start=start, params=params)
    said = [f"problem {problem.name}: {problem.description}", plan.summary()]  # what a person reads
    if args.save:
        plan.save(args.save)
        said.append(f"wrote {args.save}")
    if args.html:
        from ..viz.animation import save_pick_html

        said.append(f"wrote {args.html} ({save_pick_html(plan, args.html) / 1e6:.1f} MB)")
    print(json.dumps(plan.to_dict(), indent=1) if args.json else "\n".join(said))
    if args.view:
        from ..viz.animation import view_pick

        view_pick(plan, port=args.port)
    return 0 if plan.success else 1
