"""Tests of ``palmgrasp plan`` (planner/commands/plan.py), through planner.cli.main and the installed script."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from planner.cli import main
from planner.problem import DEFAULT_PROBLEM, available_problems


def run(capsys, *argv) -> tuple[int, str, str]:
    status = main(["plan", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_default_problem_prints_a_verified_grasp(capsys):
    status, out, _ = run(capsys)
    assert status == 0
    assert f"problem {DEFAULT_PROBLEM}" in out
    assert "VERIFIED GRASP: left on +y, right on -y" in out
    assert "left: left_s0=" in out and "right: right_s0=" in out
    assert "FAIL" not in out
    assert "closure_margin" in out and "collision_arms" in out


def test_json_output_is_the_plan(capsys):
    status, out, _ = run(capsys, "dual_ur5_box", "--json")
    assert status == 0
    data = json.loads(out)
    assert data["success"] is True and data["robot"] == "dual_ur5"
    assert set(data["joint_targets"]) == {f"{side}_{j}" for side in ("left", "right") for j in (
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
        "wrist_3_joint")}
    assert all(check["passed"] for check in data["verification"]["checks"])
    assert np.asarray(data["palm_poses"]["left"]).shape == (4, 4)


def test_no_grasp_exits_1_with_the_reason(capsys):
    status, out, _ = run(capsys, "baxter_too_narrow")
    assert status == 1
    assert "NO VERIFIED GRASP" in out and "too narrow" in out


def test_problem_file_and_forced_faces(capsys, tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('robot = "baxter"\nmu = 0.8\npalm_radius_m = 0.05\n'
                    '[box]\nsize_m = [0.3, 0.36, 0.3]\nposition_m = [0.72, 0.0, 0.12]\n')
    status, out, _ = run(capsys, str(path), "--faces=+y,-y")
    assert status == 0 and "problem mine" in out and "VERIFIED GRASP" in out
    assert out.count("not needed") == 0  # forced faces: a single candidate


def test_list(capsys):
    status, out, _ = run(capsys, "--list")
    assert status == 0
    for name in available_problems():
        assert name in out


@pytest.mark.parametrize(("argv", "message"), [
    (["no_such_problem"], "unknown problem 'no_such_problem'; built-in problems: baxter_carton"),
    (["missing.toml"], "no such problem file"),
    (["--faces=+y,+x"], "faces: the two faces must be opposite"),
    (["--faces=+y"], "faces: expected two faces"),
    (["--port", "70000"], "port: expected an integer in 1..65535"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == ""
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_installed_script_runs_the_default_problem():
    script = shutil.which("palmgrasp")
    cmd = [script, "plan"] if script else [sys.executable, "-m", "planner", "plan"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "VERIFIED GRASP" in done.stdout
