"""The default plan reaches the better grasps known on the benchmark suite (issue 12)."""

from __future__ import annotations

import pytest

from planner import GraspPlanner, PlannerOptions
from planner.benchmarks.held_back import KNOWN_BETTER

_PLANNERS: dict[str, GraspPlanner] = {}


@pytest.mark.parametrize("known", KNOWN_BETTER, ids=lambda k: f"{k.problem_id}-seed{k.seed}")
def test_default_plan_reaches_the_known_better_grasp(known):
    problem = known.problem().problem
    if problem.robot not in _PLANNERS:  # no budget: the outcome must not hang on the machine's load
        _PLANNERS[problem.robot] = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))
    plan = _PLANNERS[problem.robot].plan(problem)
    assert plan.success, plan.reason
    assert plan.margin >= 0.99 * known.margin_m, (plan.faces, plan.margin, known)
    assert plan.margin > known.earlier_margin_m + 0.005
