"""Tests of planner.robot_model: the pinocchio models of the setups, palms, and load errors.

Independent references: joint names, limits and forward kinematics are read straight from
the URDF XML with ElementTree and numpy (``urdf_pose`` below), not through pinocchio; the
palm disk is probed with coal collision queries. Tolerances: 1e-12 for poses composed
in double precision.
"""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from setup_files import (
    PANDA_URDF,
    UR5_JOINTS,
    UR5_URDF,
    baxter_setup,
    joint_xml,
    link_xml,
    two_arm_setup,
    two_arm_urdf,
    ur5_setup,
    write_setup,
)

from planner.exceptions import InputError, RobotError
from planner.robot_model import clear_cache, load_robot, palm_frame_name
from planner.robot_setup import load_setup
from planner.transforms import pose_from_xyz_rpy

BUILT_IN = ("baxter", "dual_panda", "dual_ur5")
TOL = 1e-12


# --------------------------------------------------------------------------------------
# Independent URDF reading


def urdf_joints(path: Path) -> dict[str, dict]:
    """name -> {type, lower, upper, parent, child, origin (4x4), axis} from the URDF XML."""
    out = {}
    for j in ET.parse(path).getroot().findall("joint"):  # not the <transmission> ones
        origin = j.find("origin")
        xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
        rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
        axis = j.find("axis")
        limit = j.find("limit")
        out[j.get("name")] = {
            "type": j.get("type"),
            "lower": float(limit.get("lower", "nan")) if limit is not None else math.nan,
            "upper": float(limit.get("upper", "nan")) if limit is not None else math.nan,
            "parent": j.find("parent").get("link"),
            "child": j.find("child").get("link"),
            "origin": pose_from_xyz_rpy(xyz, rpy),
            "axis": np.array([float(v) for v in (axis.get("xyz") if axis is not None else "1 0 0").split()]),
        }
    return out


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def urdf_pose(path: Path, link: str, values: dict[str, float]) -> np.ndarray:
    """Pose of ``link`` in the URDF root for joint values by URDF name (missing ones are 0)."""
    joints = urdf_joints(path)
    by_child = {j["child"]: name for name, j in joints.items()}
    chain = []
    while link in by_child:
        chain.append(by_child[link])
        link = joints[by_child[link]]["parent"]
    T = np.eye(4)
    for name in reversed(chain):
        j = joints[name]
        T = T @ j["origin"]
        q = values.get(name, 0.0)
        M = np.eye(4)
        if j["type"] in ("revolute", "continuous"):
            M[:3, :3] = _axis_rotation(j["axis"], q)
        elif j["type"] == "prismatic":
            M[:3, 3] = q * j["axis"] / np.linalg.norm(j["axis"])
        T = T @ M
    return T


def random_theta(robot, rng) -> np.ndarray:
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    return rng.uniform(lo, hi)


def load_user(tmp_path, cfg, **kwargs):
    return load_robot(write_setup(tmp_path, cfg), **kwargs)


def raises(tmp_path, cfg, *fragments):
    path = write_setup(tmp_path, cfg)
    with pytest.raises(RobotError) as info:
        load_robot(path)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


# --------------------------------------------------------------------------------------
# Built-in setups


EXPECTED_JOINTS = {
    "baxter": [f"{s}_{j}" for s in ("left", "right") for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")],
    "dual_ur5": [f"{s}_{j}" for s in ("left", "right") for j in UR5_JOINTS],
    "dual_panda": [f"{s}_panda_joint{k}" for s in ("left", "right") for k in range(1, 8)],
}


@pytest.mark.parametrize("name", BUILT_IN)
def test_builtin_setup_loads_with_the_urdf_names(name):
    robot = load_robot(name)
    assert robot.arms == ("left", "right")
    assert list(robot.joint_names) == EXPECTED_JOINTS[name]
    assert robot.model.nv == robot.model.nq == len(EXPECTED_JOINTS[name])
    assert robot.visual_model is None
    for arm in robot.setup.arms:
        joints = urdf_joints(arm.urdf.file)
        idx = robot.arm_joint_indices[arm.name]
        assert [robot.joint_names[i] for i in idx] == [arm.prefix + j for j in arm.joints]
        for k, j in enumerate(arm.joints):  # limits and rest straight from the URDF and the setup
            assert joints[j]["type"] == "revolute"
            assert robot.lower[idx[k]] == pytest.approx(joints[j]["lower"], abs=1e-12)
            assert robot.upper[idx[k]] == pytest.approx(joints[j]["upper"], abs=1e-12)
            assert robot.rest[idx[k]] == arm.rest[k]
        assert robot.palms[arm.name].parent_frame == arm.prefix + arm.palm.parent
        frame = robot.model.frames[robot.palms[arm.name].frame_id]
        assert frame.name == f"{arm.name}_palm" and frame.type == pin.FrameType.OP_FRAME
    assert np.all(robot.lower <= robot.rest) and np.all(robot.rest <= robot.upper)


@pytest.mark.parametrize("name", BUILT_IN)
def test_palm_poses_match_forward_kinematics_read_from_the_urdf(name):
    """World palm pose = base @ (URDF chain to the palm parent) @ mount, chain computed from the XML."""
    robot = load_robot(name)
    rng = np.random.default_rng(3)
    for theta in [robot.rest, *(random_theta(robot, rng) for _ in range(3))]:
        poses = robot.palm_poses(theta)
        split = robot.split(theta)
        for arm in robot.setup.arms:
            values = dict(zip(arm.joints, split[arm.name], strict=True))
            values |= dict(arm.locked) | dict(robot.setup.locked)
            T = arm.T_world_base @ urdf_pose(arm.urdf.file, arm.palm.parent, values) @ arm.palm.T_parent_palm
            np.testing.assert_allclose(poses[arm.name], T, atol=1e-10)


@pytest.mark.parametrize("name", BUILT_IN)
def test_rest_palm_centres_are_the_urdf_chains_at_the_rest_posture(name):
    """``rest_palm_centres`` (the candidates' tie-break): each palm centre at the rest posture, from the URDF's XML
    chain, as plain floats, computed once per model."""
    robot = load_robot(name)
    split = robot.split(robot.rest)
    for arm in robot.setup.arms:
        values = dict(zip(arm.joints, split[arm.name], strict=True)) | dict(arm.locked) | dict(robot.setup.locked)
        T = arm.T_world_base @ urdf_pose(arm.urdf.file, arm.palm.parent, values) @ arm.palm.T_parent_palm
        centre = robot.rest_palm_centres[arm.name]
        assert all(type(c) is float for c in centre)
        np.testing.assert_allclose(centre, T[:3, 3], atol=1e-10)
    assert robot.rest_palm_centres is robot.rest_palm_centres


@pytest.mark.parametrize("name", BUILT_IN)
def test_palm_frame_is_its_parent_frame_composed_with_the_mount(name):
    robot = load_robot(name)
    data = robot.model.createData()
    rng = np.random.default_rng(7)
    for _ in range(3):
        theta = random_theta(robot, rng)
        pin.framesForwardKinematics(robot.model, data, robot.configuration(theta))
        poses = robot.palm_poses(theta)
        for arm in robot.arms:
            parent = data.oMf[robot.model.getFrameId(robot.palms[arm].parent_frame)].homogeneous
            np.testing.assert_allclose(poses[arm], parent @ robot.palms[arm].T_parent_palm, atol=TOL, rtol=0)
            np.testing.assert_allclose(poses[arm], data.oMf[robot.palms[arm].frame_id].homogeneous, atol=TOL)


@pytest.mark.parametrize("name", BUILT_IN)
def test_palm_kinematics_function_agrees_with_pinocchio(name):
    robot = load_robot(name)
    f = robot.palm_kinematics
    assert f is robot.palm_kinematics  # built once
    rng = np.random.default_rng(11)
    for _ in range(5):
        theta = random_theta(robot, rng)
        poses = robot.palm_poses(theta)
        out = f(theta)
        for k, arm in enumerate(robot.arms):
            np.testing.assert_allclose(np.array(out[k]), poses[arm], atol=TOL, rtol=0)


@pytest.mark.parametrize("name", BUILT_IN)
def test_rest_posture_holds_the_palms_in_front_facing_each_other(name):
    robot = load_robot(name)
    poses = robot.palm_poses(robot.rest)
    left, right = poses["left"], poses["right"]
    assert left[0, 3] > 0.4 and right[0, 3] > 0.4                  # in front of the robot [m]
    assert left[1, 3] > right[1, 3]                                  # left palm on the left
    assert left[:3, 2] @ right[:3, 2] < -0.99                       # normals opposite
    gap = left[:3, 3] - right[:3, 3]
    assert gap @ right[:3, 2] > 0.2                                  # the right palm points at the left one


@pytest.mark.parametrize("name", BUILT_IN)
def test_palm_disk_is_in_the_collision_model_and_the_replaced_links_are_not(name):
    robot = load_robot(name)
    geom = robot.collision_model
    frames = {obj.name: robot.model.frames[obj.parentFrame].name for obj in geom.geometryObjects}
    for arm in robot.setup.arms:
        replaced = {arm.model_name(link) for link in arm.palm.replaces}
        assert not replaced & set(frames.values())
        # The raw URDF does have collision geometry on (some of) those links.
        raw = pin.buildModelFromUrdf(str(arm.urdf.file))
        raw_geom = pin.buildGeomFromUrdf(raw, str(arm.urdf.file), pin.GeometryType.COLLISION,
                                         package_dirs=[str(arm.urdf.file.parents[4])])
        assert {raw.frames[o.parentFrame].name for o in raw_geom.geometryObjects} & set(arm.palm.replaces)
        name_ = palm_frame_name(arm.name)
        disk = geom.geometryObjects[geom.getGeometryId(name_)]
        assert isinstance(disk.geometry, coal.Cylinder)
        assert disk.geometry.radius == arm.palm.radius_m
        assert disk.geometry.halfLength == pytest.approx(arm.palm.thickness_m / 2, abs=1e-15)
        assert disk.parentFrame == robot.palms[arm.name].frame_id


def _inside(robot, arm: str, theta, p_palm) -> bool:
    """Does a tiny sphere at ``p_palm`` (palm frame) touch the palm disk? (coal query)"""
    geom = robot.collision_model
    data = robot.model.createData()
    gdata = geom.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, robot.configuration(theta))
    gid = geom.getGeometryId(f"{arm}_palm")
    T_world_palm = robot.palm_poses(theta)[arm]
    p = T_world_palm @ np.append(p_palm, 1.0)
    result = coal.CollisionResult()
    return coal.collide(geom.geometryObjects[gid].geometry, gdata.oMg[gid], coal.Sphere(1e-5),
                        coal.Transform3s(np.eye(3), p[:3]), coal.CollisionRequest(), result) > 0


@pytest.mark.parametrize("name", BUILT_IN)
def test_palm_disk_body_lies_behind_the_contact_face(name):
    robot = load_robot(name)
    theta = random_theta(robot, np.random.default_rng(5))
    for arm in robot.setup.arms:
        r, t = arm.palm.radius_m, arm.palm.thickness_m
        assert not _inside(robot, arm.name, theta, [0, 0, 1e-3])           # in front of the face
        assert _inside(robot, arm.name, theta, [0, 0, -1e-3])              # just behind it
        assert _inside(robot, arm.name, theta, [r - 1e-3, 0, -t / 2])
        assert not _inside(robot, arm.name, theta, [r + 1e-3, 0, -t / 2])  # beyond the rim
        assert _inside(robot, arm.name, theta, [0, 0, -t + 1e-3])
        assert not _inside(robot, arm.name, theta, [0, 0, -t - 1e-3])      # behind the back face


def test_locked_joints_are_held_at_their_values():
    robot = load_robot("baxter")
    assert "head_pan" not in robot.joint_names and "l_gripper_l_finger_joint" not in robot.joint_names
    # The locked head stays put whatever the arms do.
    data = robot.model.createData()
    head = robot.model.getFrameId("head")
    expected = urdf_pose(robot.setup.arms[0].urdf.file, "head", {"head_pan": 0.0})
    for theta in (robot.rest, random_theta(robot, np.random.default_rng(1))):
        pin.framesForwardKinematics(robot.model, data, theta)
        np.testing.assert_allclose(data.oMf[head].homogeneous, expected, atol=TOL)


def test_two_copies_have_prefixed_frames_and_geometry_and_their_bases():
    robot = load_robot("dual_ur5")
    names = [f.name for f in robot.model.frames]
    for arm in robot.setup.arms:
        assert f"{arm.prefix}tool0" in names and f"{arm.prefix}base_link" in names
        assert f"{arm.prefix}upper_arm_link_0" in [o.name for o in robot.collision_model.geometryObjects]
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, robot.rest)
        T = data.oMf[robot.model.getFrameId(f"{arm.prefix}base_link")].homogeneous
        np.testing.assert_allclose(T, arm.T_world_base, atol=TOL)
    assert "tool0" not in names  # nothing unprefixed left


def test_visual_model_has_resolved_meshes_and_palm_disks():
    robot = load_robot("dual_panda", visuals=True)
    assert robot is not load_robot("dual_panda")
    geom = robot.visual_model
    assert geom is not None
    objects = list(geom.geometryObjects)
    meshes = [o for o in objects if o.meshPath and o.meshPath.lower().endswith((".dae", ".stl", ".obj"))]
    assert meshes and all(Path(o.meshPath).is_file() for o in meshes)
    frames = {robot.model.frames[o.parentFrame].name for o in objects}
    for arm in robot.setup.arms:
        assert not {arm.model_name(link) for link in arm.palm.replaces} & frames
        disk = geom.geometryObjects[geom.getGeometryId(f"{arm.name}_palm")]
        assert isinstance(disk.geometry, coal.Cylinder)
        assert disk.overrideMaterial


def test_shared_arrays_are_read_only():
    robot = load_robot("dual_ur5")
    for a in (robot.rest, robot.lower, robot.upper, robot.arm_joint_indices["left"], robot.palms["left"].T_parent_palm):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0


def test_load_robot_caches_per_file_and_visuals(tmp_path):
    a = load_robot("baxter")
    assert load_robot("baxter") is a
    assert load_robot(a.setup.file) is a  # the same resolved file
    path = write_setup(tmp_path, ur5_setup())
    b = load_robot(path)
    assert load_robot(str(path)) is b
    clear_cache()
    assert load_robot(path) is not b


# --------------------------------------------------------------------------------------
# Joint vectors


def test_joint_vector_and_split_round_trip():
    robot = load_robot("dual_ur5")
    q = {"left": np.arange(6) * 0.1, "right": -np.arange(6) * 0.1}
    theta = robot.joint_vector(q)
    assert theta.shape == (12,)
    np.testing.assert_array_equal(theta[robot.arm_joint_indices["left"]], q["left"])
    back = robot.split(theta)
    np.testing.assert_array_equal(back["left"], q["left"])
    np.testing.assert_array_equal(back["right"], q["right"])
    np.testing.assert_array_equal(robot.configuration(theta), theta)  # all joints are 1-DOF bounded


@pytest.mark.parametrize("q, fragment", [
    ({"left": np.zeros(6)}, "expected a dict with exactly the arms"),
    ({"left": np.zeros(6), "right": np.zeros(6), "middle": np.zeros(1)}, "expected a dict with exactly the arms"),
    ([np.zeros(6), np.zeros(6)], "got list"),
    ({"left": np.zeros(5), "right": np.zeros(6)}, "q_by_arm['left']: expected 6 values, got 5"),
    ({"left": np.zeros(6), "right": [0, 0, 0, 0, 0, math.nan]}, "q_by_arm['right']: values must be finite"),
    ({"left": np.zeros(6), "right": "abc"}, "q_by_arm['right']: expected 6 numbers"),
])
def test_joint_vector_rejects_bad_input(q, fragment):
    robot = load_robot("dual_ur5")
    with pytest.raises(InputError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        robot.joint_vector(q)


def test_split_and_palm_poses_reject_a_wrong_length():
    robot = load_robot("dual_ur5")
    with pytest.raises(InputError, match="theta: expected 12 values, got 3"):
        robot.split(np.zeros(3))
    with pytest.raises(InputError, match="theta"):
        robot.palm_poses(np.zeros(3))


# --------------------------------------------------------------------------------------
# A user's own robot: own URDF files, continuous and prismatic joints, overrides


def test_user_robot_with_continuous_and_prismatic_joints(tmp_path):
    urdf = two_arm_urdf(tmp_path)
    cfg = two_arm_setup(urdf)
    cfg["arms"]["left"]["limits"] = {"a_j1": [-1.0, 1.5]}
    robot = load_user(tmp_path, cfg)
    assert robot.joint_names == ("a_j1", "a_j2", "a_j3", "b_j1", "b_j2", "b_j3")
    assert robot.model.nv == 6 and robot.model.nq == 8  # a_j1, b_j1 continuous: (cos, sin) each
    np.testing.assert_array_equal(robot.lower, [-1.0, -2.0, 0.0, -np.inf, -2.0, 0.0])
    np.testing.assert_array_equal(robot.upper, [1.5, 2.0, 0.2, np.inf, 2.0, 0.2])
    # The override on a_j1 (continuous in the URDF) only lives in lower/upper; b_j1 is unbounded.
    theta = np.array([0.3, -0.4, 0.05, 2.5, 0.7, 0.15])
    q = robot.configuration(theta)
    assert q.shape == (8,)
    np.testing.assert_allclose(q[robot.model.joints[4].idx_q:robot.model.joints[4].idx_q + 2],
                               [math.cos(2.5), math.sin(2.5)], atol=1e-15)
    poses = robot.palm_poses(theta)
    for arm in robot.setup.arms:
        values = dict(zip(arm.joints, robot.split(theta)[arm.name], strict=True)) | {"waist": 0.4}
        T = urdf_pose(urdf, arm.palm.parent, values) @ arm.palm.T_parent_palm
        np.testing.assert_allclose(poses[arm.name], T, atol=1e-12)
    out = robot.palm_kinematics(theta)
    np.testing.assert_allclose(np.array(out[0]), poses["left"], atol=TOL)
    names = [o.name for o in robot.collision_model.geometryObjects]
    assert "a_gripper_0" not in names and "b_gripper_0" not in names and "a3_0" in names


def test_user_robot_with_a_base_placement(tmp_path):
    cfg = two_arm_setup(two_arm_urdf(tmp_path))
    cfg["base"] = {"xyz": [1.0, 2.0, 0.5], "rpy": [0.0, 0.0, math.pi / 2]}
    robot = load_user(tmp_path, cfg)
    moved = robot.palm_poses(robot.rest)
    clear_cache()
    del cfg["base"]
    plain = load_user(tmp_path, cfg).palm_poses(robot.rest)
    T = pose_from_xyz_rpy([1.0, 2.0, 0.5], [0.0, 0.0, math.pi / 2])
    for arm in ("left", "right"):
        np.testing.assert_allclose(moved[arm], T @ plain[arm], atol=TOL)


def test_user_mesh_found_through_package_dirs(tmp_path):
    stl = next((UR5_URDF.parents[1] / "meshes" / "ur5" / "collision").glob("*.stl"))
    (tmp_path / "pkgs" / "mypkg").mkdir(parents=True)
    shutil.copy(stl, tmp_path / "pkgs" / "mypkg" / "part.stl")
    mesh = ('<link name="deco"><collision><geometry><mesh filename="package://mypkg/part.stl"/></geometry>'
            '</collision></link><joint name="decoj" type="fixed"><parent link="torso"/><child link="deco"/>'
            '</joint>')
    cfg = two_arm_setup(two_arm_urdf(tmp_path, extra=mesh))
    raises(tmp_path, cfg, "cannot load its collision geometry", "add folders with urdf.package_dirs")
    cfg["urdf"]["package_dirs"] = ["pkgs"]
    robot = load_user(tmp_path, cfg)
    assert "deco_0" in [o.name for o in robot.collision_model.geometryObjects]


# --------------------------------------------------------------------------------------
# Errors found against the URDF


def test_arm_joint_not_in_the_urdf_suggests_close_matches(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["joints"][2] = "elbow_jiont"
    message = raises(tmp_path, cfg, "arms.left.joints: joint 'elbow_jiont' is not in ur5_robot.urdf",
                     "did you mean 'elbow_joint'")
    assert "movable joints: shoulder_pan_joint" in message


def test_joint_without_close_match_lists_the_movable_joints(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["joints"][2] = "zzz"
    message = raises(tmp_path, cfg, "joint 'zzz' is not in ur5_robot.urdf; movable joints: shoulder_pan_joint")
    assert "did you mean" not in message


def test_locked_joint_not_in_the_urdf(tmp_path):
    cfg = baxter_setup()
    cfg["locked"]["head_tilt"] = 0.0
    raises(tmp_path, cfg, "locked.head_tilt: joint 'head_tilt' is not in baxter.urdf")


def test_palm_parent_frame_not_in_the_urdf(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["right"]["palm"]["parent"] = "tool1"
    raises(tmp_path, cfg, "arms.right.palm.parent: frame 'tool1' is not in ur5_robot.urdf",
           "did you mean 'tool0'")


def test_replaced_link_not_in_the_urdf(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["right"]["palm"]["replaces"] = ["gripper"]
    raises(tmp_path, cfg, "arms.right.palm.replaces: link 'gripper' is not in ur5_robot.urdf", "links:")


def test_movable_joint_neither_arm_joint_nor_locked(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["joints"].pop()
    cfg["arms"]["left"]["rest"].pop()
    raises(tmp_path, cfg, "movable joint(s) 'wrist_3_joint' of ur5_robot.urdf are neither arm joints nor locked",
           "add them to arms.left.locked")
    cfg = baxter_setup()
    del cfg["locked"]["head_pan"]
    raises(tmp_path, cfg, "'head_pan' of baxter.urdf are neither arm joints nor locked; add them to locked")


def test_unsupported_arm_joint_type_is_refused_with_name_and_type(tmp_path):
    cfg = two_arm_setup(two_arm_urdf(tmp_path, first_type="planar"))
    raises(tmp_path, cfg, "arms.left.joints: joint 'a_j1' of robot.urdf has type JointModelPlanar, which the "
                          "planner does not support as an arm joint; supported: JointModelRX")


def test_multi_dof_joint_cannot_be_locked(tmp_path):
    extra = link_xml("cam") + joint_xml("camj", "planar", "torso", "cam", limit=None)
    cfg = two_arm_setup(two_arm_urdf(tmp_path, extra=extra))
    cfg["locked"]["camj"] = 0.0
    raises(tmp_path, cfg, "locked.camj: joint 'camj' of robot.urdf has type JointModelPlanar with 3 degrees of "
                          "freedom; only 1-DOF joints can be locked")


def test_continuous_joint_can_be_locked(tmp_path):
    extra = link_xml("cam") + joint_xml("camj", "continuous", "torso", "cam", limit=None)
    cfg = two_arm_setup(two_arm_urdf(tmp_path, extra=extra))
    cfg["locked"]["camj"] = 0.7
    robot = load_user(tmp_path, cfg)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(robot.rest))
    expected = urdf_pose(robot.setup.arms[0].urdf.file, "cam", {"camj": 0.7})
    np.testing.assert_allclose(data.oMf[robot.model.getFrameId("cam")].homogeneous, expected, atol=TOL)


def test_locked_value_outside_the_urdf_limits(tmp_path):
    cfg = baxter_setup()
    cfg["arms"]["left"]["locked"]["l_gripper_l_finger_joint"] = 0.5
    raises(tmp_path, cfg, "arms.left.locked.l_gripper_l_finger_joint: locked value 0.5 is outside the URDF "
                          "limits [0, 0.020833]")


def test_rest_outside_the_limits(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["rest"][2] = 4.0
    raises(tmp_path, cfg, "arms.left.rest[2]: rest value 4.0 of joint 'elbow_joint' is outside its limits "
                          "[-3.14159, 3.14159]")


def test_rest_outside_an_overridden_limit(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": [-1.0, 1.0]}
    raises(tmp_path, cfg, "arms.left.rest[2]: rest value 1.5 of joint 'elbow_joint' is outside its limits [-1, 1]")


def test_limit_override_must_lie_within_the_urdf_limits(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": [-4.0, 1.0]}
    raises(tmp_path, cfg, "arms.left.limits.elbow_joint: override [-4, 1] must lie within the URDF limits")


def test_limit_override_is_applied_to_the_model(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": [-2.0, 2.5]}
    robot = load_user(tmp_path, cfg)
    i = robot.joint_names.index("l_elbow_joint")
    assert (robot.lower[i], robot.upper[i]) == (-2.0, 2.5)
    assert robot.model.lowerPositionLimit[i] == -2.0 and robot.model.upperPositionLimit[i] == 2.5
    j = robot.joint_names.index("r_elbow_joint")
    assert robot.upper[j] == pytest.approx(math.pi)


def test_palm_parent_moved_by_the_other_arm(tmp_path):
    cfg = baxter_setup()
    cfg["arms"]["left"]["palm"]["parent"] = "right_hand_link"
    raises(tmp_path, cfg, "arms.left.palm.parent: frame 'right_hand_link' is moved by joint(s) 'right_s0'",
           "that are not joints of arm 'left'")


def test_arm_joint_that_does_not_move_the_palm(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["palm"]["parent"] = "forearm_link"
    raises(tmp_path, cfg, "arms.left.joints: joint(s) 'l_wrist_1_joint', 'l_wrist_2_joint', 'l_wrist_3_joint' "
                          "do not move the palm frame 'forearm_link'", "lock them instead")


def test_palm_frame_name_already_taken(tmp_path):
    extra = link_xml("left_palm") + joint_xml("lpj", "fixed", "torso", "left_palm", limit=None)
    cfg = two_arm_setup(two_arm_urdf(tmp_path, extra=extra))
    raises(tmp_path, cfg, "arms.left: the model already has a frame 'left_palm'; rename the arm")


def test_two_urdf_copies_with_clashing_names(tmp_path):
    other = tmp_path / "ur5_copy.urdf"
    shutil.copy(UR5_URDF, other)
    cfg = ur5_setup()
    cfg["arms"]["left"]["prefix"] = ""
    cfg["arms"]["right"]["prefix"] = ""
    cfg["arms"]["right"]["urdf"]["path"] = str(other)
    raises(tmp_path, cfg, "name 'base' occurs in both arms' URDF copies", "give the arms different prefixes")


def test_two_different_robots_in_one_setup(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["right"] = {
        "urdf": {"source": "file", "path": str(PANDA_URDF)}, "prefix": "", "base": {"xyz": [0, -0.5, 0]},
        "joints": [f"panda_joint{k}" for k in range(1, 8)], "rest": [0, 0, 0, -1.5, 0, 1.5, 0],
        "locked": {"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.01},
        "palm": {"parent": "panda_link8", "mount": {"xyz": [0, 0, 0.01]}, "replaces": ["panda_hand"]},
    }
    robot = load_user(tmp_path, cfg)
    assert robot.joint_names[:6] == tuple(f"l_{j}" for j in UR5_JOINTS)
    assert robot.joint_names[6:] == tuple(f"panda_joint{k}" for k in range(1, 8))


def test_malformed_urdf(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    cfg = ur5_setup()
    cfg["arms"]["left"]["urdf"]["path"] = str(bad)
    raises(tmp_path, cfg, "bad.urdf: pinocchio cannot parse it")


def test_setup_errors_surface_through_load_robot(tmp_path):
    with pytest.raises(RobotError, match="unknown robot setup 'nope'"):
        load_robot("nope")
    cfg = ur5_setup()
    cfg["arms"]["left"]["rest"] = [0.0]
    raises(tmp_path, cfg, "arms.left.rest: expected 6 values")
    assert load_setup("baxter").name == "baxter"


def _palm_ik(robot, arm: str, target: np.ndarray, theta0: np.ndarray, iterations: int = 300) -> tuple:
    """Damped least-squares IK of one palm, clamped to the joint limits: (theta, error)."""
    model, data = robot.model, robot.model.createData()
    idx, fid = robot.arm_joint_indices[arm], robot.palms[arm].frame_id
    goal = pin.SE3(target[:3, :3], target[:3, 3])
    theta = np.array(theta0, dtype=float)
    for _ in range(iterations):
        q = robot.configuration(theta)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid].actInv(goal)
        err = pin.log6(M).vector
        if np.linalg.norm(err) < 1e-10:
            break
        J = pin.Jlog6(M) @ pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)[:, idx]
        step = np.linalg.solve(J.T @ J + 1e-6 * np.eye(idx.size), J.T @ err)
        theta[idx] = np.clip(theta[idx] + 0.5 * step, robot.lower[idx], robot.upper[idx])
    return theta, float(np.linalg.norm(err))


# Box centres [m] in each setup's world and widths [m] that the setups are placed for.
REACH = {"baxter": [(0.65, 0.2), (0.75, 0.2)], "dual_ur5": [(0.5, 0.3), (0.6, 0.3)],
         "dual_panda": [(0.5, 0.3), (0.7, 0.3)]}


@pytest.mark.parametrize("name", BUILT_IN)
@pytest.mark.parametrize("width", [0.2, 0.4])
def test_a_box_in_front_is_reachable_by_both_palms(name, width):
    """Both palms reach the side faces of a box in front, normals pointing into it, within the limits."""
    robot = load_robot(name)
    for x, z in REACH[name]:
        for arm, side in (("left", 1.0), ("right", -1.0)):
            normal = np.array([0.0, -side, 0.0])   # left palm pushes towards -y
            up = np.array([0.0, 0.0, 1.0])
            T = np.eye(4)
            T[:3, :3] = np.column_stack([up, np.cross(normal, up), normal])
            T[:3, 3] = [x, side * width / 2, z]
            theta, err = _palm_ik(robot, arm, T, robot.rest)
            assert err < 1e-8, (name, arm, x, z, width, err)
            assert np.all(robot.lower <= theta) and np.all(theta <= robot.upper)


def test_sampling_limits_are_the_joint_limits_with_continuous_joints_in_a_turn():
    """Two Kinova arms (six continuous joints among their limited ones): the limits where finite, [-pi, pi]
    where the URDF gives none; computed once and read-only (every caller shares them)."""
    from custom_robots import DUAL_KINOVA

    robot = load_robot(str(DUAL_KINOVA))
    lower, upper = robot.sampling_limits
    bounded = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    assert 0 < np.count_nonzero(~bounded) < robot.nv
    np.testing.assert_array_equal(lower[bounded], robot.lower[bounded])
    np.testing.assert_array_equal(upper[bounded], robot.upper[bounded])
    assert np.all(lower[~bounded] == -np.pi) and np.all(upper[~bounded] == np.pi)
    assert robot.sampling_limits is robot.sampling_limits
    with pytest.raises(ValueError):
        lower[0] = 0.0
