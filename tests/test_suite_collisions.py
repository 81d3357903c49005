"""The built-in setups on the whole benchmark suite (a campaign: ``python -m pytest -m campaign
tests/test_suite_collisions.py``, about 10 minutes): successes within 1 % of the count before issue 11,
and no verified plan with an SRDF pair in collision for an independent pinocchio model of the URDF and
SRDF (:class:`custom_robots.IndependentSelfCollision`).

Before issue 11 (main at 41aec56, the planner alone, ``GraspPlanner(robot).plan`` on
``generate_suite(robot, 300 if robot == "baxter" else 200, 0)``): Baxter 92, Panda 93, UR5 103
verified; one of them (dual_ur5-0090) had the right forearm in the right palm.
"""

from __future__ import annotations

import pytest
from custom_robots import IndependentSelfCollision, grasp_campaign

from planner import GraspPlanner
from planner.benchmarks.suite import generate_suite
from planner.data import data_dir

BEFORE = {"baxter": 92, "dual_panda": 93, "dual_ur5": 103}


@pytest.mark.campaign
@pytest.mark.parametrize("robot", sorted(BEFORE))
def test_the_suite_is_grasped_as_often_and_collision_free(robot):
    problems = [p.problem for p in generate_suite(robot, 300 if robot == "baxter" else 200, 0)]
    verified, colliding = grasp_campaign(GraspPlanner(robot), IndependentSelfCollision(data_dir("robots") /
                                                                                       f"{robot}.toml"), problems)
    print(f"\n{robot}: {verified} of {len(problems)} verified, {len(colliding)} with an SRDF pair in collision")
    assert colliding == []
    assert verified >= 0.99 * BEFORE[robot]
