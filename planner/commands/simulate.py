"""``palmgrasp simulate``: the physics check of a plan in MuJoCo (the ``sim`` extra).

``PLAN_OR_PROBLEM`` is a built-in problem name or a problem file (planned first), or a
saved plan (the JSON of ``palmgrasp plan --json``: its problem and palm poses are used
as they are). The scene, the squeeze and the phases are those of
:func:`planner.sim.simulate_plan`.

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
                        help=f"a built-in problem, a problem file, or a saved plan (.json of 'palmgrasp plan --json'); "
                             f"default {DEFAULT_PROBLEM}")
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


def _saved_plan(path: Path) -> SavedGrasp:
    from ..fields import Fields, read_document
    from ..problem import GraspProblem

    data = read_document(path, what="saved plan")
    doc = Fields(dict(data), str(path))
    problem = GraspProblem.from_dict(doc.raw("problem"), where=f"{path}: problem", source_file=path)
    poses = {arm: np.asarray(doc.table("palm_poses").matrix(arm, 4, 4)) for arm in doc.raw("palm_poses")}
    return SavedGrasp(problem=problem, palm_poses=poses, arm_joints={arm: [] for arm in doc.raw("arm_joints")},
                      reason=doc.string("reason", "", allow_empty=True), success=bool(doc.raw("success", False)))


def _is_saved_plan(target: str) -> bool:
    path = Path(target)
    if path.suffix != ".json" or not path.is_file():
        return False
    try:
        return "palm_poses" in json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, OSError):
        return False  # the problem reader reports it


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

    if _is_saved_plan(args.target):
        plan = _saved_plan(Path(args.target))
        if mass is not None:
            plan = dataclasses.replace(plan, problem=dataclasses.replace(plan.problem, mass_kg=mass))
        where = f"saved plan {args.target}"
    else:
        from ..plan import GraspPlanner
        from ..problem import load_problem

        problem = load_problem(args.target)
        if mass is not None:
            problem = dataclasses.replace(problem, mass_kg=mass)
        if problem.robot is None:
            raise InputError(f"{problem.source_file}: robot", "missing: name the robot setup the problem is for")
        plan = GraspPlanner(problem.robot).plan(problem)
        where = f"problem {problem.name}, planned: {'verified' if plan.success else 'NOT VERIFIED'}"
    result = simulate_plan(plan, disturbance_fraction=fraction, squeeze_scale=scale,
                           options=SimulationOptions(timestep_s=dt, hold_s=hold))
    if args.json:
        print(json.dumps({"target": args.target, "plan_success": plan.success, **result.to_dict()}, indent=2))
    else:
        print(f"palmgrasp simulate: {where}" + ("" if plan.success else f" ({plan.reason})"))
        print(result.summary())
    return 0 if result.held else 1
