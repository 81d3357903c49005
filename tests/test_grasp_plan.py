"""Tests of planner.grasp_plan's file form: to_dict -> JSON -> GraspPlan.from_dict / load_plan, and GraspPlan.verify.

``palmgrasp verify`` itself is tested in test_cli_verify.py.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest
from golden_plans import plan_file

from planner import GraspPlanner, PlannerOptions, __version__, load_problem
from planner.data import data_dir
from planner.exceptions import InputError, RobotError
from planner.grasp_plan import PLAN_FORMAT_VERSION, GraspPlan, PlanStatus, load_plan
from planner.verification import VerificationReport


@pytest.fixture(scope="module")
def carton():
    return plan_file(data_dir("problems") / "baxter_carton.toml")


@pytest.fixture(scope="module")
def refused():
    return plan_file(data_dir("problems") / "baxter_too_narrow.toml")


@pytest.fixture(scope="module")
def unverified():
    """Just out of reach, with the IK screen off: the NLP runs and its posture fails the verification."""
    problem = load_problem("baxter_just_out_of_reach")
    plan = GraspPlanner(problem.robot, PlannerOptions(screen_distance_m=1e9, time_budget_s=None)).plan(problem)
    assert plan.status is PlanStatus.NOT_VERIFIED and plan.q
    return plan


def round_trip(plan: GraspPlan) -> GraspPlan:
    return GraspPlan.from_dict(json.loads(json.dumps(plan.to_dict(), allow_nan=False)))


def test_to_dict_names_its_format_and_the_palmgrasp_that_wrote_it(carton):
    d = carton.to_dict()
    assert d["format_version"] == PLAN_FORMAT_VERSION == 1 and d["palmgrasp_version"] == __version__


@pytest.mark.parametrize("which", ["carton", "refused", "unverified"])
def test_a_plan_reads_back_as_it_was_written(which, request):
    """Verified, refused before any solve, and solved but not verified: from_dict(to_dict()) is the same plan,
    field by field (arrays exactly, enums as enums)."""
    plan = request.getfixturevalue(which)
    back = round_trip(plan)
    assert back.to_dict() == plan.to_dict()
    assert back.status is plan.status and isinstance(back.status, PlanStatus)
    assert back.problem == dataclasses.replace(plan.problem, source_file=None)  # where it was read is not kept
    for arm in plan.q:
        np.testing.assert_array_equal(back.q[arm], plan.q[arm])
        np.testing.assert_array_equal(back.palm_poses[arm], plan.palm_poses[arm])
        np.testing.assert_array_equal(back.palm_mounts[arm].T_parent_palm, plan.palm_mounts[arm].T_parent_palm)
    if plan.verification is not None:
        assert isinstance(back.verification, VerificationReport)
        assert back.verification.checks == plan.verification.checks
        np.testing.assert_array_equal(back.verification.critical_point, plan.verification.critical_point)
        assert back.solver == plan.solver
    assert back.candidates == plan.candidates
    assert back.summary() == plan.summary()


@pytest.mark.parametrize("which", ["carton", "unverified"])
def test_a_planners_plan_computes_its_required_friction_when_first_read(which, request):
    """The plan holds a Deferred: its value is planner.required_friction of the plan's own palm poses, bit
    for bit, computed once; a pickle (the batch module's, which sends the problem's read-only mappings) or a copy
    made before the first read computes the same, one made after holds the value."""
    from planner import required_friction
    from planner.batch import dumps, loads
    from planner.deferred import Deferred

    problem = request.getfixturevalue(which).problem
    planner = GraspPlanner(problem.robot, PlannerOptions(screen_distance_m=1e9, time_budget_s=None))
    plan = planner.plan(problem)
    assert isinstance(plan.friction, Deferred) and not plan.friction.computed
    early = loads(dumps(plan))
    shallow = copy.copy(plan)
    first, second = (plan.palm_poses[arm] for arm in planner.robot.arms)
    expected = required_friction(first, second, plan.problem.palm_radius)
    assert 0.0 < expected < math.inf
    assert plan.required_friction == expected and plan.friction.computed
    assert plan.required_friction is plan.friction.get()  # computed once: the same float object
    late = loads(dumps(plan))
    assert late.friction.computed and late.required_friction == expected  # the pickle holds the value
    assert not early.friction.computed and early.required_friction == expected
    assert shallow.required_friction == expected and round_trip(plan).required_friction == expected


def test_load_plan_reads_the_json_of_palmgrasp_plan(tmp_path, carton):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(carton.to_dict(), indent=2))
    assert load_plan(path).to_dict() == carton.to_dict()


def test_a_reread_plan_verifies_as_it_did(carton, unverified):
    """GraspPlan.verify re-runs every check from the joint targets alone: the same verdicts and margin."""
    for plan in (carton, unverified):
        report = round_trip(plan).verify()
        assert [(c.name, c.passed) for c in report.checks] == [(c.name, c.passed) for c in plan.verification.checks]
        assert report.margin == pytest.approx(plan.margin, abs=1e-12)


def test_a_moved_joint_target_is_caught(carton):
    d = carton.to_dict()
    d["joint_targets"]["left_w1"] += 0.01
    report = GraspPlan.from_dict(d).verify()
    assert not report.passed and {"contact_plane_left", "normal_left"} <= {c.name for c in report.failures}


def test_verify_on_another_robot_and_without_a_posture(carton, refused, tmp_path):
    copy_file = tmp_path / "baxter_copy.toml"  # the same setup, moved: its URDF is example-robot-data's
    copy_file.write_text((data_dir("robots") / "baxter.toml").read_text())
    assert carton.verify(str(copy_file)).passed
    with pytest.raises(InputError, match="are not those of robot 'dual_ur5': missing left_shoulder_pan_joint"):
        carton.verify("dual_ur5")
    with pytest.raises(InputError, match="no posture to verify"):
        refused.verify()
    d = carton.to_dict()
    d["faces"] = {"left": "+y", "other": "-y"}
    with pytest.raises(InputError, match="faces"):
        GraspPlan.from_dict(d).verify()
    d["robot"] = str(tmp_path / "gone.toml")
    with pytest.raises(RobotError, match="not found"):
        GraspPlan.from_dict(d).verify()


def broken(plan: GraspPlan, edit) -> dict:
    d = copy.deepcopy(plan.to_dict())
    edit(d)
    return d


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.pop("format_version"), "format_version: missing: not a palmgrasp plan"),
    (lambda d: d.update(format_version=2), "format_version: 2 is newer than this palmgrasp reads"),
    (lambda d: d.update(format_version="1"), "format_version"),
    (lambda d: d.update(surprise=1), "surprise: unknown key"),
    (lambda d: d.update(status="great"), "status: must be one of"),
    (lambda d: d["q"].update(left=[0.0]), r"q.left: expected 7 values"),
    (lambda d: d["q"].pop("right"), "q: must have the arms of arm_joints"),
    (lambda d: d["palm_poses"]["left"].pop(), r"palm_poses.left: expected 4 rows"),
    (lambda d: d["palm_poses"]["left"][0].__setitem__(0, 2.0), "palm_poses.left"),
    (lambda d: d["faces"].update(left="+w"), "faces.left: must be one of"),
    (lambda d: d["solver"].update(clearance="sometimes"), "solver.clearance: must be one of"),
    (lambda d: d["verification"].update(passed=False), "verification.passed: says False but the checks say True"),
    (lambda d: d["verification"]["checks"][0].pop("passed"), r"verification.checks\[0\].passed: missing"),
    (lambda d: d["candidates"][0].update(outcome="maybe"), r"candidates\[0\].outcome: must be one of"),
    (lambda d: d["problem"].update(mu=-1.0), "problem"),
    (lambda d: d.update(joint_targets={"left_s0": "zero"}), "joint_targets.left_s0"),
])
def test_a_malformed_plan_names_the_key(carton, edit, message):
    with pytest.raises(InputError, match=message):
        GraspPlan.from_dict(broken(carton, edit), where="plan.json")


def test_non_finite_values_read_back(unverified):
    """Values written as null because they were not finite come back as such: an infinite required friction
    where there are palm poses, NaN check values."""
    d = unverified.to_dict()
    d["required_friction"] = None
    d["verification"]["checks"][1]["value"] = None
    back = GraspPlan.from_dict(d)
    assert back.required_friction == math.inf and math.isnan(back.verification.checks[1].value)


def test_load_plan_of_a_missing_or_unreadable_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_plan(tmp_path / "nope.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_plan(tmp_path / "bad.json")
