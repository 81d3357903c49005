"""``palmgrasp check`` (planner/commands/check.py): inputs, output, exit status, errors."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner import check_fcgc, closure_margin, required_friction
from planner.cli import main
from planner.transforms import pose_from_xyz_rpy

HALF_PI = math.pi / 2


def run_json(capsys, *argv: str) -> dict:
    assert main(["check", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_builtin_example_prints_a_verdict(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    assert "verdict: FCGC" in out and "closure margin: +" in out and "mu* =" in out
    assert "palm 2 in cone 1" in out


def test_json_matches_the_library(capsys):
    d = run_json(capsys)
    T1, T2 = np.array(d["inputs"]["T1"]), np.array(d["inputs"]["T2"])
    np.testing.assert_allclose(T1, pose_from_xyz_rpy([0.0, -0.2, 1.0], [-HALF_PI, 0.0, 0.0]), atol=1e-15)
    assert d["margin"] == pytest.approx(closure_margin(T1, T2, 0.1, 0.8), abs=1e-15)
    assert d["required_friction"] == pytest.approx(required_friction(T1, T2, 0.1), rel=1e-12)
    rep = check_fcgc(T1, T2, 0.1, 0.8)
    assert d["is_fcgc"] is rep.is_fcgc is True
    assert d["report"]["palm2_in_palm1"]["Z"] == pytest.approx(rep.Z)


def test_print_example_roundtrips_through_a_file(capsys, tmp_path):
    assert main(["check", "--print-example"]) == 0
    path = tmp_path / "ex.toml"
    path.write_text(capsys.readouterr().out)
    assert run_json(capsys, str(path))["margin"] == pytest.approx(run_json(capsys)["margin"], abs=1e-15)


def test_json_file_with_matrices_and_options_override(capsys, tmp_path):
    T2 = pose_from_xyz_rpy([0.0, 0.0, 0.5], [math.pi, 0.0, 0.0])
    path = tmp_path / "poses.json"
    path.write_text(json.dumps({"palm_radius": 0.1, "mu": 0.5, "palm1": {"matrix": np.eye(4).tolist()},
                                "palm2": {"matrix": T2.tolist()}}))
    d = run_json(capsys, str(path))
    assert d["margin"] == pytest.approx((0.5 * (0.5 - 0.2) - 0.1) / math.sqrt(1.25), abs=1e-12)
    assert d["required_friction"] == pytest.approx(0.4, rel=1e-8)  # 2a / Z
    # Options win over the file.
    d = run_json(capsys, str(path), "--mu", "0.3", "--palm2-xyz", "0", "0", "0.2")
    assert d["inputs"]["mu"] == 0.3 and d["inputs"]["T2"][2][3] == 0.2 and d["is_fcgc"] is False
    assert d["required_friction"] == pytest.approx(1.0, rel=1e-8)


def test_options_only_and_inside_out(capsys, tmp_path):
    path = tmp_path / "min.toml"
    path.write_text("palm_radius = 0.1\nmu = 1.0\n")
    # Inside-out: palms back to back, pushing outwards (rear cones).
    d = run_json(capsys, str(path), "--palm1-xyz", "0", "0", "0", "--palm1-rpy", str(math.pi), "0", "0",
                 "--palm2-xyz", "0", "0", "0.5", "--grasp", "inside-out")
    assert d["is_fcgc"] is True and d["inputs"]["grasp"] == "inside-out"
    assert d["report"]["grasp"] == "inside-out"


def test_no_friction_suffices(capsys, tmp_path):
    path = tmp_path / "ex.toml"
    assert main(["check", "--print-example"]) == 0
    path.write_text(capsys.readouterr().out)
    d = run_json(capsys, str(path), "--palm2-xyz", "0", "-0.5", "1.0")  # palm 2 behind palm 1's plane
    assert d["is_fcgc"] is False and d["required_friction"] is None and d["report"]["failed_step"] == 3
    assert d["inputs"]["source"] == f"{path} with --palm2-xyz"
    assert main(["check", str(path), "--palm2-xyz", "0", "-0.5", "1.0"]) == 0
    assert "none suffices" in capsys.readouterr().out


def test_partial_options_are_an_error_naming_what_is_missing(capsys):
    """Without a file nothing comes from the built-in example: a partial set of options is
    refused, naming the first missing option and what the options must say."""
    for argv, missing in ((["--palm1-xyz", "0", "0", "0"], "--palm2-xyz"),
                          (["--palm2-xyz", "0", "0", "1"], "--palm1-xyz"),
                          (["--palm1-xyz", "0", "0", "0", "--palm2-xyz", "0", "0", "1"], "--palm-radius"),
                          (["--palm1-xyz", "0", "0", "0", "--palm2-xyz", "0", "0", "1", "--palm-radius", "0.1"],
                           "--mu"),
                          (["--grasp", "inside-out"], "--palm1-xyz")):
        assert main(["check", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"palmgrasp check: error: {missing}: missing; options only: give --palm1-xyz, "
                              "--palm2-xyz, --palm-radius and --mu") and err.count("\n") == 1


def test_every_pose_given_is_not_the_built_in_example(capsys):
    """All poses and parameters as options: the source says so, and the defaults it took are listed."""
    argv = ["--palm1-xyz", "0", "0", "0", "--palm2-xyz", "0", "0", "0.5", "--palm2-rpy", str(math.pi), "0", "0",
            "--palm-radius", "0.1", "--mu", "1"]
    d = run_json(capsys, *argv)
    assert d["inputs"]["source"] == "command-line options"
    assert d["inputs"]["defaults"] == ["--palm1-rpy 0 0 0"]
    assert d["margin"] == pytest.approx((1.0 * (0.5 - 0.1) - 0.1) / math.sqrt(2.0), abs=1e-12)
    assert main(["check", *argv]) == 0
    out = capsys.readouterr().out
    assert out.startswith("palmgrasp check: command-line options (palm radius 0.1 m, mu 1, outside-in)\n"
                          "defaults used: --palm1-rpy 0 0 0\n")
    assert "built-in example" not in out
    assert main(["check"]) == 0
    assert capsys.readouterr().out.startswith("palmgrasp check: built-in example")


def test_json_errors_are_json_objects(capsys):
    assert main(["check", "--mu", "-1", "--json"]) == 2
    out = capsys.readouterr()
    error = json.loads(out.out)
    assert error == {"success": False, "command": "check", "exit_status": 2,
                     "error": {"type": "InputError", "field": "mu", "message": "must be > 0, got -1.0",
                               "text": "mu: must be > 0, got -1.0"}}
    assert out.err == "palmgrasp check: error: mu: must be > 0, got -1.0\n"


PALMS = "[palm1]\nposition = [0, 0, 0]\n[palm2]\nposition = [0, 0, 1]\n"


@pytest.mark.parametrize(("argv", "content", "needle"), [
    (["--mu", "-1"], None, "mu: must be > 0"),
    (["--mu", "abc"], None, "mu: expected a number"),
    (["--palm-radius", "0"], None, "palm_radius: must be > 0"),
    (["--grasp", "sideways"], None, "grasp: must be one of ['outside-in', 'inside-out']"),
    (["--palm1-xyz", "0", "nan", "0"], None, "--palm1-xyz: must be finite"),
    (["{file}"], "mu = 0.5\npalm_radius = 0.1\n[palm1]\nposition = [0, 0, 0]\n", "palm2: missing"),
    (["{file}"], "palm_radius = 0.1\n[palm1]\nposition = [0,0,0]\n[palm2]\nposition = [0,0,1]\n", "mu: missing"),
    (["{file}"], "mu = 1\n[palm1]\nposition = [0,0,0]\n[palm2]\nposition = [0,0,1]\n", "palm_radius: missing"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\ncolour = 3\n", "bad.toml: colour: unknown key; allowed keys here: "
     "palm_radius, mu, grasp, palm1, palm2"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nposition = [0, 0]\n", "palm1.position: expected 3"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nmatrix = [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n",
     "palm1.matrix: rotation part is not orthonormal"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nmatrix = [[1]]\nposition = [0,0,0]\n", "not both"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nrpy = [0,0,0]\n", "missing 'position'"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nspin = 1\n", "bad.toml: palm1.spin: unknown key"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nrpi = [0, 0, 0]\n",
     "palm1.rpi: unknown key (did you mean 'rpy'?)"),
    (["{file}"], "mu = -1\npalm_radius = 0.1\n" + PALMS, "bad.toml: mu: must be > 0, got -1.0"),
    (["{file}"], "mu = 1\npalm_radius = '0.1'\n" + PALMS, "bad.toml: palm_radius: expected a number, got str '0.1'"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\ngrasp = 'Inside-out'\n" + PALMS,
     "bad.toml: grasp: must be one of 'outside-in', 'inside-out', got 'Inside-out' (did you mean 'inside-out'?)"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nposition = [0, true, 0]\n",
     "bad.toml: palm1.position[1]: expected a number, got bool True"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\n[palm1]\nmatrix = [[1, 0, 0, 0]]\n",
     "bad.toml: palm1.matrix: expected 4 rows of 4 numbers"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\nname = \"caf\udce9\"\n",
     "bad.toml: not valid UTF-8 at byte offset 36 (invalid continuation byte)"),
    (["{file}"], "mu = 1\npalm_radius = 0.1\npalm1 = 3\n", "palm1: expected a table"),
    (["{file}"], "mu = = 1\n", "bad.toml: not valid TOML: Invalid value (at line 1, column 6)"),
    (["/nonexistent/poses.toml"], None, "/nonexistent/poses.toml: no such file"),
    (["{yaml}"], "mu: 1\n", "expected a .toml or .json file"),
    (["{json}"], "[1, 2]", "expected a table/object"),
])
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, argv, content, needle):
    paths = {"{file}": tmp_path / "bad.toml", "{yaml}": tmp_path / "bad.yaml", "{json}": tmp_path / "bad.json"}
    for key, path in paths.items():
        if key in argv:
            path.write_text(content, errors="surrogateescape")  # \udce9 writes the byte 0xE9
            argv = [str(path) if a == key else a for a in argv]
    assert main(["check", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and err.startswith("palmgrasp check: error:")


def test_installed_script():
    """The console script of the environment running the tests (falls back to -m planner)."""
    beside = Path(sys.executable).with_name("palmgrasp")
    exe = str(beside) if beside.is_file() else shutil.which("palmgrasp")
    cmd = [exe, "check", "--json"] if exe else [sys.executable, "-m", "planner", "check", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["is_fcgc"] is True
    bad = subprocess.run([*cmd[:-1], "--mu", "0"], capture_output=True, text=True, timeout=120, check=False)
    assert bad.returncode == 2 and "mu: must be > 0" in bad.stderr


def test_cli_check_view_and_html_errors(tmp_path, capsys):
    assert main(["check", "--view", "--port", "0"]) == 2
    assert "port: expected an integer in 1..65535, got 0" in capsys.readouterr().err
    assert main(["check", "--html", str(tmp_path / "missing" / "c.html")]) == 2
    assert "--html: folder" in capsys.readouterr().err
    assert main(["check", "--html", str(tmp_path / "c.html")]) == 0
    assert f"wrote {tmp_path / 'c.html'}" in capsys.readouterr().out
