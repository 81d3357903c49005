"""The setup keys a pick reads: each arm's ``home``, ``[motion] max_acceleration``, per-joint ``accelerations``,
and the URDF velocity limits, read into the robot model."""

from __future__ import annotations

import numpy as np
import pytest
from setup_files import UR5_JOINTS, ur5_setup, write_setup

from planner.exceptions import RobotError
from planner.robot_model import load_robot
from planner.robot_setup import DEFAULT_MAX_ACCELERATION, load_setup


def test_builtin_homes_are_clear_of_the_built_in_boxes():
    from planner.pick.collisions import PickCollisions
    from planner.problem import available_problems, load_problem

    for name in ("baxter", "dual_ur5", "dual_panda"):
        robot = load_robot(name)
        assert not np.array_equal(robot.home, robot.rest)
        collisions = PickCollisions(robot)
        for problem in map(load_problem, available_problems()):
            if problem.robot == name and problem.name != "dual_ur5_crossed":  # its long box reaches the arms
                assert collisions.contacts(robot.home, problem, palms_vs_box=True) == (), problem.name


def test_defaults_home_is_rest_and_one_acceleration(tmp_path):
    robot = load_robot(write_setup(tmp_path, ur5_setup()))
    np.testing.assert_array_equal(robot.home, robot.rest)
    np.testing.assert_array_equal(robot.acceleration_limits, np.full(robot.nv, DEFAULT_MAX_ACCELERATION))
    np.testing.assert_allclose(robot.velocity_limits, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2] * 2)  # ur5_robot.urdf


def test_home_and_accelerations_are_read(tmp_path):
    setup = ur5_setup()
    setup["motion"] = {"max_acceleration": 2.5}
    setup["arms"]["left"]["home"] = [0.5, -1.2, 1.5, -0.3, 0.1, 1.5]
    setup["arms"]["right"]["accelerations"] = {"elbow_joint": 0.7}
    robot = load_robot(write_setup(tmp_path, setup))
    assert robot.home[robot.arm_joint_indices["left"][0]] == 0.5
    right = robot.arm_joint_indices["right"]
    np.testing.assert_array_equal(robot.home[right], robot.rest[right])
    limits = robot.acceleration_limits
    assert limits[robot.arm_joint_indices["right"][UR5_JOINTS.index("elbow_joint")]] == 0.7
    assert np.count_nonzero(limits == 2.5) == robot.nv - 1


@pytest.mark.parametrize("key, value, fragment", [
    (("motion", "max_acceleration"), 0.0, "motion.max_acceleration: must be > 0"),
    (("motion", "max_jerk"), 1.0, "motion.max_jerk: unknown key"),
    (("arms", "left", "home"), [0.0, 1.0], "arms.left.home: expected 6 values"),
    (("arms", "left", "accelerations"), {"wrist_9": 1.0},
     "arms.left.accelerations.wrist_9: 'wrist_9' is not an arm joint"),
    (("arms", "left", "accelerations"), {"elbow_joint": -1.0}, "arms.left.accelerations.elbow_joint: must be > 0"),
])
def test_malformed_motion_keys_name_the_key(tmp_path, key, value, fragment):
    setup = ur5_setup()
    d = setup
    for k in key[:-1]:
        d = d.setdefault(k, {})
    d[key[-1]] = value
    path = write_setup(tmp_path, setup)
    with pytest.raises(RobotError, match=fragment.replace(".", r"\.").replace("(", r"\(")):
        load_setup(path)


def test_home_outside_the_limits_is_refused(tmp_path):
    setup = ur5_setup()
    setup["arms"]["left"]["home"] = [0.0, -1.2, 9.0, -0.3, 0.1, 1.5]  # the elbow is limited to +-pi
    robot = load_robot(write_setup(tmp_path, setup))
    with pytest.raises(RobotError, match=r"arms\.left\.home\[2\]"):
        robot.home  # noqa: B018
