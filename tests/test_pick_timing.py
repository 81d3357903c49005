"""Tests of planner.pick.timing: toppra along a path, within the limits, the path kept."""

from __future__ import annotations

import numpy as np

from planner.pick.timing import concatenate, time_path, time_segments, within_limits
from planner.pick.trajectory import JointTrajectory, hermite, segment_speed_bound

NAMES = ("a", "b", "c")
VMAX = np.array([1.0, 2.0, 0.5])
AMAX = np.array([2.0, 1.0, 1.0])


def peaks(traj):
    speed = accel = 0.0
    for i in range(len(traj) - 1):
        q0, v0, q1, v1, dt = traj.segment(i)
        speed = max(speed, float(np.max(segment_speed_bound(q0, v0, q1, v1, dt) / VMAX)))
        _, _, a = hermite(q0, v0, q1, v1, dt, np.array([0.0, 1.0]))
        accel = max(accel, float(np.max(np.abs(a) / AMAX)))
    return speed, accel


def test_time_path_is_within_the_limits_from_rest_to_rest():
    s = np.linspace(0.0, 1.0, 30)
    q = np.c_[np.sin(2 * s), s**2, 0.3 * np.cos(3 * s)]
    traj = time_path(NAMES, q, s, VMAX, AMAX)
    np.testing.assert_array_equal(traj.positions, q)  # the waypoints themselves
    assert not traj.velocities[0].any() and not traj.velocities[-1].any()
    speed, accel = peaks(traj)
    assert speed <= 1.0 and accel <= 1.0
    assert speed > 0.5 or accel > 0.5  # and not needlessly slow


def test_a_straight_segment_stays_on_its_line():
    a, b = np.array([0.0, 1.0, -1.0]), np.array([1.0, -0.5, 0.2])
    traj = time_segments(NAMES, np.array([a, b]), VMAX, AMAX)
    q, _ = traj.sample(np.linspace(0.0, traj.duration_s, 500))
    u = (q - a) @ (b - a) / ((b - a) @ (b - a))
    np.testing.assert_allclose(q, a + u[:, None] * (b - a), atol=1e-12)
    assert u.min() >= -1e-12 and u.max() <= 1.0 + 1e-12


def test_within_limits_scales_time_and_keeps_the_curve():
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0, 0.3, (6, 3)), axis=0)
    v = rng.normal(0, 3.0, (6, 3))
    v[0] = v[-1] = 0.0
    fast = JointTrajectory.from_seconds(NAMES, np.linspace(0, 0.5, 6), q, v)
    slow = within_limits(fast, VMAX, AMAX)
    assert slow.duration_s > fast.duration_s
    speed, accel = peaks(slow)
    assert speed <= 1.0 and accel <= 1.0
    u = np.linspace(0, 1, 11)
    for i in range(5):  # the same curve in space, segment by segment
        np.testing.assert_allclose(hermite(*fast.segment(i), u)[0], hermite(*slow.segment(i), u)[0], atol=1e-6)


def test_concatenate_joins_end_to_start():
    a = time_segments(NAMES, np.array([[0.0, 0, 0], [1.0, 0, 0]]), VMAX, AMAX)
    b = time_segments(NAMES, np.array([[1.0, 0, 0], [1.0, 1.0, 0]]), VMAX, AMAX)
    both = concatenate([a, b])
    assert len(both) == len(a) + len(b) - 1
    assert both.duration_s == a.duration_s + b.duration_s
    np.testing.assert_array_equal(both.end, b.end)
