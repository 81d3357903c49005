"""The Drake baseline of the benchmark runs, finds the grasps the planner finds, and passes the audit."""

from __future__ import annotations

import pytest

from planner import GraspPlanner, PlannerOptions, load_problem
from planner.benchmarks.audit import Auditor, joint_targets_of
from planner.benchmarks.drake_baseline import DrakeBaseline, drake_available

pytestmark = pytest.mark.skipif(not drake_available(), reason="pydrake is not installed (the bench/test extras)")


@pytest.mark.parametrize("name", ["baxter_carton", "dual_ur5_box", "dual_panda_box"])
def test_drake_baseline_verifies_and_is_audited(name):
    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))
    drake = DrakeBaseline(planner.robot, planner.collisions)
    result = drake.solve(problem, seed=0)
    assert result.success, [c.name for c in result.verification.failures]
    assert result.attempts >= 1 and result.time_s > 0.0
    # the same verification as the planner's, and the independent audit agrees
    audit = Auditor(planner.robot.setup).audit(joint_targets_of(planner.robot, result.theta), result.faces, problem,
                                               result.margin)
    assert audit.passed, audit.failures
    plan = planner.plan(problem)
    assert result.margin <= plan.margin + 1e-6  # the planner's search is at least as good here
    if name == "baxter_carton":  # the palms align on +-y: the objective is exact, both reach the bound
        assert result.margin == pytest.approx(plan.margin_bound, abs=1e-3)


def test_drake_baseline_refuses_what_the_candidates_prove_hopeless():
    problem = load_problem("baxter_too_narrow")
    planner = GraspPlanner(problem.robot)
    result = DrakeBaseline(planner.robot, planner.collisions).solve(problem)
    assert not result.success and result.attempts == 0 and result.theta is None
