"""Tests of planner.kinematics against pinocchio's own numerics.

Independent references: ``pin.framesForwardKinematics`` (poses), ``pin.computeFrameJacobian``
in ``LOCAL_WORLD_ALIGNED`` (Jacobians), central finite differences of the CasADi
Function itself, and ``pin.integrate`` / ``pin.difference`` from the neutral
configuration (the joint-vector <-> configuration mapping).

Tolerances: poses 1e-12 (absolute, on every entry of the 4x4 matrices; the models are
metre-sized), analytic Jacobians 1e-10, finite differences 1e-7 (step 1e-6: truncation
~1e-12, rounding ~1e-10).
"""

from __future__ import annotations

import gc
import importlib.metadata
import importlib.util
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from planner.exceptions import InputError, RobotError
from planner.kinematics import (
    FramePoseEvaluator,
    angles_from_configuration,
    build_frame_kinematics,
    configuration_from_angles,
    configuration_map,
    frame_expressions,
    frame_jacobian_expressions,
    frame_pose_expressions,
    supported_joint_types,
)

POSE_TOL = 1e-12
JACOBIAN_TOL = 1e-10
FD_TOL = 1e-7
FD_STEP = 1e-6
N_CONFIGS = 1000
N_JACOBIAN_CONFIGS = 20
SEED = 20261213

UNBOUNDED = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


# --------------------------------------------------------------------------------------
# Models


def _erd_robots():
    return importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")


def _urdf_model(relative: str, *, mimic: bool = False) -> pin.Model:
    return pin.buildModelFromUrdf(str(_erd_robots() / relative), mimic=mimic)


def _lock(model: pin.Model, joint_names: list[str]) -> pin.Model:
    q_ref = pin.neutral(model)
    ids = [model.getJointId(n) for n in joint_names]
    assert all(i < model.njoints for i in ids), joint_names
    for i in ids:  # lock at a non-zero value so the folded constants matter
        j = model.joints[i]
        q_ref[j.idx_q] = 0.5 * (model.lowerPositionLimit[j.idx_q] + model.upperPositionLimit[j.idx_q]) + 0.001
    return pin.buildReducedModel(model, ids, q_ref)


def _baxter_arms() -> pin.Model:
    model = _urdf_model("baxter_description/urdf/baxter.urdf")
    locked = ["head_pan"] + [f"{s}_gripper_{f}_finger_joint" for s in "lr" for f in "lr"]
    return _lock(model, locked)


def _ur5() -> pin.Model:
    return _urdf_model("ur_description/urdf/ur5_robot.urdf")


def _panda_arm() -> pin.Model:
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    return _lock(_urdf_model("panda_description/urdf/panda.urdf"), fingers)


def _panda_mimic() -> pin.Model:
    return _urdf_model("panda_description/urdf/panda.urdf", mimic=True)


def _baxter_mimic() -> pin.Model:
    return _urdf_model("baxter_description/urdf/baxter.urdf", mimic=True)


def _random_se3(rng: np.random.Generator) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(scale=0.3, size=3))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _synthetic_chain(seed: int = SEED) -> pin.Model:
    """Every supported joint type built with addJoint, in a tree with two branches."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.name = "synthetic"
    joints = [
        pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ(),
        pin.JointModelRevoluteUnaligned(_unit(rng)),
        pin.JointModelRUBX(), pin.JointModelRUBY(), pin.JointModelRUBZ(),
        pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ(),
        pin.JointModelPrismaticUnaligned(_unit(rng)),
    ]
    parent = 0
    for k, joint in enumerate(joints):
        if k == 6:  # second branch off the first joint
            parent = 1
        name = f"j{k}_{joint.shortname()}"
        parent = model.addJoint(parent, joint, _random_se3(rng), name)
        model.addFrame(pin.Frame(f"f{k}", parent, _random_se3(rng), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("f_universe", 0, _random_se3(rng), pin.FrameType.OP_FRAME))
    return model


URDF_UNALIGNED = """<robot name="unaligned">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/><link name="tip"/>
  <joint name="cont_unaligned" type="continuous"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="rev_minus_z" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.3 -0.1 0.2" rpy="-0.4 0.1 1.2"/><axis xyz="0 0 -1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="prism_unaligned" type="prismatic"><parent link="c"/><child link="d"/>
    <origin xyz="0 0.1 0" rpy="0.3 0 0"/><axis xyz="0.48 0.6 0.64"/>
    <limit lower="-0.2" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="mimic_rev" type="revolute"><parent link="d"/><child link="e"/>
    <origin xyz="0.2 0 0.1" rpy="0 0.5 0"/><axis xyz="0.36 0.48 0.8"/>
    <mimic joint="rev_minus_z" multiplier="-1.7" offset="0.25"/>
    <limit lower="-9" upper="9" effort="1" velocity="1"/></joint>
  <joint name="mimic_prism" type="prismatic"><parent link="e"/><child link="tip"/>
    <origin xyz="0.0 0.1 0.1" rpy="0.2 0 0.1"/><axis xyz="0 1 0"/>
    <mimic joint="prism_unaligned" multiplier="2.5" offset="-0.05"/>
    <limit lower="-9" upper="9" effort="1" velocity="1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="tip"/><child link="tool"/>
    <origin xyz="0.05 0 0.02" rpy="0 0 0.7"/></joint>
  <link name="tool"/>
</robot>"""


def _urdf_unaligned(mimic: bool) -> pin.Model:
    return pin.buildModelFromXML(URDF_UNALIGNED, mimic=mimic)


MODELS = {
    "baxter_arms": _baxter_arms,
    "ur5": _ur5,
    "panda_arm": _panda_arm,
    "panda_mimic": _panda_mimic,
    "baxter_mimic": _baxter_mimic,
    "synthetic": _synthetic_chain,
    "urdf_unaligned": lambda: _urdf_unaligned(False),
    "urdf_unaligned_mimic": lambda: _urdf_unaligned(True),
}

SETUPS = ("baxter", "dual_ur5", "dual_panda")


def _setup_model(name: str) -> pin.Model:
    if importlib.util.find_spec("planner.robot_model") is None:
        pytest.skip("planner.robot_model (robot setups) is not available yet")
    from planner.robot_model import load_robot

    return load_robot(name).model


# --------------------------------------------------------------------------------------
# Helpers


def _sample_theta(model: pin.Model, rng: np.random.Generator, n: int) -> np.ndarray:
    """n x nv joint vectors: uniform within the limits; continuous joints over [-4 pi, 4 pi]."""
    theta = np.zeros((n, model.nv))
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nv == 0:  # mimic
            continue
        if joint.shortname() in UNBOUNDED:
            lo, hi = -4 * np.pi, 4 * np.pi
        else:
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            default = 0.5 if joint.shortname() in PRISMATIC else np.pi
            lo = lo if np.isfinite(lo) and lo > -1e10 else -default
            hi = hi if np.isfinite(hi) and hi < 1e10 else default
        theta[:, joint.idx_v] = rng.uniform(lo, hi, size=n)
    return theta


def _all_frames(model: pin.Model) -> list[int]:
    return list(range(model.nframes))


def _symbolic_poses(model: pin.Model, fids: list[int], theta: np.ndarray) -> np.ndarray:
    """(n, nframes, 4, 4) through Function.map (one vectorized call)."""
    f = build_frame_kinematics(model, fids)
    out = f.map(theta.shape[0])(theta.T)
    out = [out] if len(fids) == 1 else out
    # Each output is 4 x (4 n): column block i is configuration i.
    return np.stack([np.asarray(o).reshape(4, theta.shape[0], 4).transpose(1, 0, 2)
                     for o in out], axis=1)


def _pinocchio_poses(model: pin.Model, fids: list[int], theta: np.ndarray) -> np.ndarray:
    data = model.createData()
    poses = np.empty((theta.shape[0], len(fids), 4, 4))
    for i, th in enumerate(theta):
        pin.framesForwardKinematics(model, data, configuration_from_angles(model, th))
        for k, fid in enumerate(fids):
            poses[i, k] = data.oMf[fid].homogeneous
    return poses


def _jacobian_function(model: pin.Model, fids: list[int]) -> ca.Function:
    """theta -> per frame (d p / d theta, omega) with dR / d theta_k = [omega_k]x R."""
    theta = ca.SX.sym("theta", model.nv)
    outs = []
    for T in frame_pose_expressions(model, fids, theta):
        R, p = T[0:3, 0:3], T[0:3, 3]
        outs.append(ca.jacobian(p, theta))
        dR = ca.jacobian(ca.vec(R), theta)  # rows: column-major entries of R
        omega = []
        for k in range(model.nv):
            W = ca.mtimes(ca.reshape(dR[:, k], 3, 3), R.T)
            omega.append(ca.vertcat(W[2, 1], W[0, 2], W[1, 0]))
        outs.append(ca.horzcat(*omega) if omega else ca.SX(3, 0))
    return ca.Function("frame_jacobians", [theta], outs)


# --------------------------------------------------------------------------------------
# Forward kinematics against pinocchio


def _check_poses(model: pin.Model, n: int, seed: int = SEED) -> None:
    rng = np.random.default_rng(seed)
    theta = _sample_theta(model, rng, n)
    fids = _all_frames(model)
    err = np.abs(_symbolic_poses(model, fids, theta) - _pinocchio_poses(model, fids, theta))
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() < POSE_TOL, f"max error {err.max():.3g} at frame {model.frames[fids[worst[1]]].name}"


@pytest.mark.parametrize("name", list(MODELS))
def test_poses_match_pinocchio_on_urdf_and_synthetic_models(name):
    _check_poses(MODELS[name](), N_CONFIGS)


@pytest.mark.parametrize("name", SETUPS)
def test_poses_match_pinocchio_on_builtin_setups(name):
    _check_poses(_setup_model(name), N_CONFIGS)


def test_continuous_joints_beyond_two_pi():
    model = _synthetic_chain()
    rng = np.random.default_rng(SEED + 1)
    theta = _sample_theta(model, rng, 200)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.shortname() in UNBOUNDED:
            theta[:, joint.idx_v] = rng.choice([-1, 1], 200) * rng.uniform(2 * np.pi, 20 * np.pi, 200)
    fids = _all_frames(model)
    err = np.abs(_symbolic_poses(model, fids, theta) - _pinocchio_poses(model, fids, theta)).max()
    assert err < POSE_TOL


def test_supported_types_are_all_exercised():
    seen = set()
    for build in (_synthetic_chain, lambda: _urdf_unaligned(True)):
        model = build()
        seen |= {model.joints[j].shortname() for j in range(1, model.njoints)}
    assert set(supported_joint_types()) <= seen


def test_urdf_minus_z_axis_is_unaligned_with_negative_sign():
    # Guards the sign convention: URDF axis "0 0 -1" rotates the other way from RZ.
    model = _urdf_unaligned(False)
    joint = model.joints[model.getJointId("rev_minus_z")]
    assert joint.shortname() == "JointModelRevoluteUnaligned"
    np.testing.assert_array_equal(joint.extract().axis, [0.0, 0.0, -1.0])
    fid = model.getFrameId("c")
    theta = np.zeros(model.nv)
    theta[joint.idx_v] = 0.3
    T = np.asarray(build_frame_kinematics(model, [fid])(theta))
    T0 = np.asarray(build_frame_kinematics(model, [fid])(np.zeros(model.nv)))
    R_rel = T0[:3, :3].T @ T[:3, :3]
    np.testing.assert_allclose(R_rel, pin.utils.rotate("z", -0.3), atol=1e-14)


def test_output_names_and_shapes():
    model = _ur5()
    fids = [model.getFrameId("tool0"), model.getFrameId("wrist_1_link")]
    f = build_frame_kinematics(model, fids, name="ur5_fk")
    assert f.name() == "ur5_fk"
    assert f.name_in() == ["theta"]
    assert f.name_out() == ["T_0", "T_1"]
    assert f.size_in(0) == (model.nv, 1)
    assert all(f.size_out(k) == (4, 4) for k in range(2))
    assert f.is_a("SXFunction")


def test_frames_not_depending_on_a_joint_have_zero_columns():
    model = _baxter_arms()
    f = build_frame_kinematics(model, [model.getFrameId("left_gripper")])
    theta = ca.SX.sym("theta", model.nv)
    J = ca.jacobian(ca.vec(f(theta)), theta)
    right = [model.joints[model.getJointId(n)].idx_v for n in model.names if n.startswith("right_")]
    assert len(right) == 7
    assert all(J[:, v].nnz() == 0 for v in right)


def test_expressions_are_compact():
    # One cos and one sin per revolute joint, whatever the number of frames.
    model = _baxter_arms()
    f = build_frame_kinematics(model, _all_frames(model))
    ops = [f.instruction_id(k) for k in range(f.n_instructions())]
    assert ops.count(ca.OP_COS) == 14
    assert ops.count(ca.OP_SIN) == 14


# --------------------------------------------------------------------------------------
# Jacobians


def _check_jacobians(model: pin.Model, fids: list[int], seed: int = SEED) -> None:
    rng = np.random.default_rng(seed)
    jac = _jacobian_function(model, fids)
    data = model.createData()
    for th in _sample_theta(model, rng, N_JACOBIAN_CONFIGS):
        q = configuration_from_angles(model, th)
        out = jac(th)
        out = [out] if not isinstance(out, tuple | list) else out
        for k, fid in enumerate(fids):
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(np.asarray(out[2 * k]), J[:3], atol=JACOBIAN_TOL, rtol=0)
            np.testing.assert_allclose(np.asarray(out[2 * k + 1]), J[3:], atol=JACOBIAN_TOL, rtol=0)


@pytest.mark.parametrize("name", ["baxter_arms", "ur5", "panda_arm", "synthetic", "urdf_unaligned"])
def test_jacobians_match_pinocchio(name):
    model = MODELS[name]()
    step = max(1, model.nframes // 12)
    _check_jacobians(model, [*_all_frames(model)[::step], model.nframes - 1])


@pytest.mark.parametrize("name", SETUPS)
def test_jacobians_match_pinocchio_on_builtin_setups(name):
    model = _setup_model(name)
    step = max(1, model.nframes // 12)
    _check_jacobians(model, [*_all_frames(model)[::step], model.nframes - 1])


@pytest.mark.parametrize("name", ["panda_mimic", "urdf_unaligned_mimic"])
def test_jacobians_with_mimic_joints_match_finite_differences_and_pinocchio(name):
    model = MODELS[name]()
    fids = [model.nframes - 1]
    _check_jacobians(model, fids)


@pytest.mark.parametrize("name", ["baxter_arms", "synthetic", "urdf_unaligned_mimic"])
def test_jacobians_match_central_finite_differences(name):
    model = MODELS[name]()
    fids = _all_frames(model)[:: max(1, model.nframes // 6)]
    f = build_frame_kinematics(model, fids)
    theta = ca.SX.sym("theta", model.nv)
    J_fun = ca.Function("J", [theta], [ca.jacobian(ca.vertcat(*[ca.vec(T) for T in f.call([theta])]), theta)])
    stacked = ca.Function("s", [theta], [ca.vertcat(*[ca.vec(T) for T in f.call([theta])])])
    rng = np.random.default_rng(SEED + 2)
    for th in _sample_theta(model, rng, 5):
        J = np.asarray(J_fun(th))
        E = np.eye(model.nv) * FD_STEP
        fd = np.column_stack([
            (np.asarray(stacked(th + E[:, k])) - np.asarray(stacked(th - E[:, k]))).ravel() / (2 * FD_STEP)
            for k in range(model.nv)])
        np.testing.assert_allclose(J, fd, atol=FD_TOL, rtol=0)


def _geometric_jacobians(model: pin.Model, fids: list[int]) -> ca.Function:
    theta = ca.SX.sym("theta", model.nv)
    outs = []
    for T, J_linear, J_angular in frame_jacobian_expressions(model, fids, theta):
        outs += [T, J_linear, J_angular]
    return ca.Function("geometric", [theta], outs)


@pytest.mark.parametrize("name", [*MODELS, *SETUPS])
def test_geometric_jacobians_match_pinocchio(name):
    """frame_jacobian_expressions (built from the joints' axes and origins, not by differentiation) against
    pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian on every model: the URDF and synthetic ones with every
    supported joint type, the mimic ones, the built-in setups; its poses are frame_pose_expressions' to the
    bit."""
    model = MODELS[name]() if name in MODELS else _setup_model(name)
    fids = [*_all_frames(model)[::max(1, model.nframes // 12)], model.nframes - 1]
    f = _geometric_jacobians(model, fids)
    poses = build_frame_kinematics(model, fids)
    data = model.createData()
    rng = np.random.default_rng(SEED + 5)
    for th in _sample_theta(model, rng, N_JACOBIAN_CONFIGS):
        q = configuration_from_angles(model, th)
        out = f(th)
        expected = poses(th)
        expected = [expected] if len(fids) == 1 else expected
        for k, fid in enumerate(fids):
            assert np.array_equal(np.asarray(out[3 * k]), np.asarray(expected[k]))
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(np.asarray(out[3 * k + 1]), J[:3], atol=JACOBIAN_TOL, rtol=0)
            np.testing.assert_allclose(np.asarray(out[3 * k + 2]), J[3:], atol=JACOBIAN_TOL, rtol=0)


def test_geometric_jacobians_are_cheaper_than_differentiating_the_pose():
    """On Baxter's two palm frames the geometric Jacobian needs fewer SX instructions than ca.jacobian of
    the palm centres and normals (what robot.face_ik_step used before): 985 against 2334 with the poses."""
    _setup_model("baxter")  # (skips without the robot setups)
    from planner.robot_model import load_robot

    robot = load_robot("baxter")
    model, fids = robot.model, [robot.palms[a].frame_id for a in robot.arms]
    theta = ca.SX.sym("theta", model.nv)
    geometric = frame_jacobian_expressions(model, fids, theta)
    vectors = ca.vertcat(*(e for T, _, _ in geometric for e in (T[:3, 3], T[:3, 2])))
    axes = ca.vertcat(*(ca.vertcat(J_linear, ca.horzcat(*(ca.cross(J_angular[:, j], T[:3, 2])
                                                          for j in range(model.nv))))
                        for T, J_linear, J_angular in geometric))
    cheap = ca.Function("cheap", [theta], [vectors, axes])
    ad = ca.Function("ad", [theta], [vectors, ca.jacobian(vectors, theta)])
    assert cheap.n_instructions() < 0.6 * ad.n_instructions()
    rng = np.random.default_rng(SEED + 6)
    for th in _sample_theta(model, rng, 5):
        np.testing.assert_allclose(np.asarray(cheap(th)[1]), np.asarray(ad(th)[1]), atol=1e-14, rtol=0)


@pytest.mark.parametrize("build", [frame_jacobian_expressions, frame_expressions])
def test_geometric_jacobians_reject_what_the_poses_reject(build):
    model = MODELS["ur5"]()
    with pytest.raises(InputError, match=r"^theta"):
        build(model, [1], ca.SX.sym("t", model.nv + 1))
    with pytest.raises(RobotError, match="frame id"):
        build(model, [model.nframes], ca.SX.sym("t", model.nv))


def _weighted_gradient(model: pin.Model, data: pin.Data, fid: int, theta: np.ndarray, g_p: np.ndarray,
                       g_R: np.ndarray) -> np.ndarray:
    """d/dtheta of g_p . p + sum_k g_R[k] . R[:, k] from pinocchio's LOCAL_WORLD_ALIGNED Jacobian alone."""
    q = configuration_from_angles(model, theta)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    pin.framesForwardKinematics(model, data, q)
    R = data.oMf[fid].rotation
    return J[:3].T @ g_p + sum((np.cross(J[3:].T, R[:, k]) @ g_R[k]) for k in range(3))


@pytest.mark.parametrize("name", [*MODELS, *SETUPS])
def test_weighted_hessians_match_finite_differences_of_pinocchios_jacobian(name):
    """FrameExpressions.weighted_hessian (the kinematics' second order from the joints' axes and origins) against
    central differences (h = 1e-6 rad or m) of the gradient built from pinocchio's frame Jacobian, with random
    weights, on every model: the joint types, the mimic models, a frame behind another's chain (the synthetic
    model's two branches share their first joint), the built-in setups. Tolerance 1e-6 (truncation ~1e-12,
    rounding ~1e-10 / h)."""
    model = MODELS[name]() if name in MODELS else _setup_model(name)
    fids = [*_all_frames(model)[::max(1, model.nframes // 6)], model.nframes - 1]
    theta = ca.SX.sym("theta", model.nv)
    g_p, g_R = ca.SX.sym("g_p", 3), ca.SX.sym("g_R", 3, 3)
    frames = frame_expressions(model, fids, theta)
    f = ca.Function("weighted", [theta, g_p, g_R],
                    [f.weighted_hessian(g_p, [g_R[:, k] for k in range(3)]) for f in frames])
    data = model.createData()
    rng = np.random.default_rng(SEED + 7)
    h = 1e-6
    for th in _sample_theta(model, rng, 4):
        wp, wR = rng.normal(size=3), rng.normal(size=(3, 3))
        out = f(th, wp, wR)
        out = [out] if len(fids) == 1 else out
        for k, fid in enumerate(fids):
            fd = np.column_stack([
                (_weighted_gradient(model, data, fid, th + h * e, wp, wR.T)
                 - _weighted_gradient(model, data, fid, th - h * e, wp, wR.T)) / (2 * h)
                for e in np.eye(model.nv)]) if model.nv else np.zeros((0, 0))
            np.testing.assert_allclose(np.asarray(out[k]), fd, atol=1e-6, rtol=0)


@pytest.mark.parametrize("name", ["synthetic", "urdf_unaligned_mimic", "panda_mimic", "baxter_arms"])
def test_weighted_hessians_match_casadis_hessian_of_the_pose(name):
    """The same Hessians against ca.hessian of the weighted pose (frame_pose_expressions), to 1e-10; the
    axes' Jacobians against ca.jacobian of the rotation columns, the poses frame_pose_expressions' bit for bit."""
    model = MODELS[name]()
    fids = [*_all_frames(model)[::max(1, model.nframes // 6)], model.nframes - 1]
    theta = ca.SX.sym("theta", model.nv)
    g_p, g_R = ca.SX.sym("g_p", 3), ca.SX.sym("g_R", 3, 3)
    frames = frame_expressions(model, fids, theta)
    poses = frame_pose_expressions(model, fids, theta)
    outs = []
    for frame, T in zip(frames, poses, strict=True):
        weighted = ca.dot(g_p, T[:3, 3]) + sum(ca.dot(g_R[:, k], T[:3, k]) for k in range(3))
        outs += [frame.weighted_hessian(g_p, [g_R[:, k] for k in range(3)]), ca.hessian(weighted, theta)[0],
                 ca.horzcat(*(frame.axis_jacobian(k) for k in range(3))),
                 ca.horzcat(*(ca.jacobian(T[:3, k], theta) for k in range(3))), frame.pose(), T]
    f = ca.Function("both", [theta, g_p, g_R], outs)
    rng = np.random.default_rng(SEED + 8)
    for th in _sample_theta(model, rng, 5):
        out = [np.asarray(v) for v in f(th, rng.normal(size=3), rng.normal(size=(3, 3)))]
        for k in range(len(fids)):
            ours, ad, axes, axes_ad, pose, T = out[6 * k:6 * k + 6]
            np.testing.assert_allclose(ours, ad, atol=1e-10 * max(1.0, np.max(np.abs(ad))), rtol=0)
            np.testing.assert_allclose(axes, axes_ad, atol=1e-12, rtol=0)
            assert np.array_equal(pose, T)


# --------------------------------------------------------------------------------------
# Configuration <-> joint vector


@pytest.mark.parametrize("name", ["synthetic", "urdf_unaligned", "panda_mimic", "baxter_arms"])
def test_configuration_matches_pinocchio_integrate_and_round_trips(name):
    model = MODELS[name]()
    rng = np.random.default_rng(SEED + 3)
    neutral = pin.neutral(model)
    for th in _sample_theta(model, rng, 50):
        q = configuration_from_angles(model, th)
        np.testing.assert_allclose(q, pin.integrate(model, neutral, th), atol=1e-14, rtol=0)
        back = angles_from_configuration(model, q)
        np.testing.assert_allclose(back, pin.difference(model, neutral, q), atol=1e-12, rtol=0)
        wrapped = np.array(th)
        for j in range(1, model.njoints):
            if model.joints[j].shortname() in UNBOUNDED:
                v = model.joints[j].idx_v
                wrapped[v] = np.arctan2(np.sin(th[v]), np.cos(th[v]))
        np.testing.assert_allclose(back, wrapped, atol=1e-12, rtol=0)
        np.testing.assert_allclose(configuration_from_angles(model, back), q, atol=1e-14, rtol=0)


def _walked_configuration(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """The reference: q built by walking the pinocchio joints (what configuration_from_angles did per call)."""
    q = np.empty(model.nq)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 0:  # a mimic joint: no coordinates of its own
            continue
        if joint.shortname() in UNBOUNDED:
            q[joint.idx_q], q[joint.idx_q + 1] = np.cos(theta[joint.idx_v]), np.sin(theta[joint.idx_v])
        else:
            q[joint.idx_q] = theta[joint.idx_v]
    return q


@pytest.mark.parametrize("name", ["synthetic", "urdf_unaligned", "panda_mimic", "baxter_arms"])
def test_the_configuration_map_gives_the_joint_walks_numbers_bit_for_bit(name):
    """configuration_from_angles (and RobotModel.configuration) read a map built once (configuration_map) instead
    of walking the joints: the same q to the last bit as the walk, continuous joints ((cos, sin)), mimic joints and
    unaligned axes included, and the same errors for bad input."""
    model = MODELS[name]()
    table = configuration_map(model)
    rng = np.random.default_rng(SEED + 5)
    for th in _sample_theta(model, rng, 50):
        want = _walked_configuration(model, th)
        assert np.array_equal(table.configuration(th), want)
        assert np.array_equal(configuration_from_angles(model, th), want)
    with pytest.raises(InputError, match=r"theta: expected .* values"):
        table.configuration(np.zeros(model.nv + 1))
    with pytest.raises(InputError, match=r"theta: values must be finite"):
        table.configuration(np.full(model.nv, np.nan))


def test_angles_from_unnormalized_cos_sin():
    model = pin.Model()
    model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")
    np.testing.assert_allclose(angles_from_configuration(model, [-2.0, 2.0]), [0.75 * np.pi], atol=1e-15)


def test_configuration_bad_input():
    model = _ur5()
    with pytest.raises(InputError, match=r"theta: expected 6 values, got 5"):
        configuration_from_angles(model, np.zeros(5))
    with pytest.raises(InputError, match=r"theta: values must be finite"):
        configuration_from_angles(model, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InputError, match=r"theta: expected 6 numbers"):
        configuration_from_angles(model, ["a"] * 6)
    with pytest.raises(InputError, match=r"q: expected 6 values, got 7"):
        angles_from_configuration(model, np.zeros(7))
    wheel = pin.Model()
    wheel.addJoint(0, pin.JointModelRUBY(), pin.SE3.Identity(), "wheel")
    with pytest.raises(InputError, match=r"q: continuous joint 'wheel' has \(cos, sin\) = \(0, 0\)"):
        angles_from_configuration(wheel, [0.0, 0.0])


# --------------------------------------------------------------------------------------
# Refused models and bad arguments


def _model_with(joint: pin.JointModel) -> tuple[pin.Model, int, int]:
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    j2 = model.addJoint(j1, joint, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3])), "odd_joint")
    f_before = model.addFrame(pin.Frame("before", j1, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    f_after = model.addFrame(pin.Frame("after", j2, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model, f_before, f_after


@pytest.mark.parametrize("joint", [
    pin.JointModelFreeFlyer(), pin.JointModelSpherical(), pin.JointModelPlanar(), pin.JointModelTranslation(),
    pin.JointModelSphericalZYX(), pin.JointModelHZ(0.1), pin.JointModelUniversal(np.array([1.0, 0, 0]),
                                                                                 np.array([0, 1.0, 0])),
], ids=lambda j: j.shortname())
def test_unsupported_joint_is_refused_with_its_name_and_type(joint):
    model, f_before, f_after = _model_with(joint)
    expected = rf"joint 'odd_joint' \(id 2, type {joint.shortname()}\) is not supported"
    with pytest.raises(RobotError, match=expected):
        build_frame_kinematics(model, [f_before, f_after])
    with pytest.raises(RobotError, match=r"'odd_joint'"):
        configuration_from_angles(model, np.zeros(model.nv))
    with pytest.raises(RobotError, match=r"'odd_joint'"):
        angles_from_configuration(model, pin.neutral(model))
    # A frame that does not depend on the odd joint is still fine.
    f = build_frame_kinematics(model, [f_before])
    theta = np.zeros(model.nv)
    theta[0] = 0.4
    np.testing.assert_allclose(np.asarray(f(theta))[:3, :3], pin.utils.rotate("z", 0.4), atol=1e-15)


def test_non_unit_axis_is_refused():
    model, _, f_after = _model_with(pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 2.0])))
    with pytest.raises(RobotError, match=r"'odd_joint'.*axis \[0.0, 0.0, 2.0\] is not a unit vector"):
        build_frame_kinematics(model, [f_after])


def _mimic_model(primary: pin.JointModel, secondary: pin.JointModel, scaling: float) -> tuple[pin.Model, int]:
    model = pin.Model()
    j1 = model.addJoint(0, primary, pin.SE3.Identity(), "primary")
    j2 = model.addJoint(j1, secondary, pin.SE3.Identity(), "follower")
    fid = model.addFrame(pin.Frame("f", j2, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return pin.transformJointIntoMimic(model, j1, j2, scaling, 0.1), fid


@pytest.mark.parametrize(("primary", "secondary", "scaling", "why"), [
    (pin.JointModelRZ(), pin.JointModelHZ(0.1), 2.0, "neither revolute nor prismatic"),
    (pin.JointModelRUBZ(), pin.JointModelRUBX(), 1.0, "not a 1-DOF bounded joint"),
    (pin.JointModelRZ(), pin.JointModelRX(), 0.0, "its scaling is 0"),
], ids=["helical", "unbounded", "zero"])
def test_unsupported_mimic_is_refused(primary, secondary, scaling, why):
    model, fid = _mimic_model(primary, secondary, scaling)
    with pytest.raises(RobotError, match=rf"joint 'follower' \(id 2, type JointModelMimic\).*{why}"):
        build_frame_kinematics(model, [fid])


def test_mimic_with_transform_into_mimic_matches_pinocchio():
    follower = pin.JointModelPrismaticUnaligned(np.array([0.6, 0, 0.8]))
    model, fid = _mimic_model(pin.JointModelRY(), follower, -3.0)
    f = build_frame_kinematics(model, [fid])
    data = model.createData()
    for angle in np.linspace(-2, 2, 9):
        pin.framesForwardKinematics(model, data, configuration_from_angles(model, [angle]))
        np.testing.assert_allclose(np.asarray(f([angle])), data.oMf[fid].homogeneous, atol=POSE_TOL, rtol=0)


@pytest.mark.parametrize("bad", [-1, 10**6, 1.5, "tool0", True])
def test_bad_frame_id_is_refused(bad):
    model = _ur5()
    with pytest.raises(RobotError, match=r"frame id .* is not a frame of model 'ur5'"):
        build_frame_kinematics(model, [bad])


def test_no_frames_is_refused():
    with pytest.raises(RobotError, match=r"no frame ids given"):
        build_frame_kinematics(_ur5(), [])


def test_expressions_need_an_sx_column_of_length_nv():
    model = _ur5()
    expected = r"theta: expected a casadi SX of shape \(6, 1\), got SX of shape \(5, 1\)"
    with pytest.raises(InputError, match=expected):
        frame_pose_expressions(model, [1], ca.SX.sym("t", 5))
    with pytest.raises(InputError, match=r"theta: expected a casadi SX .* got ndarray"):
        frame_pose_expressions(model, [1], np.zeros(6))


# --------------------------------------------------------------------------------------
# Fast numeric evaluation


def test_frame_pose_evaluator_matches_function_call():
    model = _baxter_arms()
    fids = [model.getFrameId("left_gripper"), model.getFrameId("right_gripper")]
    f = build_frame_kinematics(model, fids)
    evaluate = FramePoseEvaluator(f)
    rng = np.random.default_rng(SEED + 4)
    for th in _sample_theta(model, rng, 20):
        poses = evaluate(th)
        assert len(poses) == 2
        for k, T in enumerate(poses):
            assert T.shape == (4, 4)
            np.testing.assert_array_equal(T, np.asarray(f(th)[k]))


def test_frame_pose_evaluator_bound_buffers_evaluate_in_place_per_thread():
    """``bound()``: writing the input array and calling the function gives ``__call__``'s outputs (flat,
    column-major); the same thread gets the same arrays back, another thread its own."""
    model = _baxter_arms()
    fids = [model.getFrameId("left_gripper"), model.getFrameId("right_gripper")]
    f = build_frame_kinematics(model, fids)
    evaluate = FramePoseEvaluator(f)
    x, outs, run = evaluate.bound()
    assert len(outs) == 2 and x.shape == (model.nq,)
    rng = np.random.default_rng(SEED + 5)
    for th in _sample_theta(model, rng, 10):
        x[:] = th
        run()
        for k, flat in enumerate(outs):
            np.testing.assert_array_equal(flat.reshape(4, 4, order="F"), np.asarray(f(th)[k]))
    again = evaluate.bound()
    assert again[0] is x and all(a is b for a, b in zip(again[1], outs, strict=True))
    with ThreadPoolExecutor(1) as pool:
        other = pool.submit(evaluate.bound).result()
    assert other[0] is not x and not any(np.shares_memory(a, b) for a, b in zip(other[1], outs, strict=True))
    # the function outlives the evaluator and the thread whose buffers it runs (casadi's own caller holds a
    # bare pointer to its buffer: called then, it read freed memory)
    del evaluate
    gc.collect()
    th = _sample_theta(model, rng, 1)[0]
    other[0][:] = th
    other[2]()
    np.testing.assert_array_equal(other[1][0].reshape(4, 4, order="F"), np.asarray(f(th)[0]))


def test_frame_pose_evaluator_bad_input():
    model = _ur5()
    evaluate = FramePoseEvaluator(build_frame_kinematics(model, [model.getFrameId("tool0")]))
    with pytest.raises(InputError, match=r"theta: expected 6 numbers"):
        evaluate(np.zeros(5))
    x = ca.SX.sym("x", 2)
    with pytest.raises(InputError, match=r"function: expected a Function with one dense input"):
        FramePoseEvaluator(ca.Function("g", [x, ca.SX.sym("y")], [x]))
    with pytest.raises(InputError, match=r"function: expected a Function with dense outputs"):
        FramePoseEvaluator(ca.Function("g", [x], [ca.SX(2, 2)]))


def test_kinematics_benchmark_times_the_face_ik_step_against_its_differentiated_baseline(capsys):
    """``python -m planner.benchmarks.kinematics`` (one setup, few calls): its face IK step table has the
    planner's step with fewer SX instructions than the ca.jacobian baseline, both timed (it raises if the two
    steps differ), and the planner's step as the planner runs it, compiled or not, timed beside it."""
    _setup_model("dual_ur5")  # (skips without the robot setups)
    from planner.benchmarks.kinematics import main

    assert main(["--number", "20", "--repeat", "1", "--cold-runs", "1", "dual_ur5"]) == 0
    out = capsys.readouterr().out
    table = out.split("One face IK step")[1].splitlines()
    row = next(line.split() for line in table if line.startswith("dual_ur5"))
    ops, step_us, ops_ad, step_ad_us = int(row[1]), float(row[2]), int(row[3]), float(row[4])
    assert ops < ops_ad and step_us > 0.0 and step_ad_us > 0.0
    from planner.compiled import compiler

    # the planner's step, compiled where the machine has a C compiler (the benchmark raises unless it gives the
    # virtual machine's step bit for bit)
    assert row[6] == ("yes" if compiler() is not None else "no") and float(row[7]) > 0.0
    # whole face IK runs: the loop in C where the step is compiled, timed against the Python loop around the same
    # step (the benchmark raises unless both give the same runs bit for bit); the far faces stall it quickly
    runs = out.split("Whole face IK runs")[1].splitlines()
    row = next(line.split() for line in runs if line.startswith("dual_ur5"))
    assert row[1] == ("yes" if compiler() is not None else "no")
    near_iterations, far_iterations = int(row[2]), int(row[6])
    assert 0 < far_iterations < near_iterations <= 30
    assert all(float(row[k]) > 0.0 for k in (3, 4, 7, 8))
