"""``palmgrasp verify PLAN.json``: check a saved plan again, from its joint targets alone.

Reads a plan written by ``palmgrasp plan --json`` (or ``GraspPlan.to_dict``), rebuilds
its robot from where the plan says it came from (a built-in setup name or a setup file;
``--robot`` names another, e.g. the same setup on another machine or after it changed),
and re-runs the whole verification on the plan's joint targets: palm poses by pinocchio,
contact, alignment, the exact closure margin, the paper's algorithm, and every collision
check on the real meshes (:meth:`planner.grasp_plan.GraspPlan.verify`). Prints each check
and how the re-verified margin compares with the recorded one; ``--json`` prints the same
as JSON.

Exit status: 0 when every check passes, 1 when one fails (or the plan holds no posture),
2 for bad input (an unreadable or malformed plan, a robot that cannot be loaded, joint
targets that are not the robot's).
"""

from __future__ import annotations

import argparse
import json

HELP = "re-run the whole verification of a saved plan (palmgrasp plan --json) from its joint targets"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp verify``."""
    parser.add_argument("plan", metavar="PLAN", help="a plan file: the JSON of palmgrasp plan --json")
    parser.add_argument("--robot", metavar="NAME_OR_FILE",
                        help="verify on this robot setup instead of the one the plan records")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args: argparse.Namespace) -> int:
    """Load, re-verify, print; 0 if verified, 1 if not."""
    from ..grasp_plan import load_plan
    from ..robot_model import load_robot

    plan = load_plan(args.plan)
    robot = load_robot(plan.robot if args.robot is None else args.robot)
    if not plan.joint_targets:
        message = f"{args.plan}: the plan holds no posture to verify ({plan.status.headline}: {plan.reason})"
        print(json.dumps({"verified": False, "robot": robot.source, "reason": message}, indent=2) if args.json
              else message)
        return 1
    report = plan.verify(robot)
    mounts = {arm: (plan.palm_mounts[arm].parent_frame == palm.parent_frame
                    and bool(abs(plan.palm_mounts[arm].T_parent_palm - palm.T_parent_palm).max() <= 1e-12))
              for arm, palm in robot.palms.items() if arm in plan.palm_mounts}
    if args.json:
        print(json.dumps({"verified": report.passed, "robot": robot.source, "recorded_success": plan.success,
                          "recorded_margin": plan.margin, "margin": report.margin,
                          "palm_mounts_match": mounts, "verification": report.to_dict()}, indent=2))
        return 0 if report.passed else 1
    print(f"plan {args.plan}: robot {robot.source}, faces "
          + ", ".join(f"{arm} on {face}" for arm, face in plan.faces.items()))
    print(("VERIFIED" if report.passed else "NOT VERIFIED") + f" (recorded: {plan.status})")
    recorded = "none" if plan.margin is None else f"{plan.margin:.6f} m"
    print(f"  closure margin {report.margin:.6f} m (recorded {recorded})")
    for arm, same in mounts.items():
        if not same:
            print(f"  note: the {arm} palm mount differs from the plan's (the setup changed since)")
    for c in report.checks:
        value = c.value if isinstance(c.value, str) else f"{c.value:.3g}"
        tol = "" if c.tolerance is None else f" (tol {c.tolerance:g})"
        line = f"  {'ok  ' if c.passed else 'FAIL'} {c.name:20s} {value}{tol}"
        print(line if c.passed else f"{line}: {c.detail}")
    return 0 if report.passed else 1
