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


# --- the problem from stdin, from flags, changed by flags ----------------------------------------------------------
CARTON_TOML = """robot = "baxter"
mu = 0.5
palm_radius_m = 0.06
[box]
size_m = [0.30, 0.40, 0.30]
position_m = [0.75, 0.0, 0.10]
"""


@pytest.mark.parametrize("document", [CARTON_TOML, json.dumps({
    "robot": "baxter", "mu": 0.5, "palm_radius_m": 0.06,
    "box": {"size_m": [0.30, 0.40, 0.30], "position_m": [0.75, 0.0, 0.10]}})], ids=["toml", "json"])
def test_problem_from_stdin(capsys, monkeypatch, document):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO(document))
    status, out, _ = run(capsys, "-", "--json")
    assert status == 0
    plan = json.loads(out)
    assert plan["success"] and plan["problem"]["name"] == "stdin" and plan["problem"]["mu"] == 0.5


def test_problem_from_stdin_through_a_pipe():
    done = subprocess.run([sys.executable, "-m", "planner", "plan", "-"], input=CARTON_TOML, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "problem stdin" in done.stdout and "VERIFIED GRASP" in done.stdout
    bad = subprocess.run([sys.executable, "-m", "planner", "plan", "-"], input="mu = = 1\n", capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and bad.stderr.startswith("palmgrasp plan: error: <stdin>: not valid TOML")
    empty = subprocess.run([sys.executable, "-m", "planner", "plan", "-"], input="", capture_output=True,
                           text=True, timeout=120)
    assert empty.returncode == 2 and "<stdin>: empty" in empty.stderr


def test_problem_from_flags_says_which_defaults_it_took(capsys):
    status, out, _ = run(capsys, "--box-size", "0.3", "0.4", "0.3", "--box-xyz", "0.75", "0", "0.1")
    assert status == 0
    assert out.startswith("problem command-line: a box given by --box-size/--box-xyz\n"
                          "defaults used: --box-rpy 0 0 0, --mu 0.5, the robot's palm radius, --robot baxter\n")
    assert "VERIFIED GRASP" in out
    status, out, _ = run(capsys, "--box-size", "0.3", "0.4", "0.3", "--box-xyz", "0.6", "0", "0.3", "--box-rpy",
                         "0", "0", "0.1", "--mu", "0.8", "--palm-radius", "0.05", "--robot", "dual_ur5", "--json")
    plan = json.loads(out)
    assert status == 0 and plan["robot"] == "dual_ur5" and plan["problem"]["mu"] == 0.8
    assert plan["problem"]["palm_radius_m"] == 0.05 and plan["problem"]["box"]["rpy_rad"] == [0.0, 0.0, 0.1]


def test_the_defaults_are_plan_grasps():
    import inspect

    from planner import plan_grasp
    from planner.commands import plan as command

    params = inspect.signature(plan_grasp).parameters
    assert (params["robot"].default, params["mu"].default, params["palm_radius"].default) == (
        command.DEFAULT_ROBOT, command.DEFAULT_MU, command.DEFAULT_PALM_RADIUS_M)


def test_flags_change_a_given_problem(capsys):
    status, out, _ = run(capsys, "baxter_carton", "--mu", "0.8", "--box-xyz", "0.7", "0.05", "0.12", "--json")
    plan = json.loads(out)
    assert status == 0 and plan["problem"]["name"] == "baxter_carton" and plan["problem"]["mu"] == 0.8
    assert plan["problem"]["box"]["position_m"] == [0.7, 0.05, 0.12]
    assert plan["problem"]["box"]["size_m"] == [0.3, 0.4, 0.3]  # the rest of the box is the problem's


@pytest.mark.parametrize(("argv", "message"), [
    (["--box-size", "0.3", "0.4", "0.3"], "--box-xyz: missing: a problem on the command line needs --box-size"),
    (["--box-xyz", "0.7", "0", "0.1"], "--box-size: missing: a problem on the command line needs"),
    (["--box-size", "0.3", "-0.4", "0.3", "--box-xyz", "0.7", "0", "0.1"], "--box-size: must be > 0 m, got -0.4"),
    (["--mu", "nope"], "--mu: expected a number, got str 'nope'"),
    (["--palm-radius", "0"], "--palm-radius: must be > 0 m"),
    (["--robot", "nobody"], "unknown robot setup 'nobody'"),
])
def test_bad_flags_are_one_line_and_exit_2(capsys, argv, message):
    status, out, err = run(capsys, *argv)
    assert status == 2 and out == "" and message in err and err.count("\n") == 1


def test_json_errors_are_json_objects(capsys):
    status, out, err = run(capsys, "--mu", "-1", "--json")
    assert status == 2
    assert json.loads(out) == {"success": False, "command": "plan", "exit_status": 2,
                               "error": {"type": "InputError", "field": "--mu", "message": "must be > 0, got -1.0",
                                         "text": "--mu: must be > 0, got -1.0"}}
    assert err == "palmgrasp plan: error: --mu: must be > 0, got -1.0\n"
    status, out, _ = run(capsys, "--robot", "nobody", "--json")
    error = json.loads(out)["error"]
    assert status == 2 and error["type"] == "RobotError" and error["field"] is None
    assert error["message"].startswith("unknown robot setup 'nobody'")


def test_meshes_flag(capsys, tmp_path):
    status, out, _ = run(capsys, "dual_ur5_box", "--html", str(tmp_path / "p.html"), "--meshes", "none")
    assert status == 0 and f"wrote {tmp_path / 'p.html'}" in out
    assert (tmp_path / "p.html").stat().st_size < 1_200_000  # no robot: the viewer and the grasp
    with pytest.raises(SystemExit):
        main(["plan", "--meshes", "fancy"])
    assert "invalid choice: 'fancy'" in capsys.readouterr().err
