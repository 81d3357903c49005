"""Tests of planner.geometry.cones: the friction cone as a finite solid (ERRATA formulas:
apex c + (a/mu) n, axis n, half-angle atan(mu)); tolerances as stated, 1e-12 where exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from palm_scenes import MU, A, facing_palms, rim

from planner.exceptions import InputError
from planner.geometry.cones import frame_with_z, friction_cone
from planner.transforms import pose_from_xyz_rpy


@pytest.mark.parametrize("grasp", ["outside-in", "inside-out"])
def test_friction_cone_matches_errata(grasp):
    rng = np.random.default_rng(5)
    for _ in range(20):
        T = pose_from_xyz_rpy(rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3))
        Q = pose_from_xyz_rpy(rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3))
        a, mu = rng.uniform(0.01, 0.2), rng.uniform(0.2, 2.0)
        cone = friction_cone(T, a, mu, reach=Q, grasp=grasp)
        s = 1.0 if grasp == "outside-in" else -1.0
        np.testing.assert_allclose(cone.apex, T[:3, 3] + s * (a / mu) * T[:3, 2], atol=1e-12)
        np.testing.assert_allclose(cone.axis, s * T[:3, 2], atol=1e-12)
        assert cone.half_angle == pytest.approx(math.atan(mu), abs=1e-15)
        assert cone.base_radius == pytest.approx(cone.length * mu, rel=1e-12)
        np.testing.assert_allclose(cone.T_world_cone[:3, 3], cone.apex, atol=1e-12)
        np.testing.assert_allclose(cone.T_world_cone[:3, 2], cone.axis, atol=1e-12)
        R = cone.T_world_cone[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        # Long enough to pass the other palm: every rim point lies below the base, by >= a.
        heights = (rim(Q, a) - cone.apex) @ cone.axis
        assert cone.length >= heights.max() + a - 1e-9
        assert cone.length >= a


def test_friction_cone_reach_point_and_nothing():
    T1, _ = facing_palms()
    bare = friction_cone(T1, A, MU)
    assert bare.length == pytest.approx(A)
    far = friction_cone(T1, A, MU, reach=[0.0, 2.0, 0.5])
    h = 2.0 - (-0.2 + A / MU)
    assert far.length == pytest.approx(h + max(A, 0.1 * h))


def test_friction_cone_errors():
    T1, _ = facing_palms()
    with pytest.raises(InputError, match="reach"):
        friction_cone(T1, A, MU, reach=[1.0, 2.0])


unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(axis=st.tuples(unit, unit, unit).filter(lambda v: np.linalg.norm(v) > 1e-3),
       hint=st.one_of(st.none(), st.tuples(unit, unit, unit)))
def test_frame_with_z_is_a_rotation_onto_the_axis(axis, hint):
    """A proper rotation (1e-12) whose z is the unit axis and whose x is the hint made
    orthogonal to it (1e-12), for hints at least 1e-3 off the axis's line (the fallback
    for parallel hints is the next test)."""
    z = np.array(axis) / np.linalg.norm(axis)
    h = np.array([1.0, 0.0, 0.0]) if hint is None else np.array(hint)
    h_perp = h - (h @ z) * z
    assume(np.linalg.norm(h_perp) > 1e-3)
    R = frame_with_z(np.array(axis), None if hint is None else np.array(hint))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(R[:, 2], z, atol=1e-12)
    np.testing.assert_allclose(R[:, 0], h_perp / np.linalg.norm(h_perp), atol=1e-12)


def test_frame_with_z_hint_along_the_axis():
    """A hint parallel to the axis falls back to world y (axis near world x) or world x."""
    R = frame_with_z(np.array([2.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(R, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], atol=1e-15)
    R = frame_with_z(np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 3.0]))
    np.testing.assert_allclose(R[:, 0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-15)
