"""The face inverse kinematics seed (planner/seeds.py) on Baxter, checked with pinocchio.

Every result is re-measured with pinocchio's forward kinematics (``robot.palm_poses``),
not with the CasADi expressions the IK itself uses. Tolerances: 1e-9 m / 1e-9 on the
palm centres and normals of a converged IK (its own tolerance is 1e-10), 1e-12 on the
agreement of the reported errors with the re-measured ones.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.box import Box
from planner.problem import load_problem
from planner.robot_model import load_robot
from planner.seeds import IKResult, face_ik
from planner.transforms import make_transform

A = 0.06  # palm radius and inset [m] of the built-in Baxter problems


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


def faces_of(problem: str, pair=("+y", "-y")):
    box = load_problem(problem).box
    return box.face(pair[0]), box.face(pair[1])


def measured_errors(robot, faces, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per arm: distance of the palm centre to the face centre, to the inset face rectangle, and |z - n|."""
    poses = robot.palm_poses(theta)
    to_centre, to_rect, normal = [], [], []
    for arm, face in zip(robot.arms, faces, strict=True):
        T, F = poses[arm], face.T_world_face
        local = F[:3, :3].T @ (T[:3, 3] - F[:3, 3])
        half = np.maximum(np.array(face.half_extents) - A, 0.0)
        nearest = np.r_[np.clip(local[:2], -half, half), 0.0]
        to_centre.append(np.linalg.norm(local))
        to_rect.append(np.linalg.norm(local - nearest))
        normal.append(np.linalg.norm(T[:3, 2] - F[:3, 2]))
    return np.array(to_centre), np.array(to_rect), np.array(normal)


def within_limits(robot, theta) -> bool:
    return bool(np.all(theta >= robot.lower) and np.all(theta <= robot.upper))


def test_reachable_face_centres_are_reached_exactly(robot):
    faces = faces_of("baxter_carton")
    ik = face_ik(robot, faces, robot.rest, A)
    assert isinstance(ik, IKResult)
    assert ik.converged and ik.centred
    assert within_limits(robot, ik.theta)
    to_centre, _, normal = measured_errors(robot, faces, ik.theta)
    assert np.all(to_centre <= 1e-9), to_centre
    assert np.all(normal <= 1e-9), normal
    poses = robot.palm_poses(ik.theta)
    for arm, face in zip(robot.arms, faces, strict=True):
        assert poses[arm][:3, 2] @ face.T_world_face[:3, 2] >= 1.0 - 1e-12  # palm normal = inward normal
    assert ik.position_error_m == pytest.approx(to_centre.max(), abs=1e-12)
    assert ik.normal_error == pytest.approx(normal.max(), abs=1e-12)
    assert 1 <= ik.iterations < 30


def test_out_of_reach_returns_unconverged_within_limits(robot):
    faces = faces_of("baxter_out_of_reach")
    ik = face_ik(robot, faces, robot.rest, A, max_iter=25)
    assert not ik.converged and not ik.centred
    assert ik.iterations <= 25  # it stops once no step makes progress towards the faces either
    assert within_limits(robot, ik.theta)
    assert np.all(np.isfinite(ik.theta))
    to_centre, to_rect, normal = measured_errors(robot, faces, ik.theta)
    # The reported distance is to the face centre or, once relaxed, to the inset rectangle.
    assert to_rect.max() - 1e-12 <= ik.position_error_m <= to_centre.max() + 1e-12
    assert ik.position_error_m > 0.5  # the box is 1.8 m away: far out of reach [m]
    assert ik.normal_error == pytest.approx(normal.max(), abs=1e-12)


def test_centres_out_of_reach_settle_on_the_inset_face(robot):
    """At the edge of reach the centres are out of reach, but the inset faces are not."""
    faces = faces_of("baxter_edge_of_reach")
    ik = face_ik(robot, faces, robot.rest, A, max_iter=200)
    assert ik.converged and not ik.centred
    to_centre, to_rect, normal = measured_errors(robot, faces, ik.theta)
    assert np.all(to_rect <= 1e-9) and np.all(normal <= 1e-9)
    assert to_centre.min() > 1e-3  # not at the face centres [m]
    assert within_limits(robot, ik.theta)
    # Without relaxation the same IK keeps aiming at the centres and does not converge.
    strict = face_ik(robot, faces, robot.rest, A, max_iter=60, relax=False)
    assert not strict.converged and not strict.centred
    assert strict.position_error_m == pytest.approx(measured_errors(robot, faces, strict.theta)[0].max(), abs=1e-12)


def test_start_outside_the_limits_is_clipped(robot):
    faces = faces_of("baxter_out_of_reach")
    start = robot.rest.copy()
    start[::2] = robot.upper[::2] + 0.5
    start[1::2] = robot.lower[1::2] - 0.5
    ik = face_ik(robot, faces, start, A, max_iter=5)
    assert within_limits(robot, ik.theta)


def test_deterministic_and_leaves_the_start_alone(robot):
    for problem in ("baxter_carton", "baxter_rotated", "baxter_out_of_reach"):
        faces = faces_of(problem)
        start = robot.rest.copy()
        first = face_ik(robot, faces, start, A)
        second = face_ik(robot, faces, start.copy(), A)
        np.testing.assert_array_equal(start, robot.rest)
        assert first.theta.tobytes() == second.theta.tobytes()  # bitwise
        assert (first.position_error_m, first.normal_error, first.iterations, first.converged, first.centred) == (
            second.position_error_m, second.normal_error, second.iterations, second.converged, second.centred)


def test_offsets_move_the_targets_along_the_face_axes(robot):
    """With in-face offsets the palm centres land on the shifted points (pinocchio re-measure, 1e-9 m)."""
    box = Box((0.30, 0.40, 0.30), make_transform(None, (0.75, 0.0, 0.10)))
    pair = (box.face("+y"), box.face("-y"))
    offsets = ((-0.02, 0.02), (-0.02, -0.02))  # reachable: the palms move towards the robot
    ik = face_ik(robot, pair, robot.rest, 0.06, max_iter=60, offsets_m=offsets)
    assert ik.converged and ik.centred
    poses = robot.palm_poses(ik.theta)
    for arm, face, offset in zip(robot.arms, pair, offsets, strict=True):
        T = face.T_world_face
        expected = T[:3, 3] + T[:3, :3] @ np.r_[offset, 0.0]
        np.testing.assert_allclose(poses[arm][:3, 3], expected, atol=1e-9, rtol=0)
