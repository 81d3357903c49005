"""Tests of planner.pick.cartesian: the palms' Jacobians, straight palm motions, the pose solve."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.pick.cartesian import TOLERANCE, PalmPoseTerms, pose_error, track
from planner.pick.stages import shifted
from planner.robot_model import load_robot


@pytest.fixture(scope="module", params=["baxter", "dual_ur5"])
def terms(request):
    return PalmPoseTerms(load_robot(request.param))


def test_jacobians_match_pinocchio(terms):
    """The 12 rows against pinocchio's own frame Jacobians (world-aligned) on random postures."""
    robot = terms.robot
    rng = np.random.default_rng(0)
    data = robot.model.createData()
    for _ in range(5):
        theta = rng.uniform(np.maximum(robot.lower, -3), np.minimum(robot.upper, 3))
        poses, J = terms(theta)
        pin.computeJointJacobians(robot.model, data, robot.configuration(theta))
        pin.updateFramePlacements(robot.model, data)
        for k, arm in enumerate(robot.arms):
            frame = robot.palms[arm].frame_id
            np.testing.assert_allclose(poses[k], data.oMf[frame].homogeneous, atol=1e-12)
            Jp = pin.getFrameJacobian(robot.model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(J[6 * k:6 * k + 3], Jp[:3], atol=1e-9)
            np.testing.assert_allclose(J[6 * k + 3:6 * k + 6], Jp[3:], atol=1e-9)


def test_pose_error_is_the_small_rotation():
    R = pin.exp3(np.array([1e-4, -2e-4, 3e-4]))
    T, T0 = np.eye(4), np.eye(4)
    T[:3, :3] = R
    np.testing.assert_allclose(pose_error(T, T0)[3:], [1e-4, -2e-4, 3e-4], rtol=1e-6)


def test_track_keeps_the_palms_on_their_lines():
    robot = load_robot("baxter")
    terms = PalmPoseTerms(robot)
    start = robot.palm_poses(robot.rest)
    targets = {arm: shifted(T, -0.06 * T[:3, 2]) for arm, T in start.items()}  # both back 6 cm
    path = track(terms, robot.rest, targets)
    assert path.complete and path.fractions[0] == 0.0 and path.fractions[-1] == 1.0
    assert np.all(np.diff(path.fractions) > 0)
    for theta, s in zip(path.thetas, path.fractions, strict=True):
        for arm, T in robot.palm_poses(theta).items():
            expected = shifted(start[arm], -0.06 * s * start[arm][:3, 2])
            assert np.max(np.abs(pose_error(T, expected))) < 10 * TOLERANCE
    assert np.all(path.thetas >= robot.lower) and np.all(path.thetas <= robot.upper)


def test_track_stops_with_a_reason_out_of_reach():
    robot = load_robot("baxter")
    terms = PalmPoseTerms(robot)
    start = robot.palm_poses(robot.rest)
    targets = {arm: shifted(T, [2.0, 0.0, 0.0]) for arm, T in start.items()}  # 2 m forward
    path = track(terms, robot.rest, targets)
    assert not path.complete
    assert "cannot follow the line" in path.reason or "singularity" in path.reason
    assert 0.0 < path.fractions[-1] < 1.0
