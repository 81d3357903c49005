"""Tests of planner.pick.trajectory: the ROS-shaped trajectory and the cubic curve between its points."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import InputError
from planner.pick.trajectory import NS_PER_S, JointTrajectory, hermite, segment_speed_bound

NAMES = ("a", "b", "c")


def random_trajectory(seed: int = 0, n: int = 6) -> JointTrajectory:
    rng = np.random.default_rng(seed)
    times = np.r_[0.0, np.cumsum(rng.uniform(0.05, 0.4, n - 1))]
    return JointTrajectory.from_seconds(NAMES, times, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))


def test_hermite_matches_its_ends_and_is_a_cubic():
    rng = np.random.default_rng(1)
    q0, v0, q1, v1 = rng.normal(size=(4, 3))
    dt = 0.3
    q, v, a = hermite(q0, v0, q1, v1, dt, np.array([0.0, 1.0]))
    np.testing.assert_allclose(q, [q0, q1], atol=1e-15)
    np.testing.assert_allclose(v, [v0, v1], atol=1e-14)
    u = np.linspace(0, 1, 101)
    q, v, a = hermite(q0, v0, q1, v1, dt, u)
    np.testing.assert_allclose(np.gradient(q, u * dt, axis=0)[1:-1], v[1:-1], atol=2e-3)  # v is dq/dt
    assert np.allclose(np.diff(a, 2, axis=0), 0.0, atol=1e-9)  # a cubic's acceleration is linear


def test_segment_speed_bound_is_the_exact_largest_speed():
    rng = np.random.default_rng(2)
    for _ in range(50):
        q0, v0, q1, v1 = rng.normal(size=(4, 3))
        dt = rng.uniform(0.05, 1.0)
        _, v, _ = hermite(q0, v0, q1, v1, dt, np.linspace(0, 1, 20001))
        np.testing.assert_allclose(segment_speed_bound(q0, v0, q1, v1, dt), np.abs(v).max(axis=0), rtol=1e-6)


def test_to_dict_from_dict_round_trip_is_exact():
    traj = random_trajectory()
    data = json.loads(json.dumps(traj.to_dict()))
    back = JointTrajectory.from_dict(data)
    assert back.joint_names == traj.joint_names
    np.testing.assert_array_equal(back.times_ns, traj.times_ns)
    np.testing.assert_array_equal(back.positions, traj.positions)
    np.testing.assert_array_equal(back.velocities, traj.velocities)
    point = data["points"][3]
    assert point["time_from_start"]["sec"] * NS_PER_S + point["time_from_start"]["nanosec"] == traj.times_ns[3]
    assert point["accelerations"] == [] and point["effort"] == []


def test_sample_follows_the_curve_and_clamps():
    traj = random_trajectory(3)
    q, v = traj.sample(traj.times_s)
    np.testing.assert_allclose(q, traj.positions, atol=1e-12)
    np.testing.assert_allclose(v, traj.velocities, atol=1e-9)
    q, _ = traj.sample([-1.0, traj.duration_s + 1.0])
    np.testing.assert_allclose(q, [traj.start, traj.end], atol=1e-12)


def test_hold_is_still():
    held = JointTrajectory.hold(NAMES, [1.0, 2.0, 3.0], 0.5)
    assert len(held) == 2 and held.duration_s == 0.5 and not held.velocities.any()
    assert len(JointTrajectory.hold(NAMES, [1.0, 2.0, 3.0], 0.0)) == 1


@pytest.mark.parametrize("change, match", [
    (dict(times_ns=np.array([0, 5, 5])), "strictly increase"),
    (dict(times_ns=np.array([1, 5, 9])), "start at 0"),
    (dict(positions=np.zeros((3, 2))), "points"),
    (dict(velocities=np.full((3, 3), np.nan)), "finite"),
    (dict(joint_names=("a", "a", "c")), "joint_names"),
])
def test_malformed_trajectories_are_refused(change, match):
    base = dict(joint_names=NAMES, times_ns=np.array([0, 5, 9]), positions=np.zeros((3, 3)),
                velocities=np.zeros((3, 3)))
    with pytest.raises(InputError, match=match):
        JointTrajectory(**{**base, **change})


def test_from_dict_names_the_bad_field():
    with pytest.raises(InputError, match=r"stages\.1"):
        JointTrajectory.from_dict({"joint_names": ["a"], "points": [{"positions": [0.0]}]}, where="stages.1")
