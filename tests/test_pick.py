"""Tests of planner.pick end to end: verified picks of built-in problems, re-checked independently; bad inputs.

Every pick labelled verified here is re-checked by tests/pick_recheck.py (its own Hermite
curve, palm poses from URDF-built pinocchio models, coal pair by pair, 5 mm palm steps):
it must find nothing. The bad inputs must give typed errors or a failed stage with its
reason, never a trajectory labelled verified. ``python -m pytest -m campaign
tests/test_pick.py`` re-checks the picks of the stored benchmark subset too.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pick_recheck import Recheck

from planner import Box, GraspPlanner, InputError, Obstacles, VerificationError, load_problem
from planner.benchmarks.suite import load_subset
from planner.pick import (
    PickParameters,
    PickStatus,
    ReachEngine,
    ReachOptions,
    Stage,
    load_pick,
    pick_planner,
    plan_pick,
)
from planner.pick.planner import PickOptions

PROBLEMS = ("baxter_carton", "dual_ur5_box", "dual_panda_box", "baxter_on_table")


@pytest.fixture(scope="module")
def planners():
    return {}


def planner_for(planners, robot):
    if robot not in planners:
        planners[robot] = GraspPlanner(robot)
    return planners[robot]


@pytest.fixture(scope="module")
def picks(planners):
    """One pick per problem of PROBLEMS (deterministic, so planned once)."""
    out = {}
    for name in PROBLEMS:
        problem = load_problem(name)
        out[name] = planner_for(planners, problem.robot).plan_pick(problem)
    return out


@pytest.mark.parametrize("name", PROBLEMS)
def test_built_in_picks_verify(picks, planners, name):
    plan = picks[name]
    assert plan.success, plan.summary()
    assert plan.status is PickStatus.VERIFIED
    assert [s.stage for s in plan.stages] == [Stage.REACH, Stage.APPROACH, Stage.SQUEEZE, Stage.LIFT, Stage.HOLD]
    assert all(s.success for s in plan.stages)
    assert plan.margin is not None and plan.margin > 0.0
    # the stages join: each starts where the one before ends, from the home posture, at rest
    robot = planner_for(planners, plan.problem.robot).robot
    np.testing.assert_allclose(plan.stages[0].trajectory.start, robot.home, atol=1e-12)
    for before, after in zip(plan.stages[:-1], plan.stages[1:], strict=True):
        np.testing.assert_allclose(after.trajectory.start, before.trajectory.end, atol=1e-12)
        assert not after.trajectory.velocities[0].any() and not before.trajectory.velocities[-1].any()


@pytest.mark.parametrize("name", PROBLEMS)
def test_independent_dense_recheck_finds_nothing(picks, planners, name, tmp_path):
    """The saved file, re-read and re-checked by code that shares nothing with the verifier."""
    plan = picks[name]
    path = tmp_path / "pick.json"
    plan.save(path)
    saved = load_pick(path)
    robot = planner_for(planners, plan.problem.robot).robot
    assert Recheck(robot).check(saved) == []


def test_pick_geometry(picks, planners):
    """The stages do what they are named for, measured from the trajectories."""
    plan = picks["baxter_carton"]
    robot = planner_for(planners, "baxter").robot
    params = plan.parameters
    approach, squeeze, lift = (plan.stage(s).trajectory for s in (Stage.APPROACH, Stage.SQUEEZE, Stage.LIFT))
    pre, contact = robot.palm_poses(approach.start), robot.palm_poses(approach.end)
    squeezed, lifted = robot.palm_poses(squeeze.end), robot.palm_poses(lift.end)
    standoff = plan.stage(Stage.APPROACH).info["standoff_m"]
    for arm in robot.arms:
        n = contact[arm][:3, 2]
        np.testing.assert_allclose(contact[arm][:3, 3] - pre[arm][:3, 3], standoff * n, atol=1e-8)
        np.testing.assert_allclose(squeezed[arm][:3, 3] - contact[arm][:3, 3], params.squeeze_m * n, atol=1e-8)
        np.testing.assert_allclose(lifted[arm][:3, 3] - squeezed[arm][:3, 3], [0, 0, params.lift_m], atol=1e-8)
        np.testing.assert_allclose(lifted[arm][:3, :3], pre[arm][:3, :3], atol=1e-8)
        np.testing.assert_allclose(contact[arm], plan.contact_poses[arm], atol=1e-8)
    # the grasp the pick was made from verified, with the contact's margin
    assert plan.grasp.success
    assert plan.margin == pytest.approx(plan.grasp.margin, abs=1e-6)
    hold = plan.stage(Stage.HOLD).trajectory
    assert hold.duration_s == pytest.approx(params.hold_s) and not np.any(hold.positions - hold.positions[0])


def test_to_dict_is_ros_joint_trajectory_shaped(picks, planners):
    plan = picks["dual_ur5_box"]
    data = json.loads(json.dumps(plan.to_dict()))
    names = [s["name"] for s in data["stages"]]
    assert names == ["reach", "approach", "squeeze", "lift", "hold"]
    robot = planner_for(planners, "dual_ur5").robot
    for stage in data["stages"]:
        traj = stage["trajectory"]
        assert traj["joint_names"] == list(robot.joint_names)  # prefixed URDF names, the controller's
        for point in traj["points"]:
            assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
            assert len(point["positions"]) == len(point["velocities"]) == robot.nv
            assert set(point["time_from_start"]) == {"sec", "nanosec"} and point["time_from_start"]["nanosec"] >= 0
        assert stage["verified"] is True


def test_retreat_places_the_box_back_and_backs_off(planners):
    problem = load_problem("dual_panda_box")
    plan = planner_for(planners, problem.robot).plan_pick(problem, retreat=True)
    assert plan.success, plan.summary()
    assert [s.stage for s in plan.stages][-2:] == [Stage.PLACE, Stage.RETREAT]
    robot = planner_for(planners, problem.robot).robot
    np.testing.assert_allclose(plan.stage(Stage.RETREAT).trajectory.end, plan.stage(Stage.APPROACH).trajectory.start,
                               atol=1e-12)
    assert Recheck(robot).check(_saved(plan)) == []


def _saved(plan):
    from planner.pick import SavedPick

    return SavedPick(plan.problem, plan.robot, plan.parameters, plan.faces, plan.q_start,
                     tuple((s.stage, s.trajectory) for s in plan.stages), plan.success)


def test_saved_pick_verifies_again_from_the_file(picks, tmp_path):
    plan = picks["baxter_carton"]
    path = tmp_path / "pick.json"
    plan.save(path)
    saved = load_pick(path)
    assert saved.robot == "baxter" and saved.faces == plan.faces
    for (stage, traj), original in zip(saved.stages, plan.stages, strict=True):
        assert stage is original.stage
        np.testing.assert_array_equal(traj.positions, original.trajectory.positions)
        np.testing.assert_array_equal(traj.times_ns, original.trajectory.times_ns)
    assert saved.verify().passed


def test_load_pick_refuses_other_files(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(InputError, match="format"):
        load_pick(path)


def test_plan_pick_function_mirrors_plan_grasp():
    problem = load_problem("baxter_carton")
    plan = plan_pick(problem.box, robot="baxter", mu=problem.mu, palm_radius=problem.palm_radius, lift_m=0.05)
    assert plan.success, plan.summary()
    assert plan.parameters.lift_m == 0.05


# --------------------------------------------------------------------------------------
# Bad inputs: typed errors, or a failed stage with its reason; never a trajectory labelled verified


BAD = [({"standoff_m": -0.02}, "standoff_m"), ({"squeeze_m": -0.001}, "squeeze_m"), ({"lift_m": 0.0}, "lift_m"),
       ({"squeeze_m": 0.2}, "squeeze_m"), ({"min_standoff_m": 0.1}, "min_standoff_m"), ({"hold_s": -1.0}, "hold_s"),
       ({"retreat": "yes"}, "retreat"), ({"standoff_m": float("nan")}, "standoff_m")]


@pytest.mark.parametrize("kwargs, field", BAD)
def test_bad_parameters_are_typed_errors(planners, kwargs, field):
    problem = load_problem("baxter_carton")
    with pytest.raises(InputError, match=field):
        planner_for(planners, "baxter").plan_pick(problem, **kwargs)
    with pytest.raises(InputError, match=field):
        PickParameters(**kwargs)


def test_start_outside_the_limits_is_a_typed_error(planners):
    planner = planner_for(planners, "baxter")
    start = planner.robot.split(planner.robot.home)
    start["left"][0] = 3.0  # left_s0 is limited to +-1.70 rad
    with pytest.raises(InputError, match=r"q_start.*left_s0"):
        planner.plan_pick(load_problem("baxter_carton"), q_start=start)
    with pytest.raises(InputError, match=r"^q_start: expected a dict with exactly the arms"):
        planner.plan_pick(load_problem("baxter_carton"), q_start={"left": [0.0] * 7})


def test_start_in_collision_fails_the_reach_with_its_reason(planners):
    """Baxter's rest posture has the palms where the carton is: the reach fails, naming the contact."""
    planner = planner_for(planners, "baxter")
    plan = planner.plan_pick(load_problem("baxter_carton"), q_start=planner.robot.split(planner.robot.rest))
    assert not plan.success and plan.status is PickStatus.STAGE_FAILED
    assert plan.failed_stage is Stage.REACH
    assert "start posture collides" in plan.reason and "box" in plan.reason
    assert not any(s.success for s in plan.stages)
    with pytest.raises(VerificationError, match=r"^pick not verified: reach: the start posture collides") as e:
        plan.raise_for_failure()  # the reach was planned (a trajectory), and it fails its verification
    assert e.value.result is plan


def test_lift_into_an_obstacle_fails_the_lift_with_its_reason(planners):
    """An obstacle 5 cm above the carton: everything before the lift verifies, the lift does not."""
    base = load_problem("baxter_carton")
    top = base.box.pose[2, 3] + 0.5 * base.box.size[2]
    lid = Box((0.2, 0.2, 0.02), np.array([[1, 0, 0, base.box.pose[0, 3]], [0, 1, 0, 0], [0, 0, 1, top + 0.06],
                                          [0, 0, 0, 1.0]]))
    problem = dataclasses.replace(base, obstacles=Obstacles(boxes=(lid,)))
    plan = planner_for(planners, "baxter").plan_pick(problem)
    assert not plan.success
    assert plan.failed_stage is Stage.LIFT, plan.summary()
    assert "box/obstacle 0" in plan.reason
    assert [s.success for s in plan.stages] == [True, True, True, False]


def test_no_grasp_no_pick(planners):
    plan = planner_for(planners, "baxter").plan_pick(load_problem("baxter_too_narrow"))
    assert not plan.success and plan.status is PickStatus.NO_GRASP and plan.stages == ()
    assert "no verified grasp" in plan.reason


BLOCKED_LEFT = [-1.16, 0.2, -2.36, 0.99, 0.1, 0.01, 0.53]
"""A clear start of Baxter's left arm (elbow low, across) whose straight joint path to the carton's
pre-grasp passes through the carton."""


def test_blocked_straight_reach_is_planned_by_ompl(planners):
    planner = planner_for(planners, "baxter")
    problem = load_problem("baxter_carton")
    start = planner.robot.split(planner.robot.home)
    start["left"] = np.array(BLOCKED_LEFT)
    straight = pick_planner(planner, PickOptions(reach=ReachOptions(engine=ReachEngine.STRAIGHT)))
    plan = straight.plan(problem, q_start=start)
    assert not plan.success and plan.failed_stage is Stage.REACH
    assert "straight joint-space segment collides" in plan.reason
    assert plan.stages[0].trajectory is not None and not plan.stages[0].success  # what was tried, not verified
    plan = pick_planner(planner).plan(problem, q_start=start)  # auto: OMPL
    assert plan.success, plan.summary()
    assert plan.stage(Stage.REACH).info["engine"] == "ompl"
    assert Recheck(planner.robot).check(_saved(plan)) == []


def test_a_pre_grasp_in_collision_is_placed_anew(planners):
    """Suite problem baxter-0034, with the grasp the default plan made for it at 4eb1921 (stored in
    ``tests/data/baxter_0034_grasp.json``; the planner may now choose another posture at the same margin, and the
    premise belongs to this posture): the first straight stages the arms can make (a placement of the grasp) have
    Baxter's left forearm in its torso at the pre-grasp (no reach can end there); the pick passes those paths
    over for a later placement whose pre-grasp and lift are clear, and that pick verifies and re-checks
    clean. The stored grasp itself passes the audit and the self-collision re-check from the URDF and SRDF
    alone."""
    from custom_robots import IndependentSelfCollision

    from planner.benchmarks.audit import Auditor
    from planner.benchmarks.suite import generate_suite
    from planner.data import data_dir
    from planner.grasp_plan import load_plan

    planner = planner_for(planners, "baxter")
    problem = next(b.problem for b in generate_suite("baxter", 35, 0) if b.problem.name.endswith("0034"))
    grasp = load_plan(Path(__file__).parent / "data" / "baxter_0034_grasp.json")
    assert grasp.success and grasp.problem == problem
    audit = Auditor(planner.robot.setup).audit(grasp.joint_targets, grasp.faces, problem, grasp.margin)
    assert audit.passed, audit
    checker = IndependentSelfCollision(data_dir("robots") / "baxter.toml")
    assert checker.collisions(grasp.joint_targets, problem.palm_radius) == []
    picker = pick_planner(planner)
    robot = planner.robot
    own = picker.straight.plan(robot.joint_vector(dict(grasp.q)), problem.box.face(grasp.faces["left"]),
                               problem.inset_m, PickParameters())
    assert own.found
    hits = picker.collisions.contacts(own.approach.thetas[0], problem, palms_vs_box=True)
    assert any("forearm" in h and "torso" in h for h in hits), hits
    plan = picker.plan(problem, grasp=grasp)
    assert plan.success, plan.summary()
    pre_grasp = plan.stage(Stage.APPROACH).trajectory.positions[0]
    assert not picker.collisions.contacts(pre_grasp, problem, palms_vs_box=True)
    assert np.max(np.abs(pre_grasp - own.approach.thetas[0])) > 0.01
    assert Recheck(robot).check(_saved(plan)) == []


def _suite_problem(robot: str, name: str):
    from planner.benchmarks.suite import generate_suite

    index = int(name.rsplit("-", 1)[1])
    return next(b for b in generate_suite(robot, index + 1, 0) if b.problem.name == name)


def test_the_lift_from_the_grasp_posture_seeds_the_placement(planners):
    """Suite problem baxter-0068: from the grasp's own posture the palms cannot back off (the left wrist at
    its limit), and no placement converged from the grasp posture alone; seeded with the lift tracked from the
    grasp posture, the placement makes every stage, and the pick verifies and re-checks clean."""
    planner = planner_for(planners, "baxter")
    problem = _suite_problem("baxter", "baxter-0068").problem
    grasp = planner.plan(problem)
    picker = pick_planner(planner)
    own = picker.straight.plan(planner.robot.joint_vector(dict(grasp.q)), problem.box.face(grasp.faces["left"]),
                               problem.inset_m, PickParameters())
    assert own.found and own.placement is not None, own.attempts
    assert own.attempts[0].startswith("grasp posture: approach: the palms cannot follow the line")
    plan = picker.plan(problem, grasp=grasp)
    assert plan.success, plan.summary()
    assert Recheck(planner.robot).check(_saved(plan)) == []


def test_a_pick_made_from_above(planners):
    """Suite problem dual_ur5-0055: no straight stages from the grasp (not from its posture, not placed
    anew); the grasp planned for the box where the lift ends, brought down, makes them: the pick verifies,
    its lift keeps the palms on the box, and it re-checks clean."""
    planner = planner_for(planners, "dual_ur5")
    problem = _suite_problem("dual_ur5", "dual_ur5-0055").problem
    plan = planner.plan_pick(problem)
    assert plan.success, plan.summary()
    assert plan.attempts[0].startswith("left on +y, right on -y: no straight stages"), plan.attempts
    assert plan.attempts[-1] == "left on +y, right on -y (from above): verified", plan.attempts
    lift = plan.stage(Stage.LIFT)
    assert lift.success and float(lift.verification.check("margin").value) > 0.0
    assert Recheck(planner.robot).check(_saved(plan)) == []


def test_a_lift_no_search_can_make_is_named(planners):
    """Suite problem dual_ur5-0030: the arms hold the box but no grasp of it 10 cm higher verifies, neither
    the pick planner's nor the benchmark's two searches (the reference search with every face assignment
    and random starts, Drake + SNOPT from 11 starts): the pick fails at the lift and says the lift is
    impossible; a box the arms can lift (baxter-0068) passes the same check."""
    from planner.benchmarks.drake_baseline import DrakeBaseline
    from planner.benchmarks.pick import lift_exists

    planner = planner_for(planners, "dual_ur5")
    bench = _suite_problem("dual_ur5", "dual_ur5-0030")
    assert planner.plan(bench.problem).success
    plan = planner.plan_pick(bench.problem)
    assert not plan.success and plan.failed_stage is Stage.LIFT
    assert "the box lifted 10.0 cm has no verified grasp on the face pair(s) tried" in plan.reason, plan.reason
    assert lift_exists(bench, planner, 0.10, DrakeBaseline(planner.robot, planner.collisions, seeds=10)) == ""
    baxter = planner_for(planners, "baxter")
    assert lift_exists(_suite_problem("baxter", "baxter-0068"), baxter, 0.10) == "reference"

@pytest.mark.campaign
def test_subset_picks_recheck_clean():
    """Every pick of the stored benchmark subset that verifies, re-checked independently."""
    planners = {}
    for bench in load_subset():
        problem = bench.problem
        planner = planner_for(planners, problem.robot)
        plan = planner.plan_pick(problem)
        if plan.success:
            assert Recheck(planner.robot).check(_saved(plan)) == [], bench.id


@pytest.mark.campaign
@pytest.mark.parametrize("robot", ["baxter", "dual_ur5", "dual_panda"])
def test_suite_picks_recheck_clean(robot):
    """The picks of the benchmark suite's first 40 problems per setup that verify, re-checked independently
    (``python -m pytest -m campaign tests/test_pick.py``; a few minutes)."""
    from planner.benchmarks.suite import generate_suite

    planner = GraspPlanner(robot)
    checker, checked = Recheck(planner.robot), 0
    for bench in generate_suite(robot, 40, 0):
        plan = planner.plan_pick(bench.problem)
        if plan.success:
            assert checker.check(_saved(plan)) == [], bench.id
            checked += 1
    assert checked >= 10
