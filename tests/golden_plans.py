"""Stored plans of the built-in problems and the stored benchmark subset (``tests/data/golden_plans.json``).

A refactor must not change a plan: ``tests/test_golden_plans.py`` re-plans every stored
problem and compares the record below with the stored one, floats bit for bit (``float.hex``).
When a change is *meant* to change plans (a better search), regenerate the file with
``python tests/golden_plans.py`` and say in the commit which plans changed and why.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

GOLDEN = Path(__file__).with_name("data") / "golden_plans.json"


def problem_files() -> list[Path]:
    """Every built-in problem file and every file of the stored benchmark subset, sorted."""
    from planner.data import data_dir

    root = data_dir("problems")
    return sorted(root.glob("*.toml")) + sorted((root / "bench").glob("*.toml"))


def record(plan) -> dict:
    """What must not change: verdict, faces, joint vectors and margins (hex floats), candidates."""
    d = plan.to_dict()

    def hexed(v):
        return None if v is None else float(v).hex()

    return {
        "success": d["success"],
        "reason": d["reason"],
        "faces": d["faces"],
        "margin": hexed(d["margin"]),
        "required_friction": hexed(d["required_friction"]),
        "q": {arm: [float(v).hex() for v in q] for arm, q in d["q"].items()},
        "candidates": [[c["faces"], str(c["outcome"]), hexed(c["margin"])] for c in d["candidates"]],
    }


_PLANNERS: dict = {}


def plan_file(path: Path):
    """Plan the problem in ``path`` with the planner's defaults but no time budget (one planner per
    robot): a budget that runs out on a loaded machine must not change a stored plan."""
    from planner import GraspPlanner, PlannerOptions, load_problem

    problem = load_problem(path)
    if problem.robot not in _PLANNERS:
        _PLANNERS[problem.robot] = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))
    return _PLANNERS[problem.robot].plan(problem)


def main() -> int:
    out = {f"{path.parent.name}/{path.stem}": record(plan_file(path)) for path in problem_files()}
    GOLDEN.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN} ({len(out)} plans)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
