"""Starting postures in, joint targets out (planner/postures.py): q_start for one arm, errors
under the name q_start, targets of continuous joints wrapped into (-pi, pi].

The continuous-joint robot is a two-UR5 setup written here: example-robot-data's UR5 URDF
with its wrist 1 and wrist 3 joints made ``continuous`` (no limits), mounted as
``robots/dual_ur5.toml`` mounts the real ones.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from setup_files import UR5_URDF, write_setup

from planner import GraspPlanner, InputError, load_problem, plan_grasp
from planner.data import data_dir
from planner.postures import continuous_mask, start_vector, wrap_angle, wrap_continuous
from planner.robot_model import load_robot

CONTINUOUS = ("wrist_1_joint", "wrist_3_joint")


@functools.cache
def dual_ur5_planner() -> GraspPlanner:
    return GraspPlanner("dual_ur5")


@given(st.floats(-1e4, 1e4))
def test_wrap_angle_is_in_the_half_open_interval_and_the_same_angle(x):
    w = float(wrap_angle(x))
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(x), abs=1e-9) and math.sin(w) == pytest.approx(math.sin(x), abs=1e-9)


def test_wrap_angle_edges():
    np.testing.assert_array_equal(wrap_angle([math.pi, -math.pi, 0.0, 2 * math.pi]), [math.pi, math.pi, 0.0, 0.0])
    assert float(wrap_angle(6.283)) == pytest.approx(6.283 - 2 * math.pi, abs=1e-15)


@pytest.fixture(scope="module")
def continuous_setup(tmp_path_factory):
    """A two-UR5 setup whose wrist 1 and wrist 3 joints are continuous."""
    folder = tmp_path_factory.mktemp("continuous")
    text = UR5_URDF.read_text()
    for joint in CONTINUOUS:
        text, n = re.subn(rf'(<joint name="{joint}" type=")revolute(">.*?<limit[^>]*?) lower="[^"]*" upper="[^"]*"',
                          r"\1continuous\2", text, flags=re.S)
        assert n == 1
    (folder / "ur5_continuous.urdf").write_text(text)
    setup = tomllib.loads((data_dir("robots") / "dual_ur5.toml").read_text())
    for arm in setup["arms"].values():
        arm["urdf"] = {"source": "file", "path": str(folder / "ur5_continuous.urdf")}
    return write_setup(folder, json.loads(json.dumps(setup)), "dual_ur5_continuous")


def test_continuous_mask(continuous_setup):
    robot = load_robot(continuous_setup)
    names = [robot.joint_names[i] for i in np.flatnonzero(continuous_mask(robot))]
    assert names == [f"{side}_{j}" for side in ("left", "right") for j in CONTINUOUS]
    assert not continuous_mask(load_robot("dual_ur5")).any()
    theta = np.linspace(-9.0, 9.0, robot.nv)
    wrapped = wrap_continuous(robot, theta)
    mask = continuous_mask(robot)
    np.testing.assert_array_equal(robot.continuous, mask)  # the model's copy, read once
    assert not robot.continuous.flags.writeable
    np.testing.assert_array_equal(wrapped[~mask], theta[~mask])  # the others bit for bit
    assert np.all((wrapped[mask] > -math.pi) & (wrapped[mask] <= math.pi))
    for arm, T in robot.palm_poses(theta).items():  # the same pose
        np.testing.assert_allclose(robot.palm_poses(wrapped)[arm], T, atol=1e-12)


def test_targets_of_continuous_joints_are_wrapped(continuous_setup):
    """Started a full turn away on both continuous joints, the solver ends a turn away too;
    the plan reports the same posture with those targets in (-pi, pi] (and the palm poses
    recomputed from the targets are the plan's)."""
    planner = GraspPlanner(continuous_setup)
    robot = planner.robot
    problem = dataclasses.replace(load_problem("dual_ur5_box"), robot=str(continuous_setup),
                                  mass_kg=None)  # no load: the user's start is where the search starts
    first = planner.plan(problem)
    assert first.success
    start = {arm: q.copy() for arm, q in first.q.items()}
    start["left"][[3, 5]] += [-2 * math.pi, 2 * math.pi]
    plan = planner.plan(problem, q_start=start)
    assert plan.success and plan.solver.seed in ("start", "ik")  # the NLP from it, or the face IK from it
    for side in ("left", "right"):
        for joint in CONTINUOUS:
            assert -math.pi < plan.joint_targets[f"{side}_{joint}"] <= math.pi
    theta = robot.joint_vector({arm: np.array(q) for arm, q in plan.q.items()})
    np.testing.assert_array_equal(theta, [plan.joint_targets[n] for n in robot.joint_names])
    for arm, T in robot.palm_poses(theta).items():
        np.testing.assert_allclose(T, plan.palm_poses[arm], atol=1e-9)


def test_start_vector():
    robot = load_robot("dual_ur5")
    assert start_vector(robot, None) is None
    left = np.arange(6.0) / 10
    theta = start_vector(robot, {"left": left})
    np.testing.assert_array_equal(theta[robot.arm_joint_indices["left"]], left)
    np.testing.assert_array_equal(theta[robot.arm_joint_indices["right"]], robot.rest[robot.arm_joint_indices["right"]])
    np.testing.assert_array_equal(start_vector(robot, {}), robot.rest)


@pytest.mark.parametrize(("q_start", "field", "message"), [
    ({"middle": np.zeros(6)}, "q_start", "unknown arm(s) ['middle']; this robot's arms are ['left', 'right']"),
    ({"left": np.zeros(5)}, "q_start['left']", "expected 6 values, got 5"),
    ({"right": [0, 0, 0, 0, 0, math.nan]}, "q_start['right']", "values must be finite"),
    ([np.zeros(6), np.zeros(6)], "q_start", "expected a mapping {arm: joint vector}"),
])
def test_a_bad_q_start_is_reported_under_its_name(q_start, field, message):
    with pytest.raises(InputError) as e:
        start_vector(load_robot("dual_ur5"), q_start)
    assert e.value.field == field and message in e.value.message
    with pytest.raises(InputError) as e:  # the same through the planner's entry points
        dual_ur5_planner().plan(load_problem("dual_ur5_box"), q_start=q_start)
    assert e.value.field == field and "q_by_arm" not in str(e.value)


def test_q_start_for_one_arm_plans():
    problem = load_problem("dual_ur5_box")
    robot = load_robot("dual_ur5")
    plan = plan_grasp(problem.box, robot="dual_ur5", mu=problem.mu, palm_radius=problem.palm_radius,
                      q_start={"right": robot.rest[robot.arm_joint_indices["right"]]})
    assert plan.success
