"""Tests of ``palmgrasp robots`` (planner/commands/robots.py), through planner.cli.main."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from setup_files import two_arm_setup, two_arm_urdf, ur5_setup, write_setup

from planner.cli import main
from planner.robot_model import load_robot


def run(capsys, *argv) -> tuple[int, str, str]:
    status = main(["robots", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_list_shows_every_setup_with_arms_joint_counts_and_palm_frames(capsys):
    status, out, _ = run(capsys)
    assert status == 0
    for name in ("baxter", "dual_panda", "dual_ur5"):
        assert f"  {name}  " in out
    assert "left: 7 joints, palm frame left_palm on left_hand_link" in out
    assert "right: 6 joints, palm frame right_palm on right_tool0" in out
    assert "right: 7 joints, palm frame right_palm on right_panda_link8" in out


def test_list_as_json(capsys):
    status, out, _ = run(capsys, "--json")
    assert status == 0
    info = {s["name"]: s for s in json.loads(out)}
    assert set(info) == {"baxter", "dual_panda", "dual_ur5"}
    assert [a["joints"] for a in info["dual_ur5"]["arms"]] == [6, 6]
    assert info["baxter"]["arms"][1]["palm_parent"] == "right_hand_link"


def test_show_one_setup_with_limits_rest_and_mounts(capsys):
    status, out, _ = run(capsys, "baxter")
    assert status == 0
    robot = load_robot("baxter")
    for i, name in enumerate(robot.joint_names):
        line = next(row for row in out.splitlines() if f" {name} " in row)
        assert f"{robot.lower[i]:8.4f}" in line and f"{robot.upper[i]:8.4f}" in line
        assert f"{robot.rest[i]:8.4f}" in line and line.rstrip().endswith("rad")
    assert "palm frame left_palm on left_hand_link: mount xyz [0, 0, 0.02] m, rpy [0, 0, 0] rad" in out
    assert "palm replaces: left_gripper_base_link" in out
    assert "locked: head_pan = 0" in out


def test_show_as_json_matches_the_model(capsys):
    status, out, _ = run(capsys, "dual_ur5", "--json")
    assert status == 0
    info = json.loads(out)
    robot = load_robot("dual_ur5")
    assert info["nv"] == 12
    joints = [j for arm in info["arms"] for j in arm["joints"]]
    assert [j["name"] for j in joints] == list(robot.joint_names)
    np.testing.assert_allclose([j["lower"] for j in joints], robot.lower)
    np.testing.assert_allclose([j["rest"] for j in joints], robot.rest)
    left = info["arms"][0]
    assert left["prefix"] == "left_" and left["base"]["xyz"] == pytest.approx([0.0, 0.4, 0.0])
    np.testing.assert_allclose(left["palm"]["rest_position"], robot.palm_poses(robot.rest)["left"][:3, 3])


def test_show_a_setup_file_by_path(tmp_path, capsys):
    cfg = ur5_setup()
    cfg["arms"]["left"]["limits"] = {"elbow_joint": [-2.0, 2.5]}
    path = write_setup(tmp_path, cfg)
    status, out, _ = run(capsys, str(path))
    assert status == 0
    assert out.startswith("mysetup: two UR5 arms from a user's setup file")
    assert "prefix 'l_', base xyz [0, 0.5, 0] m" in out
    elbow = next(row for row in out.splitlines() if " l_elbow_joint " in row)
    assert "-2.0000" in elbow and "2.5000" in elbow and "(override)" in elbow


def test_continuous_joints_show_as_continuous(tmp_path, capsys):
    """A URDF continuous joint has no limits: the table says "continuous" (not -inf..inf),
    in the columns of the limits, and the JSON says so."""
    path = write_setup(tmp_path, two_arm_setup(two_arm_urdf(tmp_path)))
    status, out, _ = run(capsys, str(path))
    assert status == 0
    row = next(r for r in out.splitlines() if " a_j1 " in r)
    assert "continuous" in row and "inf" not in row
    revolute = next(r for r in out.splitlines() if " a_j2 " in r)
    assert row.index(" rad") == revolute.index(" rad")  # the columns stay aligned
    prismatic = next(r for r in out.splitlines() if " a_j3 " in r)
    assert prismatic.rstrip().endswith(" m")
    status, out, _ = run(capsys, str(path), "--json")
    joints = json.loads(out)["arms"][0]["joints"]
    assert joints[0]["lower"] is None and joints[0]["upper"] is None and joints[0]["continuous"] is True
    assert joints[1]["continuous"] is False and joints[1]["lower"] == -2.0


def test_unknown_setup_is_a_one_line_error_listing_the_available_ones(capsys):
    status, out, err = run(capsys, "nope")
    assert status == 2 and out == ""
    assert err.strip() == ("palmgrasp robots: error: unknown robot setup 'nope'; available: baxter, dual_panda, "
                           "dual_ur5 (or give the path of a setup .toml file)")


def test_malformed_setup_file_is_a_one_line_error(tmp_path, capsys):
    cfg = ur5_setup()
    cfg["arms"]["left"]["rest"] = [0.0]
    status, _, err = run(capsys, str(write_setup(tmp_path, cfg)))
    assert status == 2
    assert "arms.left.rest: expected 6 values" in err and len(err.strip().splitlines()) == 1


def test_the_installed_script_runs():
    result = subprocess.run([sys.executable, "-m", "planner", "robots"], capture_output=True, text=True,
                            timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert "dual_panda" in result.stdout


def test_the_list_says_where_example_robot_data_is(capsys):
    from planner.robot_setup import example_robot_data_dir

    status, out, _ = run(capsys)
    assert status == 0 and out.rstrip().endswith(f"paths are relative to it): {example_robot_data_dir()}")
    assert (example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf").is_file()


def test_a_setup_without_srdf_lists_the_pairs_it_does_not_check(capsys):
    """The two-Kinova file has no SRDF: the adjacent links (and any pair touching at rest) are listed by name."""
    from custom_robots import DUAL_KINOVA

    code, out, _ = run(capsys, str(DUAL_KINOVA))
    assert code == 0
    assert "no SRDF: every pair is checked but adjacent links and pairs in contact at the rest posture" in out
    assert "left_j2s6s200_link_1_0 / left_j2s6s200_link_base_0: adjacent links" in out
    robot = load_robot(DUAL_KINOVA)
    listed = [line for line in out.splitlines() if line.startswith("    ") and line.rstrip().endswith(
        ("adjacent links", "in contact at the rest posture"))]
    assert len(listed) == len(robot.collision_pairs.allowed)


def test_a_setup_with_an_srdf_names_it_and_counts_the_pairs(capsys):
    _, out, _ = run(capsys, "baxter", "--json")
    pairs = json.loads(out)["collision_pairs"]
    robot = load_robot("baxter")
    assert [p.split("/")[-1] for p in pairs["srdf"]] == ["baxter_manipulation.srdf"]
    assert pairs["counts"] == robot.collision_pairs.counts()
    assert len(pairs["allowed"]) == len(robot.collision_pairs.allowed) and pairs["rest_collisions"] == []
    assert {p["reason"] for p in pairs["allowed"]} == {"disabled by the SRDF", "adjacent links"}
    assert run(capsys, "baxter")[0] == 0
    out = run(capsys, "baxter")[1]
    assert "self-collision: 174 geometry pairs checked (68 arm against arm, 28 an arm against itself, 78 an arm " \
           "against the fixed body)" in out and "baxter_manipulation.srdf (199 pairs disabled there)" in out
