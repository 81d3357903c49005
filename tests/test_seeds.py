"""The face inverse kinematics seed (planner/seeds.py) on Baxter, checked with pinocchio.

Every result is re-measured with pinocchio's forward kinematics (``robot.palm_poses``),
not with the CasADi expressions the IK itself uses. Tolerances: 1e-9 m / 1e-9 on the
palm centres and normals of a converged IK (its own tolerance is 1e-10), 1e-12 on the
agreement of the reported errors with the re-measured ones.

On all three built-in robots the CasADi iteration (``robot.face_ik_step``) is compared
with :func:`reference_face_ik`, the numpy implementation it replaced, fed with pinocchio's
kinematics and Jacobians (themselves checked by finite differences): one step to 1e-10 rad,
whole converging runs to 1e-8 rad. Runs that do not converge are compared over two steps
only (1e-8 rad): there the iteration amplifies rounding (a one-ulp change of the start moves
the numpy implementation's own result by ~1e-6 rad on typical out-of-reach candidates).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planner.box import Box, Face
from planner.problem import load_problem
from planner.robot_model import load_robot
from planner.seeds import IKResult, _parameters, face_ik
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


# The reference: face_ik as it was in numpy, on pinocchio's kinematics.

ROBOTS = ("baxter", "dual_ur5", "dual_panda")


@pytest.fixture(scope="module", params=ROBOTS)
def any_robot(request):
    return load_robot(request.param)


def reference_terms(robot, theta) -> list[np.ndarray]:
    """Per arm: palm centre c, normal z and their Jacobians dc/dtheta, dz/dtheta (pinocchio)."""
    q = robot.configuration(theta)
    data = pin.Data(robot.model)
    pin.framesForwardKinematics(robot.model, data, q)
    pin.computeJointJacobians(robot.model, data, q)
    terms = []
    for arm in robot.arms:
        fid = robot.palms[arm].frame_id
        T = data.oMf[fid].homogeneous
        J = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        z = T[:3, 2]
        terms += [T[:3, 3], z, J[:3], np.cross(J[3:].T, z).T]  # dz/dtheta_i = omega_i x z
    return terms


def reference_residual(robot, faces, theta, inset, offsets, relaxed):
    """r, J, pos_err, nrm_err of the old numpy face_ik."""
    c0, z0, dc0, dz0, c1, z1, dc1, dz1 = reference_terms(robot, theta)
    R = [f.T_world_face[:3, :3] for f in faces]
    origin = [f.T_world_face[:3, 3] for f in faces]
    half = [np.maximum(np.array(f.half_extents) - inset, 0.0) for f in faces]
    centres = np.concatenate([c0, c1])
    if relaxed:
        target = np.concatenate([o + Rk[:, :2] @ np.clip((Rk.T @ (c - o))[:2], -h, h)
                                 for o, Rk, h, c in zip(origin, R, half, (c0, c1), strict=True)])
    else:
        target = np.concatenate([o + Rk @ np.r_[offset, 0.0] for o, Rk, offset in zip(origin, R, offsets, strict=True)])
    dp = centres - target
    dz = np.concatenate([z0, z1]) - np.concatenate([Rk[:, 2] for Rk in R])
    r = np.concatenate([dp[:3], dz[:3], dp[3:], dz[3:]])
    J = np.concatenate([dc0, dz0, dc1, dz1])
    return r, J, math.sqrt(max(dp[:3] @ dp[:3], dp[3:] @ dp[3:])), math.sqrt(max(dz[:3] @ dz[:3], dz[3:] @ dz[3:]))


def reference_step(robot, theta, r, J, lam, max_step_rad):
    step = -J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(12), r)
    norm = math.sqrt(step @ step)
    if norm > max_step_rad:
        step *= max_step_rad / norm
    return np.clip(theta + step, robot.lower, robot.upper)


def reference_face_ik(robot, faces, theta_start, inset, *, max_iter=30, tolerance=1e-10, damping=1e-3,
                      max_step_rad=1.0, relax=True, offsets_m=None) -> IKResult:
    """face_ik's Levenberg-Marquardt iteration as the numpy implementation did it."""
    offsets = ((0.0, 0.0), (0.0, 0.0)) if offsets_m is None else offsets_m
    theta = np.clip(np.asarray(theta_start, dtype=float).copy(), robot.lower, robot.upper)
    relaxed = False
    r, J, pos_err, nrm_err = reference_residual(robot, faces, theta, inset, offsets, relaxed)
    cost, lam, stalled, iterations = float(r @ r), damping, 0, 0
    for iterations in range(1, max_iter + 1):  # noqa: B007
        if pos_err < tolerance and nrm_err < tolerance:
            break
        candidate = reference_step(robot, theta, r, J, lam, max_step_rad)
        r_new, J_new, p_new, n_new = reference_residual(robot, faces, candidate, inset, offsets, relaxed)
        cost_new = float(r_new @ r_new)
        if cost_new < cost:
            stalled = 0 if cost_new < 0.9 * cost else stalled + 1
            theta, r, J, pos_err, nrm_err, cost = candidate, r_new, J_new, p_new, n_new, cost_new
            lam = max(lam * 0.3, 1e-7)
        else:
            stalled += 1
            lam = min(lam * 10.0, 1e2)
        if relaxed and stalled >= 5:
            break
        if relax and stalled >= 3 and not relaxed:
            relaxed = True
            r, J, pos_err, nrm_err = reference_residual(robot, faces, theta, inset, offsets, relaxed)
            cost, lam, stalled = float(r @ r), damping, 0
    converged = bool(pos_err < tolerance and nrm_err < tolerance)
    return IKResult(theta=theta, position_error_m=pos_err, normal_error=nrm_err, iterations=iterations,
                    converged=converged, centred=converged and not relaxed)


def random_theta(robot, rng) -> np.ndarray:
    """Joint vector drawn inside the limits, 0.1 rad away from them."""
    return rng.uniform(robot.lower + 0.1, robot.upper - 0.1)


def faces_at_palms(robot, theta, rng, shift_m=0.0) -> tuple[Face, Face]:
    """Faces whose centres and inward normals are the palms' at theta (spun about the normal, and
    moved shift_m along it: out of reach when large); half extents 0.05..0.2 m."""
    faces = []
    for arm, T in robot.palm_poses(theta).items():
        F = T @ make_transform(pin.utils.rpyToMatrix(0.0, 0.0, rng.uniform(-np.pi, np.pi)), (0.0, 0.0, shift_m))
        faces.append(Face(f"palm_{arm}", F, tuple(rng.uniform(0.05, 0.2, 2)), 0.3))
    return faces[0], faces[1]


def test_reference_jacobians_match_finite_differences(any_robot):
    """The reference's dc/dtheta and dz/dtheta (pinocchio) against central differences (h = 1e-6, 1e-7)."""
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(3):
        theta = random_theta(any_robot, rng)
        terms = reference_terms(any_robot, theta)
        for k in range(any_robot.nv):
            e = np.zeros(any_robot.nv)
            e[k] = h
            plus, minus = reference_terms(any_robot, theta + e), reference_terms(any_robot, theta - e)
            for value, jacobian in ((0, 2), (1, 3), (4, 6), (5, 7)):
                fd = (plus[value] - minus[value]) / (2 * h)
                np.testing.assert_allclose(terms[jacobian][:, k], fd, atol=1e-7, rtol=0)


@pytest.mark.parametrize("relaxed", [False, True])
@pytest.mark.parametrize("lam", [1e-3, 0.1, 10.0])
def test_one_step_matches_the_reference(any_robot, relaxed, lam):
    """robot.face_ik_step: |r|^2, the errors and the clipped, bounded step equal the numpy reference's
    (1e-12 on the residual terms) at random postures, faces and offsets; the step to within what two
    backward-stable solves of ``(J J^T + lam^2 I) y = r`` may differ by, ``eps cond |step|`` (the step's
    Cholesky against numpy's LU: with lam = 1e-3 the system's condition number reaches 3e6, and the two
    steps differed by up to 1.1e-10 rad, 3 % of that bound, with numpy 2.4; a wrong step differs by its
    own size, 1e-2 to 1 rad)."""
    robot = any_robot
    rng = np.random.default_rng(11)
    nv = robot.nv
    for trial in range(8):
        theta = random_theta(robot, rng)
        faces = faces_at_palms(robot, random_theta(robot, rng), rng, shift_m=rng.uniform(-0.3, 0.3))
        offsets = tuple(tuple(rng.uniform(-0.05, 0.05, 2)) for _ in range(2))
        max_step = (0.05, 1.0)[trial % 2]  # the bound binds, or mostly not
        x = np.concatenate([theta, _parameters(faces, 0.06, lam, max_step, offsets)])
        x[nv + 40] = float(relaxed)
        out = robot.face_ik_step(x)[0][:, 0]
        r, J, pos_err, nrm_err = reference_residual(robot, faces, theta, 0.06, offsets, relaxed)
        np.testing.assert_allclose(out[:3], [r @ r, pos_err, nrm_err], atol=1e-12, rtol=1e-12)
        A = J @ J.T + lam**2 * np.eye(r.size)
        step = J.T @ np.linalg.solve(A, r)
        bound = np.finfo(float).eps * np.linalg.cond(A) * np.linalg.norm(step)
        np.testing.assert_allclose(out[3:], reference_step(robot, theta, r, J, lam, max_step),
                                   atol=max(bound, 1e-12), rtol=0)


def test_converging_runs_match_the_reference(any_robot):
    """Whole runs from perturbed postures onto reachable faces: the same iterations and flags, errors
    to the IK's tolerance (1e-10), theta to 1e-8 rad (most runs agree to 1e-11; one of 36 runs of
    13 iterations to 2e-9)."""
    robot = any_robot
    rng = np.random.default_rng(3)
    compared = 0
    for _ in range(12):
        goal = random_theta(robot, rng)
        faces = faces_at_palms(robot, goal, rng)
        start = goal + rng.normal(0.0, 0.15, robot.nv)
        new, old = face_ik(robot, faces, start, 0.06), reference_face_ik(robot, faces, start, 0.06)
        assert (new.iterations, new.converged, new.centred) == (old.iterations, old.converged, old.centred)
        np.testing.assert_allclose(new.theta, old.theta, atol=1e-8, rtol=0)
        assert new.position_error_m == pytest.approx(old.position_error_m, abs=1e-10)
        assert new.normal_error == pytest.approx(old.normal_error, abs=1e-10)
        compared += new.converged
    assert compared >= 8  # most of these runs converge


def test_first_steps_of_out_of_reach_runs_match_the_reference(any_robot):
    """Faces 0.5 m beyond the palms: two iterations agree to 1e-8 rad. With lambda = 1e-3 and the palms
    stretched towards far targets, J J^T + lambda^2 I is ill-conditioned and each step amplifies
    rounding about tenfold (one: ~1e-10 rad, two: ~3e-9, three: ~3e-8)."""
    robot = any_robot
    rng = np.random.default_rng(5)
    for _ in range(6):
        faces = faces_at_palms(robot, random_theta(robot, rng), rng, shift_m=-0.5)
        start = random_theta(robot, rng)
        new = face_ik(robot, faces, start, 0.06, max_iter=2)
        old = reference_face_ik(robot, faces, start, 0.06, max_iter=2)
        assert (new.iterations, new.converged) == (old.iterations, old.converged)
        np.testing.assert_allclose(new.theta, old.theta, atol=1e-8, rtol=0)
