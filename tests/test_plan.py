"""Tests of planner.plan: verified plans on the built-in problems, failures, bad input.

The planner's claims are re-checked independently: the palm poses are recomputed from
the returned joint targets alone, with pinocchio models built here straight from the
URDF files (not through planner.robot_model), the setup's base placements and the
plan's palm mounts; then the exact closure margin is recomputed from them.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import weakref

import numpy as np
import pinocchio as pin
import pytest

from planner import (
    Box,
    GraspProblem,
    InputError,
    Obstacles,
    PlanStatus,
    RobotError,
    SolverError,
    VerificationError,
    available_problems,
    closure_margin,
    load_problem,
    plan_grasp,
)
from planner.benchmarks.planning import random_boxes
from planner.candidates import CandidateOutcome, face_pair_bound, reach_sphere
from planner.grasp_plan import GraspPlan
from planner.plan import _PLANNERS, ALIGNED_STATUS, CACHED_PLANNERS, OBSTACLE_LAYOUTS, GraspPlanner, PlannerOptions
from planner.robot_model import load_robot
from planner.transforms import make_transform, rot_z

PROBLEMS = available_problems()
FEASIBLE = [n for n in PROBLEMS if load_problem(n).expect.get("success")]
INFEASIBLE = [n for n in PROBLEMS if load_problem(n).expect.get("success") is False]
UNTIMED = PlannerOptions(time_budget_s=None)


@pytest.fixture(scope="module")
def plans():
    """One plan per built-in problem (planning is deterministic, so computed once), one planner per robot;
    without a time budget, so that the outcome cannot depend on the machine's speed or load."""
    out, planners = {}, {}
    for name in PROBLEMS:
        problem = load_problem(name)
        if problem.robot not in planners:
            planners[problem.robot] = GraspPlanner(problem.robot, UNTIMED)
        plan = planners[problem.robot].plan(problem)
        out[name] = (plan.problem, plan)  # the problem as planned: its palm radius resolved (one palm)
    return out


def independent_palm_poses(robot_name: str, joint_targets: dict[str, float], palm_mounts) -> dict[str, np.ndarray]:
    """Palm poses from the URDFs, the setup's base placements and the plan's outputs only."""
    setup = load_robot(robot_name).setup
    poses = {}
    for arm in setup.arms:
        model = pin.buildModelFromUrdf(str(arm.urdf.file))
        data = model.createData()
        q = pin.neutral(model)
        for jid in range(1, model.njoints):
            name = arm.prefix + model.names[jid]
            if name in joint_targets:
                joint = model.joints[jid]
                assert joint.nq == 1, "the built-in setups' arm joints are 1-DOF revolute"
                q[joint.idx_q] = joint_targets[name]
        pin.framesForwardKinematics(model, data, q)
        mount = palm_mounts[arm.name]
        parent = mount.parent_frame[len(arm.prefix):]
        T = arm.T_world_base @ data.oMf[model.getFrameId(parent)].homogeneous @ mount.T_parent_palm
        poses[arm.name] = T
    return poses


@pytest.mark.parametrize("name", FEASIBLE)
def test_feasible_problem_gives_a_verified_grasp(plans, name):
    problem, plan = plans[name]
    assert plan.success, plan.reason
    assert plan.reason == ""
    assert plan.verification is not None and plan.verification.passed
    assert plan.solver is not None and plan.solver.converged
    # Independent re-check from joint targets + mounts + URDF: poses to 1e-9 m, positive margin.
    poses = independent_palm_poses(plan.robot, plan.joint_targets, plan.palm_mounts)
    for arm, T in poses.items():
        np.testing.assert_allclose(T, plan.palm_poses[arm], atol=1e-9, rtol=0)
    first, second = poses
    margin = closure_margin(poses[first], poses[second], problem.palm_radius, problem.mu)
    assert margin > 0
    assert margin == pytest.approx(plan.margin, abs=1e-9)
    # Aligned palms are reachable on these problems: the margin is the face pair's bound (within 1 %).
    assert plan.margin >= 0.99 * plan.margin_bound
    width = problem.box.face(plan.faces[first]).width
    assert plan.margin_bound == pytest.approx(face_pair_bound(width, problem.mu, problem.palm_radius))
    # The palms are on opposite faces and the required friction is below the problem's.
    assert plan.faces[first][1] == plan.faces[second][1] and plan.faces[first][0] != plan.faces[second][0]
    assert plan.required_friction < problem.mu


@pytest.mark.parametrize("name", INFEASIBLE)
def test_infeasible_problem_fails_with_its_cause(plans, name):
    problem, plan = plans[name]
    assert not plan.success
    assert problem.expect["reason_contains"] in plan.reason
    with pytest.raises((SolverError, VerificationError)):
        plan.raise_for_failure()


def test_too_narrow_box_is_refused_before_any_solve(plans):
    _, plan = plans["baxter_too_narrow"]
    assert plan.solver is None and plan.verification is None and plan.q == {} and plan.margin is None
    assert all(c.outcome is CandidateOutcome.SKIPPED for c in plan.candidates) and len(plan.candidates) == 6
    assert plan.status is PlanStatus.NO_CANDIDATE
    assert "2a/mu = 0.24 m" in plan.reason
    with pytest.raises(SolverError, match="too narrow"):
        plan.raise_for_failure()


def test_far_box_is_refused_by_the_reach_spheres(plans):
    _, plan = plans["baxter_out_of_reach"]
    assert plan.solver is None and all(c.outcome == "skipped" for c in plan.candidates)
    assert "out of reach: face" in plan.reason and "1.276 m" in plan.reason


@pytest.mark.parametrize("name", ["baxter", "dual_ur5", "dual_panda"])
def test_reach_sphere_contains_every_palm_position(name):
    robot = load_robot(name)
    rng = np.random.default_rng(3)
    lower, upper = np.maximum(robot.lower, -2 * np.pi), np.minimum(robot.upper, 2 * np.pi)
    thetas = rng.uniform(lower, upper, size=(2000, robot.nv))
    for arm in robot.arms:
        centre, radius = reach_sphere(robot, arm)
        farthest = max(np.linalg.norm(robot.palm_poses(t)[arm][:3, 3] - centre) for t in thetas)
        assert farthest <= radius
        assert farthest >= 0.7 * radius  # not vacuous: the bound is within 30 % of what the arm reaches


def test_out_of_reach_says_why_each_pair_failed(plans):
    """1.1 m away: the face IK ends 0.35 m from the faces from every starting posture, so the
    screen refuses each pair without an NLP solve and says so."""
    _, plan = plans["baxter_just_out_of_reach"]
    solved = [c for c in plan.candidates if c.outcome is not CandidateOutcome.SKIPPED]
    assert solved and all(c.outcome is CandidateOutcome.FAILED and "screened out" in c.reason for c in solved)
    assert plan.status is PlanStatus.NOT_VERIFIED and plan.solver is None and plan.faces == {}



def test_a_candidate_off_its_faces_is_solved_from_where_the_face_ik_came_nearest():
    """Held-back dual_ur5-0013 (suite seed 1) on +y/-y: the face IK from the rest posture (the first start) ends
    about 3 cm from the faces and the one from the first random start within 1 mm, neither on them. The capped
    solve starts from the nearer posture, and its optimum verifies at the pair's bound (Drake's 0.1166 m; from the
    rest posture's IK, the plan before, the solve ended in IPOPT's infeasibility and the plan kept +x/-x, 0.1116 m).
    The seed is named for the start it came from; the palms' poses are re-checked with pinocchio alone."""
    from planner.benchmarks.suite import generate_suite
    from planner.seeds import face_ik

    problem = next(b.problem for b in generate_suite("dual_ur5", 14, 1) if b.problem.name == "dual_ur5-0013")
    forced = dataclasses.replace(problem, faces=("+y", "-y"))
    planner = GraspPlanner("dual_ur5", UNTIMED)
    robot = planner.robot
    pair = tuple(forced.for_robot(robot).box.face(f) for f in ("+y", "-y"))
    from_rest = face_ik(robot, pair, robot.rest, forced.inset_m)
    from_first = face_ik(robot, pair, planner.ik_starts[0], forced.inset_m)
    assert not from_rest.converged and not from_first.converged
    assert from_rest.position_error_m > 0.02 > 0.001 > from_first.position_error_m
    plan = planner.plan(forced)
    assert plan.success and plan.solver.seed == "ik_1", plan.reason
    assert plan.margin == pytest.approx(plan.margin_bound, abs=1e-6) and plan.margin > 0.1165
    default = planner.plan(problem)
    assert default.success and dict(default.faces) == {"left": "+y", "right": "-y"}
    assert default.margin == pytest.approx(plan.margin, abs=1e-9)
    poses = independent_palm_poses("dual_ur5", default.joint_targets, default.palm_mounts)
    for arm, T in poses.items():
        np.testing.assert_allclose(T, default.palm_poses[arm], atol=1e-9, rtol=0)
    first, second = poses
    assert closure_margin(poses[first], poses[second], problem.palm_radius, problem.mu) == pytest.approx(
        default.margin, abs=1e-9)


def test_a_first_face_ik_far_from_the_faces_screens_its_pair_alone():
    """Suite problem baxter-0006 (a box beyond reach): the face IK from the rest posture ends more than
    ``screen_first_m`` from the faces for some pairs, which are screened out on that run alone; with the
    rule off they get every starting posture, and no verdict changes. From a user's start the rule does
    not apply (the evidence behind it is from the rest posture)."""
    from planner.benchmarks.suite import generate_suite

    problem = next(b.problem for b in generate_suite("baxter", 7, 0) if b.problem.name == "baxter-0006")
    alone = GraspPlanner("baxter", UNTIMED).plan(problem)
    every = GraspPlanner("baxter", dataclasses.replace(UNTIMED, screen_first_m=None)).plan(problem)
    first = [c for c in alone.candidates if "from its first starting posture" in c.reason]
    assert first and all(float(c.reason.split("ended ")[1].split(" m")[0]) > 0.25 for c in first)
    # the warm rule's memo keeps only pairs screened from every start (its evidence)
    assert not set(alone.search.screened) & {tuple(c.faces.values()) for c in first}
    assert set(every.search.screened) >= {tuple(c.faces.values()) for c in first}
    assert not alone.success and not every.success
    assert all("from 5 starting postures" in c.reason for c in every.candidates if c.outcome is CandidateOutcome.FAILED)
    by_faces = {tuple(c.faces.values()): c for c in every.candidates}
    for c in first:  # every start ended beyond the screen distance too
        assert float(by_faces[tuple(c.faces.values())].reason.split("ended ")[1].split(" m")[0]) > 0.1
    planner = GraspPlanner("baxter", UNTIMED)
    user = planner.plan(problem, q_start=planner.robot.split(planner.robot.rest))
    assert not any("from its first starting posture" in c.reason for c in user.candidates)

def test_no_rest_posture_solve_where_the_face_ik_stayed_far_from_the_faces():
    """Suite problem baxter-0034: on +y/-y and -z/+z the face IK came no nearer than 0.089 and 0.097 m to the
    faces from any starting posture, beyond ``rest_distance_m`` (0.075 m): neither gets the capped NLP from the
    rest posture (the one from where the face IK came nearest still runs, within ``screen_distance_m``: a seed
    named for its starting posture, ``ik`` or ``ik_<k>``), and the plan is the one with the rule off (+z/-z), with
    two solves fewer."""
    import planner.plan as plan_module
    from planner.benchmarks.suite import generate_suite

    problem = next(b.problem for b in generate_suite("baxter", 35, 0) if b.problem.name == "baxter-0034")
    seeds = []
    solve = plan_module._Run._solve

    def plans(options):
        def spy(run, candidate, name, *args, **kwargs):
            seeds.append((options.rest_distance_m, tuple(candidate.faces.values()), name))
            return solve(run, candidate, name, *args, **kwargs)

        plan_module._Run._solve = spy
        try:
            return GraspPlanner("baxter", options).plan(problem)
        finally:
            plan_module._Run._solve = solve

    ruled, every = plans(UNTIMED), plans(dataclasses.replace(UNTIMED, rest_distance_m=None))
    far = {("+y", "-y"), ("-z", "+z")}

    def kind(name: str) -> str:  # the face IK's posture (from whichever start) or the rest posture
        return "rest" if name == "rest" else "face_ik" if name == "ik" or name.startswith("ik_") else name

    assert {(faces, kind(name)) for m, faces, name in seeds if m is None and faces in far} == {
        (faces, name) for faces in far for name in ("face_ik", "rest")}
    assert {(faces, kind(name)) for m, faces, name in seeds if m is not None and faces in far} == {
        (faces, "face_ik") for faces in far}
    assert ruled.success and every.success and ruled.faces == every.faces
    assert ruled.margin == pytest.approx(every.margin, abs=1e-9)
    assert ruled.solver.total_solves == every.solver.total_solves - 2


def test_a_failed_solve_is_returned_and_not_labelled_a_grasp():
    """The edge-of-reach carton with the crossed assignment: IPOPT runs and fails; what it reached
    is returned with IPOPT's status in the reason, not labelled a grasp."""
    problem = dataclasses.replace(load_problem("baxter_edge_of_reach"), faces=("-y", "+y"))
    plan = GraspPlanner("baxter", UNTIMED).plan(problem)
    assert not plan.success and plan.status is PlanStatus.NOT_VERIFIED
    if plan.solver is not None:
        assert plan.verification is not None and not plan.verification.passed
        assert "NOT a grasp" in plan.summary()
        assert plan.solver.status in plan.reason or "verification" in plan.reason


def test_a_capped_solve_stopped_short_of_convergence_is_continued():
    """Suite problem dual_panda-0089, with the solves run to IPOPT's end (``NLPOptions(pair_bound_stop=False)``, the
    default before the stop at the pair's bound): every solve of its best pair starts off the faces and stops at the
    30-iteration cap; one stops on an iterate that passes every check but convergence (from where the face IK
    stopped). One more capped solve from there (the seed's name with a ``+``) converges; the plan verifies at the
    pair's bound (it was lost to the cap), and the independent audit agrees. With the stop (the default) the face
    IK's solve reaches the bound within its cap, the same grasp (a one-off scan of suite seeds 0-3 found no default
    plan that needs the continued solve)."""
    from planner.benchmarks.audit import Auditor
    from planner.benchmarks.suite import generate_suite
    from planner.nlp import PAIR_BOUND_STATUS, NLPOptions

    problem = next(b.problem for b in generate_suite("dual_panda", 90, 0) if b.problem.name.endswith("0089"))
    to_the_end = NLPOptions(pair_bound_stop=False)
    planner = GraspPlanner("dual_panda", PlannerOptions(nlp=to_the_end))
    plan = planner.plan(problem)
    assert plan.success, plan.reason
    assert plan.solver.seed in ("ik+", "rest+") and plan.solver.converged
    assert plan.margin == pytest.approx(plan.margin_bound, abs=1e-6)
    without = GraspPlanner("dual_panda", PlannerOptions(nlp=to_the_end, screen_iterations=1000)).plan(problem)
    assert without.success and without.margin == pytest.approx(plan.margin, abs=1e-6)  # uncapped: the same grasp
    audit = Auditor(planner.robot.setup).audit(plan.joint_targets, plan.faces, problem, plan.margin)
    assert audit.passed, audit
    default = GraspPlanner("dual_panda").plan(problem)
    assert default.solver.status == PAIR_BOUND_STATUS and default.solver.seed == "ik"
    assert dict(default.faces) == dict(plan.faces) and default.margin == pytest.approx(plan.margin, abs=1e-6)


def test_stop_rule_and_candidate_order(plans):
    problem, _ = plans["baxter_carton"]
    plan = GraspPlanner("baxter").plan(dataclasses.replace(problem, mass_kg=None))  # a mass also solves ties
    bounds = [c.bound_m for c in plan.candidates if c.outcome != "skipped"]
    assert bounds == sorted(bounds, reverse=True)
    assert plan.candidates[0].outcome is CandidateOutcome.VERIFIED and plan.status is PlanStatus.VERIFIED
    assert all(c.outcome is CandidateOutcome.NOT_NEEDED for c in plan.candidates[1:])
    # the face IK put the palms coaxially on the faces: the bound, verified without an NLP solve
    assert plan.solver.total_solves == 0 and plan.solver.status == ALIGNED_STATUS
    assert plan.margin == pytest.approx(plan.margin_bound, abs=1e-9)


def test_plan_is_deterministic_and_json(plans):
    problem, plan = plans["baxter_rotated"]
    problem = dataclasses.replace(problem, mass_kg=None)  # plan_grasp takes no mass
    plan = GraspPlanner(problem.robot).plan(problem)
    again = plan_grasp(problem.box, problem.robot, problem.mu, problem.palm_radius)
    assert again.joint_targets == plan.joint_targets  # bitwise, and the same through either entry point
    text = json.dumps(plan.to_dict(), allow_nan=False)
    data = json.loads(text)
    assert data["success"] is True and set(data["q"]) == {"left", "right"} and data["status"] == "verified"
    assert GraspProblem.from_dict(data["problem"], source_file=problem.source_file) == problem
    assert len(data["joint_targets"]) == 14
    assert data["palm_mounts"]["left"]["parent_frame"] == "left_hand_link"
    assert json.dumps(plans["baxter_too_narrow"][1].to_dict(), allow_nan=False)


def test_nlp_is_built_once_and_reused_across_boxes():
    planner = GraspPlanner("baxter")
    nlp = planner.nlp(Obstacles())
    for box, mu, a in [(Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1))), 0.5, 0.06),
                       (Box((0.28, 0.38, 0.3), make_transform(rot_z(0.2), (0.72, 0.02, 0.12))), 0.7, 0.05)]:
        assert planner.plan(GraspProblem(box=box, mu=mu, palm_radius=a)).success
        assert planner.nlp(Obstacles()) is nlp


def test_obstacle_layouts_share_an_nlp_and_are_bounded():
    planner = GraspPlanner("baxter")
    block = Box((0.1, 0.1, 0.1), make_transform(None, (0.4, 0.6, 0.3)))
    table = planner.nlp(Obstacles(table_height_m=0.0))
    assert planner.nlp(Obstacles(table_height_m=-0.3)) is table  # the height is a parameter
    assert planner.nlp(Obstacles(boxes=(block,))) is not table
    assert planner.nlp(Obstacles(boxes=(block,) * 3)) is planner.nlp(Obstacles(boxes=(block,) * 4))  # 4 slots
    first = weakref.ref(planner.nlp(Obstacles(boxes=(block,) * 2)))
    for n in (0, 1, 4, 8):  # with the ones above, 9 layouts: one more than are kept
        for table_height in (None, 0.0):
            planner.nlp(Obstacles(table_height_m=table_height, boxes=(block,) * n))
    assert len(planner._nlps) == OBSTACLE_LAYOUTS
    assert first() is None  # evicted and freed at once (no reference cycle waits for the garbage collector)


def test_plan_grasp_keeps_a_bounded_cache_of_planners():
    box = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
    first = plan_grasp(box, "baxter")
    robot = load_robot("baxter")
    assert any(planner.robot is robot for planner in _PLANNERS.values())
    for k in range(CACHED_PLANNERS + 1):
        plan_grasp(box, robot, options=PlannerOptions(ik_iterations=10 + k))
    assert len(_PLANNERS) == CACHED_PLANNERS
    assert plan_grasp(box, "baxter").joint_targets == first.joint_targets  # rebuilt: the same plan


def test_a_problem_for_another_robot_is_refused():
    problem = load_problem("dual_ur5_box")
    with pytest.raises(InputError, match=r"^robot: the problem is meant for robot 'dual_ur5'"):
        GraspPlanner("baxter").plan(problem)
    with pytest.raises(InputError, match=r"^problem: expected a planner\.GraspProblem"):
        GraspPlanner("baxter").plan(problem.box)  # type: ignore[arg-type]


def test_forced_faces_and_start_posture():
    robot = load_robot("baxter")
    box = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
    plan = plan_grasp(box, robot, faces={"left": "+y", "right": "-y"}, q_start=robot.split(robot.rest))
    assert plan.success and plan.faces == {"left": "+y", "right": "-y"}
    assert len(plan.candidates) == 1 and plan.solver.seed in ("start", "ik", "rest")
    crossed = plan_grasp(box, robot, faces=("-y", "+y"))  # arms crossed through the box: no grasp
    assert not crossed.success and crossed.faces in ({}, {"left": "-y", "right": "+y"})
    assert [c.faces for c in crossed.candidates] == [{"left": "-y", "right": "+y"}]


def test_random_boxes_for_baxter_are_verified_independently():
    """>= 50 random boxes in front of Baxter (fixed seed): every success re-verified from the URDF."""
    robot = load_robot("baxter")
    successes = 0
    n = 50
    for box, mu, a in random_boxes(n, seed=7):
        plan = plan_grasp(box, robot, mu, a, faces=("+y", "-y"))
        if not plan.success:
            assert plan.reason
            continue
        successes += 1
        poses = independent_palm_poses("baxter", plan.joint_targets, plan.palm_mounts)
        for arm in poses:
            np.testing.assert_allclose(poses[arm], plan.palm_poses[arm], atol=1e-9, rtol=0)
        assert closure_margin(poses["left"], poses["right"], a, mu) > 0
    assert successes / n >= 0.9, f"{successes}/{n} random Baxter boxes planned"


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"mu": 0.0}, "mu"),
    ({"mu": -1.0}, "mu"),
    ({"mu": math.nan}, "mu"),
    ({"palm_radius": 0.0}, "palm_radius"),
    ({"palm_radius": math.inf}, "palm_radius"),
    ({"face_inset_m": -0.01}, "face_inset_m"),
    ({"faces": ("+y", "+x")}, "faces"),
    ({"faces": ("+y", "+y")}, "faces"),
    ({"faces": ("+y", "-q")}, "faces"),
    ({"faces": ("+y",)}, "faces"),
    ({"faces": {"left": "+y"}}, "faces"),
    ({"q_start": {"middle": [0.0] * 7}}, "q_start"),  # one arm alone is fine (the other starts at rest)
    ({"q_start": {"left": [0.0] * 6, "right": [0.0] * 7}}, "q_start['left']"),
])
def test_bad_input_is_a_typed_error_naming_the_field(kwargs, field):
    box = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
    with pytest.raises(InputError) as info:
        plan_grasp(box, "baxter", **kwargs)
    assert info.value.field.startswith(field)


def test_bad_box_and_robot():
    with pytest.raises(InputError, match="box"):
        plan_grasp("not a box", "baxter")  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"size\[1\]"):
        Box((0.3, 0.0, 0.3))
    with pytest.raises(InputError, match=r"size\[2\]"):
        Box((0.3, 0.4, math.nan))
    bent = np.eye(4)
    bent[0, 1] = 0.1
    with pytest.raises(InputError, match="pose"):
        Box((0.3, 0.4, 0.3), bent)
    with pytest.raises(RobotError, match="baxter"):
        plan_grasp(Box((0.3, 0.4, 0.3)), "no_such_robot")


def test_candidates_the_face_ik_misses_are_solved_and_the_search_agrees_with_the_nlp_everywhere():
    """A box deeper and taller than wide: the higher-bound +-x/+-z pairs are out of the face IK's reach;
    the search still solves them (no pair whose bound beats the verified margin is left out)."""
    box = Box((0.36, 0.32, 0.36), make_transform(None, (0.72, 0.0, 0.12)))
    fast = plan_grasp(box, "baxter", 0.6, 0.05)
    slow = plan_grasp(box, "baxter", 0.6, 0.05, options=PlannerOptions(aligned_shortcut=False, time_budget_s=None))
    assert fast.success and slow.success
    assert fast.faces == slow.faces and fast.margin == pytest.approx(slow.margin, abs=1e-6)
    assert not any(c.outcome == "not tried" for c in fast.candidates)
    assert all(c.outcome in ("failed", "verified") for c in fast.candidates if c.bound_m > fast.margin + 1e-6)
    assert fast.solver.total_solves < slow.solver.total_solves




def test_a_tiny_time_budget_returns_failure_with_the_budget_reason():
    planner = GraspPlanner("baxter")
    plan = planner.plan(load_problem("baxter_carton"), time_budget_s=1e-6)
    assert not plan.success and plan.status is PlanStatus.TIME_BUDGET
    assert "time budget" in plan.reason and plan.reason.startswith(PlanStatus.TIME_BUDGET.headline)
    solvable = [c for c in plan.candidates if c.outcome is not CandidateOutcome.SKIPPED]
    assert solvable and all(c.outcome in (CandidateOutcome.NOT_TRIED, CandidateOutcome.FAILED) for c in solvable)
    assert all("time budget" in c.reason for c in solvable)
    with pytest.raises(InputError, match="time_budget_s"):
        planner.plan(load_problem("baxter_carton"), time_budget_s=0.0)
    with pytest.raises(InputError, match="time_budget_s"):
        PlannerOptions(time_budget_s=-1.0)


@pytest.mark.parametrize(("name", "move_m", "turn_rad"), [
    ("baxter_carton", (0.02, -0.01, 0.01), 0.05),
    ("baxter_edge_of_reach", (-0.01, 0.015, 0.0), -0.04),
    ("dual_ur5_box", (0.01, 0.01, -0.02), 0.05),
    ("dual_panda_box", (-0.015, 0.0, 0.01), 0.03),
])
def test_warm_start_gives_the_cold_result(name, move_m, turn_rad):
    """A box moved by up to 2 cm and 3 degrees: re-planned from the previous plan, the verified
    result is the cold plan's (same faces, margin within 1e-6 m)."""
    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, UNTIMED)
    previous = planner.plan(problem)
    assert previous.success
    moved = dataclasses.replace(problem, box=Box(problem.box.size,
                                                 problem.box.pose @ make_transform(rot_z(turn_rad), move_m)))
    warm = planner.plan(moved, warm_start=previous)
    cold = planner.plan(moved)
    assert warm.success and cold.success, (warm.reason, cold.reason)
    assert warm.faces == cold.faces
    assert warm.margin == pytest.approx(cold.margin, abs=1e-6)
    assert warm.solver.seed in ("warm", "warm_com")  # both start from the previous posture
    with pytest.raises(InputError, match="warm_start"):
        planner.plan(moved, warm_start="previous plan")  # type: ignore[arg-type]


@pytest.mark.parametrize("without_mass", [False, True])
def test_the_warm_replan_benchmark_plans_each_moved_box_warm_and_cold(capsys, monkeypatch, without_mass):
    """``python -m planner.benchmarks.planning``'s last tables, on the carton: warm and cold agree on
    every moved box; without the mass its plans carry no load analysis."""
    from planner.benchmarks import planning

    seen = []
    original = GraspPlanner.plan

    def spy(self, problem, *args, **kwargs):
        seen.append(problem.mass_kg)
        return original(self, problem, *args, **kwargs)

    monkeypatch.setattr(GraspPlanner, "plan", spy)
    rows = planning.warm_replans(3, without_mass=without_mass, problems=["baxter_carton"])
    assert [r["problem"] for r in rows] == ["baxter_carton"]
    assert rows[0]["same"] == rows[0]["moves"] == 3 and rows[0]["max_margin_diff_m"] <= 1e-6
    assert rows[0]["warm_s"] > 0.0 and rows[0]["cold_s"] > 0.0  # (timed, never compared here)
    mass = None if without_mass else load_problem("baxter_carton").mass_kg
    assert len(seen) == 1 + 2 * 3 and set(seen) == {mass}
    out = capsys.readouterr().out
    assert ("without the mass" in out) == without_mass and "baxter_carton" in out


def test_the_tracking_loop_benchmark_replans_each_step_from_the_step_before(monkeypatch):
    """``python -m planner.benchmarks.planning``'s tracking table, on the panda's box: each step of the path is
    within 2 cm and 3 degrees of the step before and of the start, re-planned from the previous step's plan, and
    its verified result is the cold plan's."""
    from planner.benchmarks import planning

    problem = load_problem("dual_panda_box")
    path = planning.tracking_boxes(problem, 6)
    poses = [problem.box.pose] + [p.box.pose for p in path]
    for a, b in itertools.pairwise(poses):
        for other in (a, problem.box.pose):
            assert np.linalg.norm(b[:3, 3] - other[:3, 3]) <= 0.02 + 1e-12
            cos = (np.trace(b[:3, :3].T @ other[:3, :3]) - 1.0) / 2.0
            assert math.degrees(math.acos(min(1.0, cos))) <= 3.0 + 1e-9
    starts = []
    original = GraspPlanner.plan

    def spy(self, problem, *args, warm_start=None, **kwargs):
        plan = original(self, problem, *args, warm_start=warm_start, **kwargs)
        starts.append((warm_start, plan))
        return plan

    monkeypatch.setattr(GraspPlanner, "plan", spy)
    rows = planning.tracking_replans(3, problems=["dual_panda_box"])
    assert rows[0]["same"] == rows[0]["steps"] == 3 and rows[0]["max_margin_diff_m"] <= 1e-6
    first, *warm = [plan for _, plan in starts[:4]]
    assert [start for start, _ in starts[1:4]] == [first, *warm[:2]]  # (each from the step before)
    assert [start for start, _ in starts[4:]] == [None] * 3  # (then cold)


def _moved(problem, move_m=(0.015, -0.01, 0.005), turn_rad=0.04):
    return dataclasses.replace(problem, box=Box(problem.box.size,
                                                problem.box.pose @ make_transform(rot_z(turn_rad), move_m)))


@pytest.mark.parametrize("name", ["baxter_carton", "baxter_rotated"])
def test_a_warm_replan_screens_again_from_the_previous_plans_nearest_posture(name):
    """The warm rule (SearchMemo): the candidate the previous plan screened out (the swapped pair, which
    ties with a mass) is screened again by one face IK from where the IK came nearest its faces; the
    verified result is the cold plan's, and the memo carries on to the next re-plan."""
    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, UNTIMED)
    previous = planner.plan(problem)
    screened = dict(previous.search.screened)
    swapped = ("-y", "+y")
    assert previous.success and swapped in screened
    moved = _moved(problem)
    warm, cold = planner.plan(moved, warm_start=previous), planner.plan(moved)
    assert warm.success and cold.success and warm.faces == cold.faces
    assert warm.margin == pytest.approx(cold.margin, abs=1e-6)
    again = {tuple(c.faces.values()): c for c in warm.candidates}[swapped]
    assert again.outcome is CandidateOutcome.FAILED and "warm re-plan" in again.reason
    assert swapped in warm.search.screened  # tracking: the next re-plan re-uses it again
    assert "warm re-plan" not in {tuple(c.faces.values()): c for c in cold.candidates}[swapped].reason


@pytest.mark.parametrize("name", ["baxter_carton", "dual_ur5_crossed"])
def test_a_warm_replan_starts_from_the_memos_posture_as_from_q(name):
    """The memo keeps the plan's joint vector, read-only: a warm re-plan starts from it, and plans bit for bit what
    it plans from the posture read back from ``q`` (a memo without it: a plan saved and loaded has none)."""
    from planner.plan import SearchMemo

    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, UNTIMED)
    previous = planner.plan(problem)
    theta = previous.search.theta
    assert not theta.flags.writeable
    assert theta.tobytes() == planner.robot.joint_vector(previous.q).tobytes()
    assert all(previous.q[arm].flags.writeable and not np.shares_memory(previous.q[arm], theta)  # q: copies
               for arm in planner.robot.arms)
    without = dataclasses.replace(previous, search=SearchMemo(screened=previous.search.screened))
    for moved in (_moved(problem), _moved(problem, (-0.01, 0.012, 0.0), -0.03)):
        a, b = planner.plan(moved, warm_start=previous), planner.plan(moved, warm_start=without)
        assert a.success and b.success and a.faces == b.faces and a.margin == b.margin
        assert a.solver.seed == b.solver.seed
        assert all(a.q[arm].tobytes() == b.q[arm].tobytes() for arm in planner.robot.arms)


def test_a_warm_replan_whose_rescreen_comes_near_gets_the_cold_search():
    """A remembered posture from which the face IK comes near the faces: the candidate gets every start
    (here dual_ur5_box's swapped pair, which the NLP fails, remembered at the first fixed start from which
    its face IK ends within the screen distance; a moment about the grasp axis keeps the squeeze above the
    least the faces admit, so the swapped pair ties and is solved)."""
    from planner.plan import SearchMemo
    from planner.seeds import face_ik

    problem = dataclasses.replace(load_problem("dual_ur5_box"), disturbance_wrench=(0.0, 0.0, 0.0, 0.0, 3.0, 0.0))
    planner = GraspPlanner(problem.robot, UNTIMED)
    robot = planner.robot
    previous = planner.plan(problem)
    moved = _moved(problem, (0.01, 0.01, -0.02), 0.05)
    resolved = moved.for_robot(robot)
    pair = tuple(resolved.box.face(f) for f in ("-y", "+y"))
    ends = [(face_ik(robot, pair, start, resolved.inset_m), start) for start in (robot.rest, *planner.ik_starts)]
    near = next(start for ik, start in ends
                if not ik.converged and ik.position_error_m <= planner.options.screen_distance_m)
    memo = SearchMemo(screened={("-y", "+y"): near.copy()})
    warm = planner.plan(moved, warm_start=dataclasses.replace(previous, search=memo))
    cold = planner.plan(moved)
    by_faces = {tuple(c.faces.values()): c for c in warm.candidates}
    cold_by_faces = {tuple(c.faces.values()): c for c in cold.candidates}
    assert by_faces[("-y", "+y")].outcome is cold_by_faces[("-y", "+y")].outcome is CandidateOutcome.FAILED
    assert "screened" not in by_faces[("-y", "+y")].reason
    assert warm.faces == cold.faces and warm.margin == pytest.approx(cold.margin, abs=1e-6)


@pytest.mark.parametrize("name", ["baxter_carton", "dual_panda_box"])
def test_a_warm_replan_starts_its_first_postures_load_before_the_candidates(name, monkeypatch):
    """With a mass, a warm re-plan's first attempt is the previous pair's centre-of-mass posture: its load analysis
    starts before the candidates are screened (``_Run.start_warm_load``), and its verification reads that analysis
    instead of starting another. The plan is the one without the early start, bit for bit: the same posture,
    verdicts and load analysis (the squeeze, the torques, the limiting joint)."""
    import planner.plan as plan_module
    import planner.verification as verification_module

    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, UNTIMED)
    previous = planner.plan(problem)
    moved = _moved(problem)
    events = []
    screen, start = plan_module.face_candidates, verification_module.start_carry_check
    monkeypatch.setattr(plan_module, "face_candidates", lambda *a: events.append("candidates") or screen(*a))
    monkeypatch.setattr(plan_module, "start_carry_check", lambda *a: events.append("early") or start(*a))
    monkeypatch.setattr(verification_module, "start_carry_check", lambda *a: events.append("verify") or start(*a))
    warm = planner.plan(moved, warm_start=previous)
    assert warm.success and warm.solver.seed == "warm_com"
    early = list(events)
    monkeypatch.setattr(plan_module._Run, "start_warm_load", lambda self: None)
    events.clear()
    late = planner.plan(moved, warm_start=previous)
    assert early[:2] == ["early", "candidates"] and events[0] == "candidates"
    assert early.count("verify") == events.count("verify") - 1 >= 0  # (the first posture's: started early)
    assert warm.q.keys() == late.q.keys() and all(np.array_equal(warm.q[a], late.q[a]) for a in warm.q)
    assert warm.verification.checks == late.verification.checks
    for field in ("squeeze_n", "joint_torques", "limiting_joint", "max_effort_use"):
        assert getattr(warm.load, field) == getattr(late.load, field)
    assert all(np.array_equal(warm.load.wrenches[a], late.load.wrenches[a]) for a in warm.load.wrenches)


def test_the_search_memo_is_neither_saved_nor_compared():
    """A saved plan has no memo (to_dict leaves it out); a loaded plan still warm-starts, without it."""
    problem = load_problem("baxter_carton")
    planner = GraspPlanner(problem.robot, UNTIMED)
    plan = planner.plan(problem)
    assert plan.search is not None and "search" not in plan.to_dict()
    assert not {f.name: f for f in dataclasses.fields(plan)}["search"].compare
    loaded = GraspPlan.from_dict(json.loads(json.dumps(plan.to_dict())))
    assert loaded.search is None
    moved = _moved(problem)
    warm = planner.plan(moved, warm_start=loaded)
    assert warm.success and warm.faces == planner.plan(moved).faces


def test_the_planner_builds_the_face_ik_before_its_first_plan():
    """The face IK's CasADi function (33 ms on dual_ur5) is part of the planner's one-time build, not of the first
    plan that runs the face IK (the benchmarks' warm-up plan may run none: a box too narrow to grasp)."""
    robot = dataclasses.replace(load_robot("dual_ur5"))  # a fresh model: nothing built on it yet
    assert "face_ik_step" not in vars(robot)
    planner = GraspPlanner(robot)
    assert "face_ik_step" in vars(robot)
    step = robot.face_ik_step
    plan = planner.plan(load_problem("dual_ur5_box"))
    assert plan.success and robot.face_ik_step is step


def test_no_candidate_is_solved_twice_from_one_seed(monkeypatch):
    """dual_ur5-0041 (suite seed 0): on -z/+z the face IK from the first starting posture stops off the faces and
    the one from the fourth reaches them; the loop over the other starting postures solves the NLP from that run,
    and the capped solve from where the face IK came nearest the faces is not that solve again. The plan holds
    -z/+z at its bound from the rest posture (the clearance rows inactive there)."""
    import planner.plan as plan_module
    from planner.benchmarks.suite import generate_suite

    solved = []
    solve = plan_module._Run._solve

    def recording(self, candidate, name, seed, *args, **kwargs):
        solved.append((tuple(candidate.faces.values()), np.asarray(seed).tobytes(), kwargs.get("capped", False),
                       kwargs.get("enforce", False)))
        return solve(self, candidate, name, seed, *args, **kwargs)

    monkeypatch.setattr(plan_module._Run, "_solve", recording)
    problem = next(b.problem for b in generate_suite("dual_ur5", 42, seed=0) if b.id == "dual_ur5-0041")
    plan = GraspPlanner("dual_ur5", PlannerOptions(time_budget_s=None)).plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "-z", "right": "+z"} and plan.solver.seed == "rest"
    assert plan.margin == pytest.approx(0.1731, abs=1e-4)
    assert sum(faces == ("-z", "+z") for faces, *_ in solved) >= 3
    assert len(solved) == len(set(solved))


def test_capped_solves_that_stall_stop_early_and_the_plan_is_the_same():
    """The stored benchmark problem baxter_0002: two of its candidates' capped solves stall (planner.nlp.Stall,
    PlannerOptions.screen_stall) and stop after 17-22 iterations, not at the cap of 30; the plan verifies the
    same faces, margin and joint targets as without the rule, in fewer IPOPT iterations. With the solves run
    ahead in a second thread and without, the same plan: the workers apply the same rule."""
    from golden_plans import record

    from planner.data import data_dir
    from planner.nlp import STALL_STATUS, Stall

    problem = load_problem(data_dir("problems") / "bench" / "baxter_0002.toml")
    stalled = GraspPlanner("baxter", PlannerOptions(time_budget_s=None)).plan(problem)
    capped = GraspPlanner("baxter", PlannerOptions(time_budget_s=None, screen_stall=None)).plan(problem)
    alone = GraspPlanner("baxter", PlannerOptions(time_budget_s=None, speculative_solves=False)).plan(problem)
    assert PlannerOptions().screen_stall == Stall()
    assert stalled.success and capped.success
    assert stalled.faces == capped.faces and stalled.margin == capped.margin
    assert all(np.array_equal(stalled.q[arm], capped.q[arm]) for arm in stalled.q)
    reasons = [c.reason for c in stalled.candidates if STALL_STATUS in c.reason]
    assert len(reasons) == 2 and not any(STALL_STATUS in c.reason for c in capped.candidates)
    assert stalled.solver.total_iterations < capped.solver.total_iterations
    assert record(alone) == record(stalled)  # verdict, reason, faces, margins, joints and candidates, bit for bit
    assert alone.solver.total_iterations == stalled.solver.total_iterations


def test_a_screen_stall_that_is_not_a_rule_is_an_input_error():
    with pytest.raises(InputError, match=r"^screen_stall: expected planner.Stall or None, got "):
        PlannerOptions(screen_stall=(18, 8))  # type: ignore[arg-type]
