"""``palmgrasp pick`` and examples/baxter_pick_and_lift.py: verified picks, saved trajectories, exit statuses."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from planner.cli import main
from planner.pick import load_pick

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "baxter_pick_and_lift.py"


def run(capsys, *argv):
    status = main(["pick", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_default_problem_is_picked_and_saved(capsys, tmp_path):
    path = tmp_path / "pick.json"
    status, out, _ = run(capsys, "--save", str(path))
    assert status == 0, out
    assert "VERIFIED PICK" in out
    for stage in ("reach", "approach", "squeeze", "lift", "hold"):
        assert f"ok   {stage}" in out
    assert f"wrote {path}" in out
    saved = load_pick(path)
    assert [str(s) for s, _ in saved.stages] == ["reach", "approach", "squeeze", "lift", "hold"]
    assert saved.success


def test_json_and_retreat(capsys):
    status, out, _ = run(capsys, "dual_ur5_box", "--json", "--retreat", "--lift", "0.05")
    assert status == 0
    data = json.loads(out)
    assert [s["name"] for s in data["stages"]] == ["reach", "approach", "squeeze", "lift", "place", "retreat"]
    assert data["parameters"]["lift_m"] == 0.05 and data["success"] is True


def test_a_start_in_collision_exits_1_naming_the_reach(capsys):
    status, out, _ = run(capsys, "--start", "rest")
    assert status == 1
    assert "NO VERIFIED PICK: reach: the start posture collides" in out


@pytest.mark.parametrize("argv, message", [
    (["--standoff", "-0.05"], "standoff_m: must be > 0 m, got -0.05"),
    (["--squeeze", "0.5"], "squeeze_m: must be in [0, 0.05] m"),
    (["--start", "nowhere.json"], "nowhere.json: no such file"),
    (["no_such_problem"], "unknown problem 'no_such_problem'"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    status, _, err = run(capsys, *argv)
    assert status == 2
    assert message in err and "Traceback" not in err
    assert err.count("\n") == 1, err


def test_example_prints_the_stages_and_writes_the_json(tmp_path, monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("baxter_pick_and_lift", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out_path = tmp_path / "baxter_pick.json"
    monkeypatch.setattr(sys, "argv", ["baxter_pick_and_lift.py", "--out", str(out_path)])
    assert module.main() == 0
    out = capsys.readouterr().out
    assert "verified pick" in out and "lift" in out and f"wrote {out_path}" in out
    data = json.loads(out_path.read_text())
    lift = next(s for s in data["stages"] if s["name"] == "lift")
    assert lift["verified"] and lift["trajectory"]["points"][0]["time_from_start"] == {"sec": 0, "nanosec": 0}
