"""Tests of planner.robot_setup: the built-in setup files and every validation error.

Nothing here builds a pinocchio model; names are checked against the URDF in
test_robot_model.py. Malformed setups are written into ``tmp_path``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from setup_files import BAXTER_URDF, UR5_JOINTS, UR5_URDF, baxter_setup, to_toml, ur5_setup, write_setup

from planner.data import data_dir
from planner.exceptions import RobotError
from planner.robot_setup import (
    Placement,
    available_robots,
    example_robot_data_dir,
    load_setup,
    resolve_setup_file,
)

BUILT_IN = ("baxter", "dual_panda", "dual_ur5")


def load(tmp_path, setup, name="mysetup"):
    return load_setup(write_setup(tmp_path, setup, name))


def raises(tmp_path, setup, *fragments):
    """Loading ``setup`` raises RobotError whose message names the file and contains ``fragments``."""
    path = write_setup(tmp_path, setup)
    with pytest.raises(RobotError) as info:
        load_setup(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


# --------------------------------------------------------------------------------------
# Built-in setups


def test_available_robots_lists_the_builtin_files_sorted():
    assert available_robots() == BUILT_IN
    assert {p.stem for p in data_dir("robots").glob("*.toml")} == set(BUILT_IN)


@pytest.mark.parametrize("name", BUILT_IN)
def test_builtin_setup_loads_and_its_files_exist(name):
    setup = load_setup(name)
    assert setup.name == name
    assert setup.file == (data_dir("robots") / f"{name}.toml").resolve()
    assert setup.arm_names == ("left", "right")
    assert setup.description
    for arm in setup.arms:
        assert arm.urdf.file.is_file()
        assert arm.urdf.source == "example-robot-data"
        assert arm.urdf.file == (example_robot_data_dir() / arm.urdf.path).resolve()
        assert len(arm.rest) == len(arm.joints) >= 6
        assert arm.palm.radius_m > 0 and arm.palm.thickness_m > 0
        T = arm.palm.T_parent_palm
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)


def test_builtin_setups_say_what_the_issue_asks():
    baxter = load_setup("baxter")
    assert baxter.shared_urdf and dict(baxter.locked) == {"head_pan": 0.0}
    assert baxter.arm("left").joints == tuple(f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    assert set(baxter.arm("right").locked) == {"r_gripper_l_finger_joint", "r_gripper_r_finger_joint"}
    ur5 = load_setup("dual_ur5")
    assert not ur5.shared_urdf
    assert [a.prefix for a in ur5.arms] == ["left_", "right_"]
    bases = [a.T_world_base for a in ur5.arms]
    assert math.isclose(np.linalg.norm(bases[0][:3, 3] - bases[1][:3, 3]), 0.8)
    for T in bases:  # both facing +x: no rotation
        np.testing.assert_allclose(T[:3, :3], np.eye(3))
    panda = load_setup("dual_panda")
    for arm in panda.arms:
        assert arm.palm.parent == "panda_link8"
        assert {"panda_hand", "panda_leftfinger", "panda_rightfinger"} <= set(arm.palm.replaces)
        assert set(arm.locked) == {"panda_finger_joint1", "panda_finger_joint2"}


def test_a_builtin_name_and_its_path_resolve_to_the_same_file():
    path = data_dir("robots") / "baxter.toml"
    assert resolve_setup_file("baxter") == resolve_setup_file(path) == resolve_setup_file(str(path))


# --------------------------------------------------------------------------------------
# A user's own setup file


def test_user_setup_with_an_absolute_urdf_path_loads(tmp_path):
    setup = load(tmp_path, ur5_setup())
    assert setup.name == "mysetup" and not setup.shared_urdf
    left, right = setup.arms
    assert left.urdf.file == UR5_URDF.resolve() and left.urdf.source == "file"
    assert left.joints == tuple(UR5_JOINTS) and left.prefix == "l_"
    assert left.model_joint_names[0] == "l_shoulder_pan_joint"
    assert left.palm.radius_m == 0.05 and left.palm.thickness_m == 0.01  # the [palm] defaults
    # Independent reference for rpy: a yaw of 0.3 about z.
    c, s = math.cos(0.3), math.sin(0.3)
    expected = [[c, -s, 0, 0], [s, c, 0, -0.5], [0, 0, 1, 0], [0, 0, 0, 1]]
    np.testing.assert_allclose(right.T_world_base, expected, atol=1e-15)


def test_relative_urdf_path_and_package_dirs_are_relative_to_the_setup_file(tmp_path):
    (tmp_path / "urdf").mkdir()
    (tmp_path / "meshes").mkdir()
    shutil.copy(UR5_URDF, tmp_path / "urdf" / "arm.urdf")
    cfg = ur5_setup()
    for arm in cfg["arms"].values():
        arm["urdf"] = {"source": "file", "path": "urdf/arm.urdf", "package_dirs": ["meshes"]}
    sub = tmp_path / "elsewhere"
    sub.mkdir()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(sub)  # the current directory must not matter
        setup = load(tmp_path, cfg)
    assert setup.arms[0].urdf.file == (tmp_path / "urdf" / "arm.urdf").resolve()
    assert setup.arms[0].urdf.package_dirs == ((tmp_path / "meshes").resolve(),)


def test_per_arm_palm_overrides_and_matrix_mount(tmp_path):
    cfg = ur5_setup()
    T = np.array([[0.0, -1.0, 0.0, 0.1], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.02], [0, 0, 0, 1.0]])
    cfg["arms"]["left"]["palm"]["mount"] = {"matrix": T.tolist()}
    cfg["arms"]["left"]["palm"]["radius_m"] = 0.12
    setup = load(tmp_path, cfg)
    np.testing.assert_array_equal(setup.arm("left").palm.T_parent_palm, T)
    assert setup.arm("left").palm.radius_m == 0.12 and setup.arm("right").palm.radius_m == 0.05


def test_placement_identity_and_copy():
    P = Placement.identity()
    np.testing.assert_array_equal(P.T, np.eye(4))
    P.T[0, 0] = 5.0  # T is a fresh array: the record stays unchanged
    np.testing.assert_array_equal(P.T, np.eye(4))


def test_setup_arm_lookup_names_the_arms():
    with pytest.raises(RobotError, match="no arm 'middle'; arms: left, right"):
        load_setup("baxter").arm("middle")


def test_toml_writer_round_trips():
    cfg = ur5_setup()
    assert tomllib.loads(to_toml(cfg)) == cfg


# --------------------------------------------------------------------------------------
# Finding the file


def test_unknown_setup_name_lists_the_available_ones():
    with pytest.raises(RobotError) as info:
        load_setup("baxtr")
    assert "unknown robot setup 'baxtr'" in str(info.value)
    assert "did you mean 'baxter'" in str(info.value)
    assert "available: baxter, dual_panda, dual_ur5" in str(info.value)


def test_setup_names_are_suggested_ignoring_case():
    with pytest.raises(RobotError, match="did you mean 'baxter'"):
        load_setup("BAXTER")


def test_a_setup_file_in_json_reads_like_toml(tmp_path):
    path = tmp_path / "mysetup.json"
    path.write_text(json.dumps(ur5_setup()))
    from_toml = load_setup(write_setup(tmp_path, ur5_setup()))
    assert dataclasses.replace(load_setup(path), file=from_toml.file) == from_toml
    assert load_setup(str(path)).file == path.resolve()  # a .json string is a path, not a name


@pytest.mark.parametrize(("name", "content", "fragment"), [
    ("setup.cfg", b"description = 'x'\n", "expected a .toml or .json file, got 'setup.cfg'"),
    ("mysetup.toml", b"description = 'caf\xe9'\n", "not valid UTF-8 at byte offset 18"),
    ("mysetup.toml", b"description = 'x'\nn = " + str(10**400).encode() + b"\n", "n: integer too large"),
    ("mysetup.toml", b"a = " + b"[" * 50 + b"]" * 50 + b"\n", "nested deeper than 32 levels"),
])
def test_a_setup_file_that_cannot_be_read_as_a_document(tmp_path, name, content, fragment):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(RobotError) as info:
        load_setup(path)
    assert str(path.resolve()) in str(info.value) and fragment in str(info.value)


def test_missing_setup_file(tmp_path):
    with pytest.raises(RobotError, match="robot setup file not found"):
        load_setup(tmp_path / "nothing.toml")
    with pytest.raises(RobotError, match="robot setup file not found"):
        load_setup("no/such/setup.toml")


def test_setup_name_of_the_wrong_type():
    with pytest.raises(RobotError, match="expected a setup name or a path, got int"):
        load_setup(3)  # type: ignore[arg-type]


def test_toml_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('description = "x"\narms = [\n')
    with pytest.raises(RobotError, match="not valid TOML") as info:
        load_setup(path)
    assert str(path) in str(info.value)


def test_a_folder_is_not_a_setup_file(tmp_path):
    path = tmp_path / "dir.toml"
    path.mkdir()
    with pytest.raises(RobotError, match="robot setup file not found"):
        load_setup(path)


def test_a_setup_file_that_cannot_be_read(tmp_path, monkeypatch):
    path = write_setup(tmp_path, ur5_setup()).resolve()
    real_open = Path.open

    def deny(self, *args, **kwargs):  # chmod does not stop root, so refuse the read here
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", deny)
    with pytest.raises(RobotError, match="cannot read"):
        load_setup(path)


# --------------------------------------------------------------------------------------
# Structure


def test_unknown_top_level_key_suggests_the_right_one(tmp_path):
    cfg = ur5_setup()
    cfg["descripton"] = cfg.pop("description")
    raises(tmp_path, cfg, "descripton: unknown key (did you mean 'description'?)")


def test_unknown_arm_key(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["jionts"] = cfg["arms"]["left"].pop("joints")
    raises(tmp_path, cfg, "arms.left.jionts: unknown key (did you mean 'joints'?)")


@pytest.mark.parametrize("path, key", [
    (("description",), "description: missing"),
    (("palm",), "palm: missing"),
    (("arms",), "arms: missing"),
    (("palm", "thickness_m"), "palm.thickness_m: missing"),
    (("arms", "left", "rest"), "arms.left.rest: missing"),
    (("arms", "left", "palm", "mount"), "arms.left.palm.mount: missing"),
    (("arms", "left", "urdf", "path"), "arms.left.urdf.path: missing"),
])
def test_missing_required_key(tmp_path, path, key):
    cfg = ur5_setup()
    d = cfg
    for k in path[:-1]:
        d = d[k]
    del d[path[-1]]
    raises(tmp_path, cfg, key)


@pytest.mark.parametrize("path, value, fragment", [
    (("description",), 3, "description: expected a string, got int 3"),
    (("description",), "  ", "description: must not be empty"),
    (("palm",), 0.1, "palm: expected a table, got float"),
    (("palm", "radius_m"), -0.1, "palm.radius_m: must be > 0 m, got -0.1"),
    (("palm", "radius_m"), True, "palm.radius_m: expected a number, got bool"),
    (("palm", "thickness_m"), math.inf, "palm.thickness_m: must be finite"),
    (("arms",), [1, 2], "arms: expected a table of arm tables"),
    (("arms", "left"), "x", "arms.left: expected a table"),
    (("arms", "left", "prefix"), 1, "arms.left.prefix: expected a string"),
    (("arms", "left", "joints"), "shoulder_pan_joint", "arms.left.joints: expected a list of names"),
    (("arms", "left", "joints"), [], "arms.left.joints: must list at least one name"),
    (("arms", "left", "joints"), ["a", "a"], "arms.left.joints: 'a' is listed twice"),
    (("arms", "left", "joints"), ["a", 1], "arms.left.joints[1]: expected a string"),
    (("arms", "left", "rest"), [0.0] * 5,
     "arms.left.rest: expected 6 values (one per joint of arms.left.joints), got 5"),
    (("arms", "left", "rest"), 0.0, "arms.left.rest: expected a list of numbers"),
    (("arms", "left", "rest"), [0.0, "x", 0, 0, 0, 0], "arms.left.rest[1]: expected a number, got str"),
    (("arms", "left", "rest"), [0.0, math.nan, 0, 0, 0, 0], "arms.left.rest[1]: must be finite, got nan"),
    (("arms", "left", "locked"), [1], "arms.left.locked: expected a table joint = value"),
    (("arms", "left", "locked"), {"finger": "open"}, "arms.left.locked.finger: expected a number"),
    (("arms", "left", "base"), {"xyz": [0, 0]}, "arms.left.base.xyz: expected 3 values (x, y, z [m]), got 2"),
    (("arms", "left", "base"), {"rpy": [0, 0, 0, 0]},
     "arms.left.base.rpy: expected 3 values (roll, pitch, yaw"),
    (("arms", "left", "base"), {"xzy": [0, 0, 0]}, "arms.left.base.xzy: unknown key (did you mean 'xyz'?)"),
    (("arms", "left", "palm", "parent"), "", "arms.left.palm.parent: must not be empty"),
    (("arms", "left", "palm", "replaces"), "ee_link", "arms.left.palm.replaces: expected a list of names"),
    (("arms", "left", "palm", "thickness_m"), 0, "arms.left.palm.thickness_m: must be > 0 m"),
    (("arms", "left", "urdf"), "ur5.urdf", "arms.left.urdf: expected a table"),
    (("arms", "left", "urdf", "source"), "pypi",
     "arms.left.urdf.source: must be one of 'example-robot-data', 'file', got 'pypi'"),
    (("arms", "left", "limits"), [1, 2], "arms.left.limits: expected a table joint = [lower, upper]"),
])
def test_malformed_value_names_the_key(tmp_path, path, value, fragment):
    cfg = ur5_setup()
    d = cfg
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    raises(tmp_path, cfg, fragment)


@pytest.mark.parametrize("n", [1, 3])
def test_exactly_two_arms(tmp_path, n):
    cfg = ur5_setup()
    arm = cfg["arms"]["left"]
    cfg["arms"] = {f"a{i}": dict(arm, prefix=f"p{i}_") for i in range(n)}
    raises(tmp_path, cfg, f"arms: expected exactly 2 arms, got {n}")


def test_arm_name_must_be_an_identifier(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left-arm"] = cfg["arms"].pop("left")
    raises(tmp_path, cfg, "arms.left-arm: an arm name must start with a letter")


# --------------------------------------------------------------------------------------
# URDF sources


def test_missing_urdf_file(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["urdf"]["path"] = str(tmp_path / "nope.urdf")
    raises(tmp_path, cfg, "arms.left.urdf.path: URDF file not found", "nope.urdf")


def test_missing_example_robot_data_urdf(tmp_path):
    cfg = baxter_setup()
    cfg["urdf"]["path"] = "baxter_description/urdf/baxter2.urdf"
    raises(tmp_path, cfg, "urdf.path: URDF file not found", "baxter2.urdf",
           "example-robot-data robots folder")


def test_example_robot_data_path_must_be_relative(tmp_path):
    cfg = baxter_setup()
    cfg["urdf"]["path"] = str(BAXTER_URDF)
    raises(tmp_path, cfg, "urdf.path: must be relative to example-robot-data's robots folder",
           'use source = "file"')


def test_home_folder_of_an_unknown_user(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["urdf"]["path"] = "~no_such_user_here/ur5.urdf"
    raises(tmp_path, cfg, "arms.left.urdf.path: cannot expand '~no_such_user_here/ur5.urdf'")
    cfg = ur5_setup()
    cfg["arms"]["left"]["urdf"]["package_dirs"] = ["meshes", "~no_such_user_here"]
    (tmp_path / "meshes").mkdir()
    raises(tmp_path, cfg, "arms.left.urdf.package_dirs[1]: cannot expand")


def test_keys_that_are_not_bare_are_quoted_on_one_line(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["locked"] = {"finger\njoint": "open"}
    message = raises(tmp_path, cfg, 'arms.left.locked."finger\\njoint": expected a number, got str \'open\'')
    assert "\n" not in message


def test_missing_package_dir(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["urdf"]["package_dirs"] = ["no_such_folder"]
    raises(tmp_path, cfg, "arms.left.urdf.package_dirs[0]: folder not found")


def test_shared_urdf_forbids_per_arm_urdf_prefix_and_base(tmp_path):
    for key, value in [("urdf", {"source": "file", "path": str(UR5_URDF)}), ("prefix", "l_"),
                       ("base", {"xyz": [0, 0, 0]})]:
        cfg = baxter_setup()
        cfg["arms"]["left"][key] = value
        raises(tmp_path, cfg, f"arms.left.{key}: not allowed when the setup has a top-level urdf")


@pytest.mark.parametrize("key", ["urdf", "prefix"])
def test_per_arm_urdf_and_prefix_are_required_without_a_shared_urdf(tmp_path, key):
    cfg = ur5_setup()
    del cfg["arms"]["right"][key]
    raises(tmp_path, cfg, f"arms.right.{key}: missing (required when the setup has no top-level urdf")


@pytest.mark.parametrize("key, value", [("base", {"xyz": [0, 0, 0]}), ("locked", {"x": 0.0})])
def test_top_level_base_and_locked_need_a_shared_urdf(tmp_path, key, value):
    cfg = ur5_setup()
    cfg[key] = value
    raises(tmp_path, cfg, f"{key}: only allowed with a top-level urdf")


def test_two_copies_of_one_urdf_need_different_prefixes(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["right"]["prefix"] = "l_"
    raises(tmp_path, cfg, "arms.right.prefix: both arms use ur5_robot.urdf with the prefix 'l_'")


# --------------------------------------------------------------------------------------
# Joints that contradict each other


def test_locked_joint_that_is_also_an_arm_joint(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["locked"] = {"elbow_joint": 0.0}
    raises(tmp_path, cfg,
           "arms.left.locked.elbow_joint: joint 'elbow_joint' is locked but is also an arm joint")


def test_shared_locked_joint_that_is_an_arm_joint(tmp_path):
    cfg = baxter_setup()
    cfg["locked"]["left_e0"] = 0.0
    raises(tmp_path, cfg, "locked.left_e0: joint 'left_e0' is locked but is also an arm joint of arm 'left'")


def test_arm_locks_a_joint_of_the_other_arm(tmp_path):
    cfg = baxter_setup()
    cfg["arms"]["left"]["locked"]["right_w2"] = 0.0
    raises(tmp_path, cfg,
           "arms.left.locked.right_w2: joint 'right_w2' is locked but is an arm joint of arm 'right'")


def test_joint_locked_twice(tmp_path):
    cfg = baxter_setup()
    cfg["arms"]["right"]["locked"]["head_pan"] = 0.0
    raises(tmp_path, cfg, "locked.head_pan: joint 'head_pan' is also locked in arms.right.locked")
    cfg = baxter_setup()
    cfg["arms"]["right"]["locked"]["l_gripper_l_finger_joint"] = 0.0
    raises(tmp_path, cfg, "arms.left.locked.l_gripper_l_finger_joint: joint 'l_gripper_l_finger_joint' "
                          "is also locked in arms.right.locked")


def test_joint_in_both_arms(tmp_path):
    cfg = baxter_setup()
    cfg["arms"]["right"]["joints"][0] = "left_s0"
    raises(tmp_path, cfg, "arms.right.joints: joint(s) 'left_s0' also belong to arm 'left'")


@pytest.mark.parametrize("bounds, fragment", [
    ([0.0], "expected [lower, upper]"),
    ([1.0, -1.0], "lower must be < upper, got [1.0, -1.0]"),
    ([0.0, "1"], "arms.left.limits.elbow_joint[1]: expected a number"),
])
def test_bad_limit_override(tmp_path, bounds, fragment):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": bounds}
    raises(tmp_path, cfg, fragment)


def test_limit_override_of_a_joint_that_is_not_an_arm_joint(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"finger": [0.0, 1.0]}
    raises(tmp_path, cfg, "arms.left.limits.finger: 'finger' is not an arm joint; limits can be given for: "
                          "shoulder_pan_joint")


def test_limit_override_read(tmp_path):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": [-2.0, 2.5], "wrist_3_joint": [-math.inf, 1.0]}
    arm = load(tmp_path, cfg).arm("left")
    assert dict(arm.limits) == {"elbow_joint": (-2.0, 2.5), "wrist_3_joint": (-math.inf, 1.0)}


# --------------------------------------------------------------------------------------
# Mounts


@pytest.mark.parametrize("matrix, fragment", [
    ([[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "rotation part is not orthonormal"),
    ([[-1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "det -1"),
    ([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], "last row must be [0, 0, 0, 1]"),
])
def test_mount_that_is_not_a_rigid_transform(tmp_path, matrix, fragment):
    cfg = ur5_setup()
    cfg["arms"]["right"]["palm"]["mount"] = {"matrix": matrix}
    raises(tmp_path, cfg, "arms.right.palm.mount.matrix: not a rigid transform", fragment)


@pytest.mark.parametrize("mount, fragment", [
    ({"matrix": [[1.0, 0, 0, 0]] * 3}, "arms.right.palm.mount.matrix: expected 4 rows of 4 numbers"),
    ({"matrix": [[1.0, 0, 0]] * 4}, "arms.right.palm.mount.matrix[0]: expected 4 values, got 3"),
    ({"matrix": np.eye(4).tolist(), "xyz": [0, 0, 0]},
     "arms.right.palm.mount: give either matrix or xyz/rpy"),
    ({"xyz": [0, 0, math.inf]}, "arms.right.palm.mount.xyz[2]: must be finite"),
])
def test_malformed_mount(tmp_path, mount, fragment):
    cfg = ur5_setup()
    cfg["arms"]["right"]["palm"]["mount"] = mount
    raises(tmp_path, cfg, fragment)


# --------------------------------------------------------------------------------------
# example-robot-data itself


def test_example_robot_data_not_installed(monkeypatch):
    import importlib.metadata

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    with pytest.raises(RobotError, match="example-robot-data is not installed"):
        example_robot_data_dir.__wrapped__()


def test_example_robot_data_without_its_robots_folder(monkeypatch, tmp_path):
    import importlib.metadata

    class FakeDistribution:
        def locate_file(self, path):
            return tmp_path / path

    monkeypatch.setattr(importlib.metadata, "distribution", lambda name: FakeDistribution())
    with pytest.raises(RobotError, match=r"its robots folder .* is missing"):
        example_robot_data_dir.__wrapped__()


# --------------------------------------------------------------------------------------
# The SRDF (issue 11)

SRDF = {"source": "example-robot-data", "path": "ur_description/srdf/ur5.srdf"}


def test_an_srdf_is_read_next_to_its_urdf(tmp_path):
    cfg = ur5_setup()
    for arm in ("left", "right"):
        cfg["arms"][arm]["srdf"] = dict(SRDF)
    setup = load(tmp_path, cfg)
    assert all(arm.srdf.file == (example_robot_data_dir() / SRDF["path"]).resolve() for arm in setup.arms)
    local = tmp_path / "mine.srdf"
    local.write_text("<robot name='ur5'/>")
    cfg = baxter_setup()
    cfg["srdf"] = {"source": "file", "path": "mine.srdf"}  # relative to the setup file's folder
    setup = load(tmp_path, cfg, "with_srdf")
    assert setup.arms[0].srdf is setup.arms[1].srdf and setup.arms[0].srdf.file == local.resolve()
    assert load(tmp_path, baxter_setup(), "no_srdf").arms[0].srdf is None


def test_srdf_errors_name_the_key(tmp_path):
    cfg = baxter_setup()
    cfg["srdf"] = {"source": "file", "path": "gone.srdf"}
    raises(tmp_path, cfg, "srdf.path: SRDF file not found", "gone.srdf")
    cfg["srdf"] = {"source": "example-robot-data", "path": "ur_description/srdf/ur6.srdf"}
    raises(tmp_path, cfg, "srdf.path: SRDF file not found", "ur6.srdf")
    cfg["srdf"] = dict(SRDF, package_dirs=["x"])
    raises(tmp_path, cfg, "srdf.package_dirs: unknown key")
    cfg = baxter_setup()
    cfg["arms"]["left"]["srdf"] = dict(SRDF)
    raises(tmp_path, cfg, "arms.left.srdf: not allowed when the setup has a top-level urdf")
    cfg = ur5_setup()
    cfg["srdf"] = dict(SRDF)
    raises(tmp_path, cfg, "srdf: only allowed with a top-level urdf")
