"""The default plan reaches the better grasps known on the benchmark suite (issue 12)."""

from __future__ import annotations

import pytest
from custom_robots import IndependentSelfCollision

from planner import GraspPlanner, PlannerOptions
from planner.benchmarks.held_back import KNOWN_BETTER
from planner.data import data_dir

_PLANNERS: dict[str, GraspPlanner] = {}
_CHECKERS: dict[str, IndependentSelfCollision] = {}


@pytest.mark.parametrize("known", KNOWN_BETTER, ids=lambda k: f"{k.problem_id}-seed{k.seed}")
def test_default_plan_reaches_the_known_better_grasp(known):
    problem = known.problem().problem
    if problem.robot not in _PLANNERS:  # no budget: the outcome must not hang on the machine's load
        _PLANNERS[problem.robot] = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))
    plan = _PLANNERS[problem.robot].plan(problem)
    assert plan.success, plan.reason
    assert plan.margin >= 0.99 * known.margin_m, (plan.faces, plan.margin, known)
    assert known.earlier_margin_m < 0.99 * known.margin_m  # the earlier plan missed issue 12's 99 % target
    # Collision-free by a re-check from the URDF and SRDF alone (these grasps need the clearance rows,
    # elastic ones included: the plan may bring an arm close to the box).
    if problem.robot not in _CHECKERS:
        _CHECKERS[problem.robot] = IndependentSelfCollision(data_dir("robots") / f"{problem.robot}.toml")
    checker = _CHECKERS[problem.robot]
    assert checker.collisions(plan.joint_targets, plan.problem.palm_radius) == []
    distance, name = checker.box_distance(plan.joint_targets, plan.problem.box)
    assert distance > 0.0, (name, distance)
