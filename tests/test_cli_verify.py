"""``palmgrasp verify PLAN.json``: every built-in problem's plan, written as palmgrasp plan --json writes it,
verifies again as it did (exit 0 verified, 1 not, 2 bad input)."""

from __future__ import annotations

import json

import pytest
from golden_plans import plan_file

from planner.cli import main
from planner.data import data_dir

BUILT_IN = sorted(data_dir("problems").glob("*.toml"))


@pytest.mark.parametrize("path", BUILT_IN, ids=[p.stem for p in BUILT_IN])
def test_every_built_in_plan_verifies_again_as_it_did(path, tmp_path, capsys):
    plan = plan_file(path)
    saved = tmp_path / "plan.json"
    saved.write_text(json.dumps(plan.to_dict(), indent=2))
    status = main(["verify", str(saved), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert status == (0 if plan.success else 1)
    assert out["verified"] == plan.success
    if plan.q:  # refused problems hold no posture: nothing to verify
        assert out["margin"] == pytest.approx(plan.margin, abs=1e-12)
        assert [(c["name"], c["passed"]) for c in out["verification"]["checks"]] == \
            [(c.name, c.passed) for c in plan.verification.checks]
        assert all(out["palm_mounts_match"].values())
    else:
        assert "no posture to verify" in out["reason"]


def test_the_text_report_names_a_failed_check(tmp_path, capsys):
    plan = plan_file(data_dir("problems") / "baxter_carton.toml")
    d = plan.to_dict()
    d["joint_targets"]["right_e1"] += 0.05
    saved = tmp_path / "moved.json"
    saved.write_text(json.dumps(d))
    assert main(["verify", str(saved)]) == 1
    out = capsys.readouterr().out
    assert "NOT VERIFIED (recorded: verified)" in out and "FAIL contact_plane_right" in out


def test_bad_input_exits_2(tmp_path, capsys):
    plan = plan_file(data_dir("problems") / "baxter_carton.toml")
    saved = tmp_path / "plan.json"
    saved.write_text(json.dumps(plan.to_dict()))
    (tmp_path / "not_a_plan.json").write_text(json.dumps(plan.problem.to_dict()))
    cases = [([str(tmp_path / "missing.json")], "no such file"),
             ([str(tmp_path / "not_a_plan.json")], "not a palmgrasp plan"),
             ([str(saved), "--robot", "dual_panda"], "are not those of robot 'dual_panda'"),
             ([str(saved), "--robot", "nobody"], "unknown robot setup 'nobody'")]
    for argv, message in cases:
        assert main(["verify", *argv]) == 2
        assert message in capsys.readouterr().err
