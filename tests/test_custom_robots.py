"""Robots nobody here tuned for, as a new user brings them (issue 11): PAL Talos's two arms and two Kinova arms.

The setup files ``tests/robots/talos.toml`` (with Talos's SRDF) and
``tests/robots/dual_kinova.toml`` (no SRDF: Kinova's disables nothing) are written from the
README. Random boxes in front of Talos must give plans with no SRDF pair in collision, as an
independent pinocchio ``computeCollisions`` on a model built from the URDF and SRDF sees it
(:class:`custom_robots.IndependentSelfCollision`, not the project's checker), and the share
of boxes grasped must not fall by more than a tenth against the planner before issue 11, on
the same boxes.

The counts before issue 11 were measured on main's code (commit 41aec56, before any change
of issue 11) with the same boxes and the Talos setup less its ``srdf`` line (that code did
not read it)::

    git worktree add /tmp/main 41aec56 && cd /tmp/main && grep -v '^srdf' tests/robots/talos.toml > /tmp/t.toml
    python -c "import sys; sys.path.insert(0, 'tests'); from custom_robots import boxes_in_front
    from planner import GraspPlanner; g = GraspPlanner('/tmp/t.toml')
    print(sum(g.plan(p).success for p in boxes_in_front('/tmp/t.toml', 60, 11, (0.38, 0, -0.1), (0.08, 0.1, 0.1))))"

(copying ``tests/custom_robots.py`` and ``tests/robots/`` there first): Talos 47 of 60
verified, 14 of the first 20, and two of the 47 (boxes 5 and 37) had the right forearm in
the pelvis (``base_link_0 / arm_right_5_link_0``); Kinova (``KINOVA_CENTRE``, default half
sizes) 59 of 60, 19 of the first 20, none in collision. After issue 11: Talos 46 of 60 (box
5 is refused by the verification, box 37 repaired), 13 of the first 20; Kinova 59 of 60;
none with an SRDF pair in collision. The default run plans the first 20 Talos boxes;
``python -m pytest -m campaign tests/test_custom_robots.py`` plans all 60 of each robot.
"""

from __future__ import annotations

import pytest
from custom_robots import DUAL_KINOVA, TALOS, IndependentSelfCollision, boxes_in_front, grasp_campaign

from planner import Box, GraspPlanner, GraspProblem, PlannerOptions, load_robot
from planner.candidates import CandidateOutcome
from planner.collision_pairs import AllowedReason, PairKind
from planner.data import data_dir
from planner.grasp_plan import PlanStatus
from planner.nlp import NLPOptions
from planner.transforms import make_transform

TALOS_CENTRE, TALOS_HALF = (0.38, 0.0, -0.1), (0.08, 0.1, 0.1)
KINOVA_CENTRE = (0.45, 0.0, 0.3)
BEFORE = {"talos": {20: 14, 60: 47}, "dual_kinova": {20: 19, 60: 59}}
"""Verified plans before issue 11 (see the module docstring), among the first N boxes."""


def talos_boxes(n: int) -> list[GraspProblem]:
    return boxes_in_front(TALOS, n, 11, TALOS_CENTRE, TALOS_HALF)


@pytest.fixture(scope="module")
def talos_planner():
    return GraspPlanner(str(TALOS))


@pytest.fixture(scope="module")
def talos_checker():
    return IndependentSelfCollision(TALOS)


def test_the_setup_files_read_as_a_user_wrote_them():
    talos = load_robot(TALOS)
    assert talos.setup.arms[0].srdf.file.name == "talos.srdf" and talos.nv == 14
    pairs = talos.collision_pairs
    assert [f.name for f in pairs.srdf_files] == ["talos.srdf"] and not pairs.rest_collisions
    assert ("arm_right_5_link_0", "base_link_0") in {(p.first, p.second) for p in pairs.of_kind(PairKind.BODY)}
    kinova = load_robot(DUAL_KINOVA)
    assert kinova.setup.arms[0].srdf is None and not kinova.collision_pairs.srdf_files
    allowed = {(p.first, p.second): p.reason for p in kinova.collision_pairs.allowed}
    assert allowed[("left_j2s6s200_link_1_0", "left_j2s6s200_link_base_0")] is AllowedReason.ADJACENT
    assert allowed[("left_j2s6s200_link_5_0", "left_palm")] is AllowedReason.ADJACENT


@pytest.mark.parametrize("setup", ["baxter", "dual_ur5", "dual_panda", str(TALOS), str(DUAL_KINOVA)])
def test_the_checked_pairs_are_those_of_pinocchios_own_srdf_reader(setup):
    """The robot's checked pairs equal the independent construction (pinocchio's addAllCollisionPairs and
    removeCollisionPairs on the unreduced URDF model, less the rigid pairs; the rule without an SRDF)."""
    file = data_dir("robots") / f"{setup}.toml" if "/" not in setup else setup
    checker = IndependentSelfCollision(file)
    independent = set()
    for c in checker.copies:
        independent |= {frozenset((c.name(p.first), c.name(p.second))) for p in c.geom.collisionPairs}
    if checker.cross_pairs:
        a, b = checker.copies
        independent |= {frozenset((a.name(i), b.name(j))) for i, j in checker.cross_pairs}
    ours = {frozenset((p.first, p.second)) for p in load_robot(setup).collision_pairs.checked}
    assert ours == independent and len(ours) > 90


def test_the_independent_checker_sees_the_forearm_in_the_pelvis(talos_checker):
    """Not vacuous: the posture the planner reached before issue 11 for Talos box 5 (without collision
    avoidance the NLP ends there too) has the right forearm in the pelvis, for the independent check."""
    problem = talos_boxes(6)[5]
    free = GraspPlanner(str(TALOS), PlannerOptions(nlp=NLPOptions(clearance=None))).plan(problem)
    assert "base_link_0 / arm_right_5_link_0" in talos_checker.collisions(free.joint_targets, problem.palm_radius)


def test_a_plan_whose_only_fault_is_a_self_collision_names_the_pair():
    problem = talos_boxes(6)[5]
    free = GraspPlanner(str(TALOS), PlannerOptions(nlp=NLPOptions(clearance=None))).plan(problem)
    assert not free.success and [c.name for c in free.verification.failures] == ["collision_body"]
    assert free.verification.self_collisions == ("collision_body",)
    detail = free.verification.check("collision_body").detail
    assert "arm_right_5_link_0 / base_link_0, distance -0.0" in detail and " m" in detail
    assert "collision_body (arm geometry intersecting the robot's fixed body: arm_right_5_link_0 / base_link_0" \
        in free.reason


def test_a_box_inside_the_fixed_body_is_refused_before_any_solve(talos_planner):
    pelvis = GraspProblem(box=Box((0.3, 0.3, 0.3), make_transform(None, (0.0, 0.0, -0.05))), mu=0.5,
                          palm_radius=0.05)
    plan = talos_planner.plan(pelvis)
    assert plan.status is PlanStatus.NO_CANDIDATE and plan.solver is None
    assert all(c.outcome is CandidateOutcome.SKIPPED for c in plan.candidates)
    assert "intersects the robot's fixed body" in plan.reason and "base_link_0" in plan.reason


def test_talos_boxes_are_grasped_collision_free(talos_planner, talos_checker):
    """The first 20 Talos boxes: no verified plan with an SRDF pair in collision, and at least 90 % of the
    verified plans before issue 11 (14; measured after: 13)."""
    verified, colliding = grasp_campaign(talos_planner, talos_checker, talos_boxes(20))
    assert colliding == []
    assert verified >= 0.9 * BEFORE["talos"][20]


@pytest.mark.campaign
@pytest.mark.parametrize("robot", ["talos", "dual_kinova"])
def test_sixty_boxes_each_campaign(robot):
    """All 60 boxes of each robot (python -m pytest -m campaign tests/test_custom_robots.py)."""
    setup = TALOS if robot == "talos" else DUAL_KINOVA
    problems = talos_boxes(60) if robot == "talos" else boxes_in_front(DUAL_KINOVA, 60, 11, KINOVA_CENTRE)
    verified, colliding = grasp_campaign(GraspPlanner(str(setup)), IndependentSelfCollision(setup), problems)
    print(f"\n{robot}: {verified} of {len(problems)} verified, {len(colliding)} with an SRDF pair in collision")
    assert colliding == []
    assert verified >= 0.9 * BEFORE[robot][60]
