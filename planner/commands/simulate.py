"""``palmgrasp simulate``: the physics check of a plan in MuJoCo (the ``sim`` extra).

``PLAN_OR_PROBLEM`` is a built-in problem name or a problem file (planned first), or a
saved plan (the JSON of ``palmgrasp plan --json``: its problem and palm poses are used
as they are). The scene, the squeeze and the phases are those of
:func:`planner.sim.simulate_plan`.

It may also be a saved pick (``palmgrasp pick --save``, recognised by its ``format`` key):
its grasp is simulated, then its lift (:func:`planner.sim.simulate_pick`: the palms moved
along the lift stage, phase ``lift``). ``--pick`` plans the pick of a problem (or of a saved
plan's problem, for its robot) first and simulates it so. A pick that failed is an error.

Exit status: 0 when the object held, 1 when it slipped, 2 for bad input (or without MuJoCo:
one line naming the extra).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HELP = "simulate a plan's grasp in MuJoCo: squeeze, gravity, disturbances; held or slipped (needs the 'sim' extra)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp simulate``."""
    from ..problem import DEFAULT_PROBLEM

    parser.add_argument("target", nargs="?", default=DEFAULT_PROBLEM, metavar="PLAN_OR_PROBLEM",
                        help=f"a built-in problem, a problem file, a saved plan (.json of 'palmgrasp plan --json') or "
                             f"a saved pick (.json of 'palmgrasp pick --save': its lift is simulated too); "
                             f"default {DEFAULT_PROBLEM}")
    parser.add_argument("--pick", action="store_true",
                        help="plan the pick (reach, approach, squeeze, lift, hold) first and simulate its lift too")
    parser.add_argument("--mass", metavar="KG", help="the object's mass [kg] (default: the problem's mass_kg)")
    parser.add_argument("--disturbances", metavar="FRACTION", default="0.2",
                        help="size of the 12 disturbance wrenches as a fraction of the weight (0: the load alone; "
                             "default 0.2)")
    parser.add_argument("--squeeze-scale", metavar="S", default="1.0",
                        help="multiply the computed squeeze (e.g. 0.5; default 1)")
    parser.add_argument("--dt", metavar="SECONDS", default="0.0005", help="MuJoCo time step (default 0.0005)")
    parser.add_argument("--hold", metavar="SECONDS", default="0.5", help="time under the load (default 0.5)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


@dataclass(frozen=True)
class SavedGrasp:
    """What the simulation reads of a saved plan: its problem, its palm poses, its arm order, its verdict."""

    problem: object
    palm_poses: dict[str, np.ndarray]
    arm_joints: dict[str, list[str]]
    reason: str
    success: bool
    robot: str = ""


def _saved_plan(path: Path) -> SavedGrasp:
    from ..fields import Fields, read_document
    from ..problem import GraspProblem

    data = read_document(path, what="saved plan")
    doc = Fields(dict(data), str(path))
    problem = GraspProblem.from_dict(doc.raw("problem"), where=f"{path}: problem", source_file=path)
    poses = {arm: np.asarray(doc.table("palm_poses").matrix(arm, 4, 4)) for arm in doc.raw("palm_poses")}
    return SavedGrasp(problem=problem, palm_poses=poses, arm_joints={arm: [] for arm in doc.raw("arm_joints")},
                      reason=doc.string("reason", "", allow_empty=True), success=bool(doc.raw("success", False)),
                      robot=doc.string("robot", "", allow_empty=True))


def _saved_kind(target: str) -> str | None:
    """``"pick"`` for a saved pick (its format key), ``"plan"`` for a saved plan, None for anything else."""
    from ..pick.pick_plan import FORMAT

    path = Path(target)
    if path.suffix != ".json" or not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, OSError):
        return None  # the problem reader reports it
    if not isinstance(data, dict):
        return None
    if data.get("format") == FORMAT:
        return "pick"
    return "plan" if "palm_poses" in data else None


def _with_mass(problem, mass: float | None):
    return problem if mass is None else dataclasses.replace(problem, mass_kg=mass)


def run(args: argparse.Namespace) -> int:
    """Plan (or read the plan), simulate, print; 0 when the object held, 1 when it slipped."""
    from ..exceptions import InputError
    from ..validation import parse_number

    mass = None if args.mass is None else parse_number(args.mass, "mass", positive=True, unit="kg")
    fraction = parse_number(args.disturbances, "disturbances", nonnegative=True)
    scale = parse_number(args.squeeze_scale, "squeeze_scale", positive=True)
    dt = parse_number(args.dt, "dt", within=(1e-5, 5e-3), unit="s")
    hold = parse_number(args.hold, "hold", nonnegative=True, unit="s")
    from ..sim import SimulationOptions, simulate_plan  # raises the one-line MissingExtraError without mujoco

    options = SimulationOptions(timestep_s=dt, hold_s=hold)
    kind = _saved_kind(args.target)
    if kind == "pick":
        from ..pick.pick_plan import load_pick

        return _simulate_pick(args, load_pick(args.target), f"saved pick {args.target}", mass, fraction, scale,
                              options)
    from ..plan import GraspPlanner

    if kind == "plan":
        plan = _saved_plan(Path(args.target))
        plan = dataclasses.replace(plan, problem=_with_mass(plan.problem, mass))
        robot = plan.robot or plan.problem.robot
        where = f"saved plan {args.target}"
    else:
        from ..problem import load_problem

        problem = _with_mass(load_problem(args.target), mass)
        if problem.robot is None:
            raise InputError(f"{problem.source_file}: robot", "missing: name the robot setup the problem is for")
        robot = problem.robot
    if args.pick:
        if not robot:
            raise InputError(f"{args.target}: robot", "missing: the pick needs the robot the plan is for")
        problem = plan.problem if kind == "plan" else problem
        pick = GraspPlanner(robot).plan_pick(problem)
        where = f"{'saved plan ' + args.target if kind == 'plan' else 'problem ' + problem.name}, pick planned"
        return _simulate_pick(args, pick, where, mass, fraction, scale, options)
    if kind != "plan":
        plan = GraspPlanner(robot).plan(problem)
        where = f"problem {problem.name}, planned: {'verified' if plan.success else 'NOT VERIFIED'}"
    result = simulate_plan(plan, disturbance_fraction=fraction, squeeze_scale=scale, options=options)
    if args.json:
        print(json.dumps({"target": args.target, "plan_success": plan.success, **result.to_dict()}, indent=2))
    else:
        print(f"palmgrasp simulate: {where}" + ("" if plan.success else f" ({plan.reason})"))
        print(result.summary())
    return 0 if result.held else 1


def _simulate_pick(args: argparse.Namespace, pick, where: str, mass: float | None, fraction: float, scale: float,
                   options) -> int:
    """Simulate ``pick`` with its lift and print; a failed pick raises the one-line InputError."""
    from ..sim import simulate_pick

    result = simulate_pick(pick, mass_kg=mass, disturbance_fraction=fraction, squeeze_scale=scale, options=options)
    lift = pick.parameters.lift_m
    if args.json:
        print(json.dumps({"target": args.target, "pick_success": pick.success, "lift_m": lift, **result.to_dict()},
                         indent=2))
    else:
        print(f"palmgrasp simulate: {where}: verified, then the lift ({100 * lift:.1f} cm)")
        print(result.summary())
    return 0 if result.held else 1
