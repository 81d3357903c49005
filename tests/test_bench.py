"""Tests of the benchmark suite: generator, stored subset, audit, sampling baseline, a tiny run, the CLI.

The audit is the benchmark's detector of false successes, so it is tested against
tampered plans: a joint target moved by 0.01 rad, a claimed margin that is off, wrong or
non-opposite faces, a joint beyond its URDF limit, a missing joint.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import time

import numpy as np
import pytest
from custom_robots import DUAL_KINOVA, TALOS, boxes_in_front

from planner import GraspPlanner, InputError, available_robots, load_problem
from planner.baselines import antipodal_grasp, sampling_grasp
from planner.benchmarks.audit import Auditor, joint_targets_of
from planner.benchmarks.progress import Progress
from planner.benchmarks.reference import ReferenceCache, ReferenceParams
from planner.benchmarks.report import PLOTS, markdown_table, text_table
from planner.benchmarks.runner import (
    BenchConfig,
    add_arguments,
    collided,
    config_from_args,
    method_names,
    problems_for,
    run_bench,
)
from planner.benchmarks.suite import (
    SuiteParams,
    beyond_reach,
    generate_suite,
    load_subset,
    workspace,
)
from planner.cli import main
from planner.robot_model import load_robot

SUITES = {robot: generate_suite(robot, 300 if robot == "baxter" else 200, 0) for robot in available_robots()}


# --------------------------------------------------------------------------------------
# Generator


def test_generator_is_deterministic_and_extends():
    again = generate_suite("baxter", 300, 0)
    assert [p.fingerprint() for p in again] == [p.fingerprint() for p in SUITES["baxter"]]
    assert [p.fingerprint() for p in generate_suite("baxter", 20, 0)] == [p.fingerprint() for p in again[:20]]
    other = generate_suite("baxter", 20, 1)
    assert all(a.fingerprint() != b.fingerprint() for a, b in zip(other, again, strict=False))
    assert SuiteParams().key() == SuiteParams().key() != SuiteParams(mus=(0.5,)).key()


def test_full_mode_counts():
    for robot in available_robots():
        n = len(problems_for(BenchConfig(robots=(robot,)), robot))
        assert n >= (300 if robot == "baxter" else 200)


@pytest.mark.parametrize("robot", available_robots())
def test_suite_variety(robot):
    suite = SUITES[robot]
    space = workspace(robot)
    # Narrow axes (no FCGC on that pair, 2a/mu) and boxes without any narrow axis.
    assert sum(p.narrow_axes > 0 for p in suite) >= 0.2 * len(suite)
    assert sum(p.narrow_axes == 0 for p in suite) >= 0.2 * len(suite)
    sizes = np.array([p.problem.box.size for p in suite])
    assert sizes.min() < 0.08 and sizes.max() > 0.5
    # Positions: every "beyond" box is outside an arm's reach sphere; the others spread around.
    beyond = [p for p in suite if p.position_class == "beyond"]
    assert len(beyond) >= 0.05 * len(suite) and all(beyond_reach(p.problem.box, space) for p in beyond)
    assert sum(p.position_class == "far" for p in suite) >= 0.15 * len(suite)
    centres = np.array([p.xyz_m for p in suite if p.position_class == "workspace"])
    assert np.all(np.abs(centres - space.centre) <= np.array(SuiteParams().workspace_half_m) + 1e-3)
    # Rotations: yaw-only and tilted ones, with a spread of angles.
    rpys = np.array([p.rpy_rad for p in suite])
    assert sum(p.rotation_class == "tilted" for p in suite) >= 0.15 * len(suite)
    assert np.ptp(rpys[:, 2]) > 2.5 and np.abs(rpys[:, :2]).max() > 0.3
    assert all(p.rpy_rad[:2] == (0.0, 0.0) for p in suite if p.rotation_class != "tilted")
    assert {p.problem.mu for p in suite} == set(SuiteParams().mus)
    assert {p.problem.palm_radius for p in suite} == set(SuiteParams().palm_radii_m)


def test_box_distance():
    box = SUITES["baxter"][1].problem.box
    assert box.distance(box.pose[:3, 3]) == 0.0
    point = box.pose[:3, 3] + box.pose[:3, 0] * (box.half_size[0] + 0.1)
    assert box.distance(point) == pytest.approx(0.1, abs=1e-12)


def test_stored_subset_is_the_generators(tmp_path):
    for robot in available_robots():
        stored = load_subset(robot)
        assert len(stored) >= 6
        generated = generate_suite(robot, len(stored), 0)
        assert [p.id for p in stored] == [p.id for p in generated]
        assert [p.fingerprint() for p in stored] == [p.fingerprint() for p in generated]
        assert [p.position_class for p in stored] == [p.position_class for p in generated]
        assert [p.rotation_class for p in stored] == [p.rotation_class for p in generated]
    # The problem round-trips through its file text, the box pose bit for bit.
    path = tmp_path / "p.toml"
    problem = SUITES["dual_ur5"][3].problem
    path.write_text(problem.to_toml())
    loaded = load_problem(path)
    assert loaded.box == problem.box and loaded.labels == problem.labels


# --------------------------------------------------------------------------------------
# Audit


@pytest.fixture(scope="module")
def carton():
    problem = load_problem("baxter_carton")
    plan = GraspPlanner(problem.robot).plan(problem)
    assert plan.success
    return plan.problem, plan, Auditor("baxter")  # the problem as planned (palm radius resolved)


def test_audit_accepts_a_verified_plan(carton):
    problem, plan, auditor = carton
    result = auditor.audit(plan.joint_targets, plan.faces, problem, plan.margin, plan.palm_mounts)
    assert result.passed, result.failures
    for arm, T in result.palm_poses.items():
        np.testing.assert_allclose(T, plan.palm_poses[arm], atol=1e-9, rtol=0)
    assert result.margin == pytest.approx(plan.margin, abs=1e-9)


def test_audit_catches_a_joint_moved_by_001_rad(carton):
    problem, plan, auditor = carton
    for arm, names in plan.arm_joints.items():
        tampered = dict(plan.joint_targets)
        tampered[names[1]] += 0.01
        result = auditor.audit(tampered, plan.faces, problem, plan.margin, plan.palm_mounts)
        assert not result.passed
        assert any(f.startswith(f"contact_plane:{arm}") for f in result.failures)
        assert any(f.startswith(f"normal:{arm}") for f in result.failures)


def test_audit_catches_other_tampering(carton):
    problem, plan, auditor = carton
    def failures(targets=None, faces=None, margin=plan.margin, mounts=plan.palm_mounts):
        return auditor.audit(targets or plan.joint_targets, faces or plan.faces, problem, margin, mounts).failures

    assert any(f.startswith("margin_agrees") for f in failures(margin=plan.margin + 1e-4))
    assert any(f.startswith("margin_agrees") for f in failures(margin=None))
    swapped = {arm: ("-" if f[0] == "+" else "+") + f[1] for arm, f in plan.faces.items()}
    assert any(f.startswith("contact_plane") for f in failures(faces=swapped))
    assert any(f.startswith("faces") for f in failures(faces={"left": "+y", "right": "+y"}))
    beyond = dict(plan.joint_targets)
    beyond["left_e1"] = 3.2  # Baxter's URDF limit is 2.618 rad
    assert any(f.startswith("joint_limit:left_e1") for f in failures(targets=beyond))
    missing = {k: v for k, v in plan.joint_targets.items() if k != "right_w2"}
    assert "joint_missing:right_w2" in failures(targets=missing)
    moved = {arm: type(m)(m.parent_frame, m.T_parent_palm + _shift(0.001))
             for arm, m in plan.palm_mounts.items()}
    assert "palm_mount:left" in failures(mounts=moved)


def _shift(dz: float) -> np.ndarray:
    T = np.zeros((4, 4))
    T[2, 3] = dz
    return T


def test_joint_targets_of_names_the_baseline_vector(carton):
    problem, _plan, auditor = carton
    robot = load_robot("baxter")
    base = antipodal_grasp(robot, problem)
    assert base.success
    targets = joint_targets_of(robot, base.theta)
    assert auditor.audit(targets, base.faces, problem, base.margin).passed


# --------------------------------------------------------------------------------------
# Sampling baseline


def test_sampling_respects_its_budget_and_stops_at_the_bound(carton):
    problem, plan, _ = carton
    robot = load_robot("baxter")
    hard = SUITES["baxter"][4]  # in front but no verified IK posture on any pair
    for budget in (0.05, 0.3):
        t0 = time.perf_counter()
        result = sampling_grasp(robot, hard.problem, budget_s=budget, seed=1)
        elapsed = time.perf_counter() - t0
        assert result.attempts > 1
        per_attempt = elapsed / result.attempts
        assert result.time_s <= budget + 3 * per_attempt + 0.02  # it stops after the sample that crosses it
    easy = sampling_grasp(robot, problem, budget_s=5.0)
    assert easy.success and easy.attempts == 1 and easy.time_s < 1.0  # the centres reach the bound at once
    assert easy.margin == pytest.approx(plan.margin_bound, abs=1e-6)
    with pytest.raises(InputError, match="budget_s"):
        sampling_grasp(robot, problem, budget_s=0.0)


# --------------------------------------------------------------------------------------
# A tiny run


def test_tiny_run_writes_every_field(tmp_path):
    config = BenchConfig(robots=("baxter",), problems=3, budgets=(2.0, 3.0), reference=ReferenceParams(starts=0),
                         budget_cap_s=5.0,
                         out=tmp_path / "out", figures=tmp_path / "figs", progress=False)
    report = run_bench(config)
    data = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert data["config"]["drake"] is True  # the test extra installs drake: CI runs the baseline
    assert data["methods"] == method_names((2.0, 3.0), drake=True) == ["planner", "planner_no_clearance", "antipodal",
                                                                        "drake", "sampling_2x", "sampling_3x"]
    setup = data["setups"]["baxter"]
    assert setup["n_problems"] == 3 and len(data["records"]) == 18 and len(data["problems"]) == 3
    for m in data["methods"]:
        stats = setup["methods"][m]
        for key in ("success_rate", "successes_on_feasible", "false_successes", "collision_failures",
                    "beyond_reference", "best_found", "time_median_s", "time_p90_s", "time_median_feasible_s",
                    "margin_ratio_median", "margin_ratio_p10"):
            assert key in stats
        assert stats["false_successes"] == 0
        if m != "planner":
            assert "planner_time_ratio" in stats and "planner_margin_ratio_median" in stats
    assert set(setup["targets"]) == {"success_rate", "more_than_antipodal", "margin_ratio_median", "margin_ratio_p10",
                                     "time_median_s", "time_p90_s", "drake_time_ratio", "over_budget",
                                     "false_successes"}
    assert setup["over_budget"] == 0 and setup["budget_s"] > 0
    # The reference is the best audited margin of every method: none beats it, and it names who found it.
    refs = {r["problem"]: r["reference_margin"] for r in data["records"]}
    for r in data["records"]:
        if r["margin"] is not None:
            assert r["reference_feasible"] and r["margin"] <= refs[r["problem"]] + 1e-12
    assert sum(setup["reference_methods"].values()) == setup["n_reference_feasible"]
    feasible = {r["problem"] for r in data["records"] if r["reference_feasible"]}
    planner_times = [r["time_s"] for r in data["records"] if r["method"] == "planner" and r["problem"] in feasible]
    assert setup["budget_base_s"] == pytest.approx(float(np.median(planner_times)))
    assert setup["sampling_budgets_s"]["sampling_2x"] == pytest.approx(min(2.0 * setup["budget_base_s"], 5.0))
    # The longer budget runs on the reference-feasible problems only.
    longer = [r for r in data["records"] if r["method"] == "sampling_3x"]
    assert all((r["time_s"] is None) == (r["problem"] not in feasible) for r in longer)
    assert all(r["time_s"] is not None for r in data["records"] if r["method"] == "sampling_2x")
    for key in ("problem", "method", "success", "audit_passed", "false_success", "margin", "time_s",
                "reference_feasible", "reference_margin"):
        assert all(key in r for r in data["records"])
    assert setup["n_reference_feasible"] >= 1  # baxter-0001 is an easy carton
    for folder in ("out", "figs"):
        for name in PLOTS:
            assert (tmp_path / folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = text_table(report)
    assert "sampling_2x" in table and "planner" in table
    assert markdown_table(report).startswith("| setup |")
    # The references were cached: a second lookup finds every problem.
    cache = ReferenceCache(tmp_path / "out", "baxter", 0, SuiteParams().key(), ReferenceParams(starts=0))
    assert all(cache.get(p) is not None for p in generate_suite("baxter", 3, 0))


def test_every_timed_call_runs_with_the_garbage_collector_paused(tmp_path, monkeypatch):
    """The bench times each method's call with Python's cyclic collector off (``collector_paused``, as timeit does),
    so a collection of the process's heap (17-111 ms measured) lands between the calls, not in one method's time;
    the collector is on again after each call, and a collector the caller turned off stays off."""
    import gc

    import planner.baselines as baselines
    from planner.benchmarks.drake_baseline import DrakeBaseline
    from planner.benchmarks.runner import collector_paused

    seen: dict[str, list[bool]] = {}

    def spy(name, function):
        def call(*args, **kwargs):
            seen.setdefault(name, []).append(gc.isenabled())
            return function(*args, **kwargs)
        return call

    monkeypatch.setattr(GraspPlanner, "plan", spy("plan", GraspPlanner.plan))
    monkeypatch.setattr(baselines, "antipodal_grasp", spy("antipodal", baselines.antipodal_grasp))
    monkeypatch.setattr(baselines, "sampling_grasp", spy("sampling", baselines.sampling_grasp))
    monkeypatch.setattr(DrakeBaseline, "solve", spy("drake", DrakeBaseline.solve))
    assert gc.isenabled()
    run_bench(BenchConfig(robots=("baxter",), problems=2, budgets=(2.0,), reference=ReferenceParams(starts=0),
                          budget_cap_s=0.5, out=tmp_path / "out", progress=False))
    assert gc.isenabled()
    assert {"antipodal", "sampling", "drake"} <= set(seen) and all(not on for on in seen["antipodal"] + seen["drake"])
    assert not any(seen["sampling"])
    assert seen["plan"].count(False) >= 4  # both planners on both problems (the warm-up and references run with it on)
    gc.disable()
    try:
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()


# --------------------------------------------------------------------------------------
# Options and the CLI


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


def test_options():
    config = config_from_args(_args("--quick"))
    assert config.budgets == (10.0,) and config.reference_params() == ReferenceParams(starts=0)
    assert config.budget_cap_s == 1.0 and config_from_args(_args()).budget_cap_s is None
    assert len(problems_for(config, "baxter")) == len(load_subset("baxter"))
    config = config_from_args(_args("--robot", "dual_ur5", "--problems", "5", "--budget", "3,30", "--seed", "2"))
    assert config.robots == ("dual_ur5",) and config.budgets == (3.0, 30.0) and config.seed == 2
    assert [p.id for p in problems_for(config, "dual_ur5")] == [f"dual_ur5-000{i}" for i in range(5)]
    assert config_from_args(_args()).reference_params() == ReferenceParams()
    assert config_from_args(_args("--allow-stale-references")).allow_stale_references
    with pytest.raises(InputError, match="robot"):
        config_from_args(_args("--robot", "nope"))
    with pytest.raises(InputError, match="not found"):
        config_from_args(_args("--robot", "no/such/setup.toml"))
    # A setup file: its path goes to the planner, its stem names its problems; quick mode generates a few.
    config = config_from_args(_args("--robot", str(DUAL_KINOVA), "--quick"))
    assert config.robots == (str(DUAL_KINOVA),)
    assert [p.id for p in problems_for(config, str(DUAL_KINOVA))] == [f"dual_kinova-000{i}" for i in range(8)]
    assert {p.robot for p in problems_for(config, str(DUAL_KINOVA))} == {str(DUAL_KINOVA)}
    with pytest.raises(InputError, match="problems"):
        config_from_args(_args("--problems", "0"))
    with pytest.raises(InputError, match="budget"):
        config_from_args(_args("--budget", "ten"))
    with pytest.raises(InputError, match="budget"):
        config_from_args(_args("--budget", "-1"))
    assert config_from_args(_args("--budget-cap", "1.5")).budget_cap_s == 1.5
    with pytest.raises(InputError, match="budget-cap"):
        config_from_args(_args("--budget-cap", "0"))
    with pytest.raises(InputError, match="reference-starts"):
        config_from_args(_args("--reference-starts", "-1"))


def test_cli_bad_option_is_a_one_line_error(capsys):
    assert main(["bench", "--robot", "nope"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "unknown robot setup 'nope'" in captured.err


def test_progress_bar_writes_lines_to_a_log():
    stream = io.StringIO()
    with Progress(stream=stream, interval_s=0.0) as bar:
        for i in range(3):
            bar.update(i + 1, 3, "task")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("task") and "3/3" in lines[-1]
    silent = io.StringIO()
    Progress(stream=silent, enabled=False).update(1, 1, "task")
    assert silent.getvalue() == ""


def test_reference_cache_round_trip_and_staleness(tmp_path):
    from planner.benchmarks.reference import Reference, planner_sources

    problem = SUITES["baxter"][1]
    cache = ReferenceCache(tmp_path, "baxter", 0, "k", ReferenceParams(starts=1))
    fresh = Reference(True, 0.05, {"left": "+y", "right": "-y"}, 1, 0.1, planner_sources())
    cache.put(problem, fresh)
    cache.put(SUITES["baxter"][2], Reference(True, 0.05, {}, 1, 0.1, "another-planner"))
    cache.save()
    again = ReferenceCache(tmp_path, "baxter", 0, "k", ReferenceParams(starts=1))
    assert again.get(problem) == fresh
    assert again.get(SUITES["baxter"][2]) is None  # computed by other planner sources: stale
    assert again.get(SUITES["baxter"][2], allow_stale=True).planner_sources == "another-planner"
    assert again.get(SUITES["baxter"][3]) is None  # never computed
    moved = SUITES["dual_ur5"][1]
    again.entries[moved.id] = again.entries[problem.id]
    assert again.get(moved) is None  # same id, other problem data
    assert ReferenceCache(tmp_path, "baxter", 0, "k", ReferenceParams(starts=2)).get(problem) is None
    again.path.write_text("{not json")
    assert ReferenceCache(tmp_path, "baxter", 0, "k", ReferenceParams(starts=1)).entries == {}


def test_collision_failures_count_the_real_mesh_checks():
    from planner.benchmarks.runner import collided
    from planner.nlp import NLPOptions
    from planner.plan import GraspPlanner, PlannerOptions
    from planner.problem import load_problem
    from planner.verification import verify_grasp

    assert not collided(None)
    problem = load_problem("dual_ur5_crossed")  # the grasp NLP alone crosses the arms through the box
    planner = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))
    problem = problem.for_robot(planner.robot)  # the robot's palm radius (one palm)
    faces = {"left": "+y", "right": "-y"}
    # the NLP alone: no clearance rows, and no branch search (it finds +y/-y's aligned posture clear of the box)
    free = GraspPlanner(planner.robot, PlannerOptions(nlp=NLPOptions(clearance=None), time_budget_s=None,
                                                      branch_starts=0)).plan(dataclasses.replace(problem, faces=faces))
    report = verify_grasp(planner.robot, problem, faces, planner.robot.joint_vector(free.q), "n/a", True,
                          planner.collisions)
    assert collided(report)
    assert not collided(planner.plan(problem).verification)


def test_self_collision_failures_are_the_srdf_pairs():
    """Talos box 5 without collision avoidance: the forearm in the pelvis is a self-collision failure."""
    from planner.benchmarks.runner import self_collided
    from planner.nlp import NLPOptions
    from planner.plan import PlannerOptions

    assert not self_collided(None)
    problem = boxes_in_front(TALOS, 6, 11, (0.38, 0.0, -0.1), (0.08, 0.1, 0.1))[5]
    free = GraspPlanner(str(TALOS), PlannerOptions(nlp=NLPOptions(clearance=None))).plan(problem)
    assert collided(free.verification) and self_collided(free.verification)
    carton = GraspPlanner("baxter").plan(load_problem("baxter_carton"))
    assert not self_collided(carton.verification)


def test_a_tiny_run_on_a_setup_file(tmp_path):
    """``palmgrasp bench --robot FILE``: the setup named by its stem, its collision column with self-collisions."""
    config = BenchConfig(robots=(str(DUAL_KINOVA),), problems=1, budgets=(1.0,), reference=ReferenceParams(starts=0),
                         budget_cap_s=0.05, out=tmp_path / "out", progress=False)
    report = run_bench(config)
    assert list(report["setups"]) == ["dual_kinova"] and report["robot_sources"] == {"dual_kinova": str(DUAL_KINOVA)}
    stats = report["setups"]["dual_kinova"]["methods"]["planner"]
    assert stats["self_collision_failures"] <= stats["collision_failures"]
    assert {r["problem"] for r in report["records"]} == {"dual_kinova-0000"}
    assert f"{stats['collision_failures']} ({stats['self_collision_failures']} self)" in text_table(report)
