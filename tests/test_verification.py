"""The verification post-step (planner/verification.py): perturbations of a verified plan.

Start from the verified plan of ``baxter_carton`` and break one thing at a time; the
check that guards it must fail (and name the arm or joint), the others must not, and
``report.passed`` must flip. Perturbation sizes are chosen well beyond the tolerances
(1e-6 m / rad): 1e-3 rad of a joint moves a palm by ~1e-3 m / rad.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner.box import Box
from planner.collision import CollisionChecker
from planner.geometry.margin import closure_margin, required_friction
from planner.obstacles import Obstacles
from planner.plan import plan_grasp
from planner.problem import GraspProblem, load_problem
from planner.robot_model import load_robot
from planner.verification import Check, Tolerances, VerificationReport, verify_grasp

A = 0.06  # palm radius and inset [m]
MU = 0.5
ALL = {"solver", "joint_limits", "contact_plane_left", "normal_left", "inside_face_left", "contact_plane_right",
       "normal_right", "inside_face_right", "closure_margin", "paper_algorithm", "collision_box", "collision_arms",
       "collision_self", "collision_body"}


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def checker(robot):
    return CollisionChecker(robot)


@pytest.fixture(scope="module")
def plan(robot):
    problem = load_problem("baxter_carton").for_robot(robot)  # the robot's palm radius (one palm)
    assert (problem.mu, problem.palm_radius) == (MU, A)
    result = plan_grasp(problem.box, robot, problem.mu, problem.palm_radius)
    assert result.success
    return result


@pytest.fixture(scope="module")
def theta(robot, plan):
    return robot.joint_vector(plan.q)


def verify(robot, checker, plan, theta, *, box=None, mu=MU, obstacles=None, status="Solve_Succeeded",
           converged=True, tolerances=None) -> VerificationReport:
    problem = GraspProblem(box=box or plan.problem.box, mu=mu, palm_radius=A, obstacles=obstacles)
    return verify_grasp(robot, problem, plan.faces, theta, status, converged, checker, tolerances)


def failed(report: VerificationReport) -> set[str]:
    return {c.name for c in report.failures}


def test_the_plan_passes_every_check(robot, checker, plan, theta):
    report = verify(robot, checker, plan, theta)
    assert report.passed and not report.failures
    assert {c.name for c in report.checks} == ALL
    assert len(report.checks) == len(ALL)
    # Recomputed from the joint angles by pinocchio and the exact margin.
    poses = robot.palm_poses(theta)
    for arm in robot.arms:
        np.testing.assert_allclose(report.palm_poses[arm], poses[arm], atol=1e-12)
    assert report.margin == pytest.approx(closure_margin(poses["left"], poses["right"], A, MU), abs=1e-12)
    assert report.check("closure_margin").value == report.margin > 0.0
    # The critical point is on a palm rim: distance a from a palm centre, in its plane.
    c = report.critical_point
    assert any(abs(np.linalg.norm(c - T[:3, 3]) - A) < 1e-9 and abs(T[:3, 2] @ (c - T[:3, 3])) < 1e-9
               for T in poses.values())
    with pytest.raises(KeyError):
        report.check("no_such_check")


@pytest.mark.parametrize("joint", ["left_s1", "left_e1", "left_w1", "right_s0", "right_e0", "right_w0"])
def test_moving_one_joint_breaks_that_arms_contact(robot, checker, plan, theta, joint):
    k = robot.joint_names.index(joint)
    arm = "left" if joint.startswith("left") else "right"
    moved = theta.copy()
    moved[k] += 1e-3  # [rad]
    report = verify(robot, checker, plan, moved)
    assert not report.passed
    broken = failed(report)
    assert broken & {f"contact_plane_{arm}", f"normal_{arm}"}
    assert broken <= {f"contact_plane_{arm}", f"normal_{arm}"}  # nothing else, in particular not the other arm
    for name in broken:
        check = report.check(name)
        assert arm in check.detail and check.value > check.tolerance
    # A rotation by 1e-3 rad about one axis turns the normal by at most 1e-3 rad.
    assert 1e-6 < report.check(f"normal_{arm}").value <= 1e-3 * (1 + 1e-9)
    # The same step passes with tolerances above it.
    loose = Tolerances(contact_m=1e-2, normal_rad=1e-2)
    assert verify(robot, checker, plan, moved, tolerances=loose).passed


@pytest.mark.parametrize("joint", ["left_w2", "right_w2"])
def test_spinning_the_palm_about_its_normal_keeps_the_grasp(robot, checker, plan, theta, joint):
    """The last wrist joint turns the palm about its own normal (Baxter's palm is on its axis)."""
    moved = theta.copy()
    moved[robot.joint_names.index(joint)] += 0.3
    assert verify(robot, checker, plan, moved).passed


@pytest.mark.parametrize("joint", ["left_w2", "right_w2"])
def test_a_joint_beyond_its_limit_fails_joint_limits(robot, checker, plan, theta, joint):
    k = robot.joint_names.index(joint)
    beyond = theta.copy()
    beyond[k] = robot.upper[k] + 1e-4
    report = verify(robot, checker, plan, beyond)
    assert failed(report) == {"joint_limits"}  # w2 spins the palm: only the limit is violated
    assert not report.collisions_alone
    check = report.check("joint_limits")
    assert check.value == pytest.approx(1e-4, abs=1e-12) and check.tolerance == 1e-6
    assert joint in check.detail
    assert not report.passed
    below = theta.copy()
    below[k] = robot.lower[k] - 1e-4
    assert failed(verify(robot, checker, plan, below)) == {"joint_limits"}
    # Within the 1e-6 rad tolerance it passes.
    within = theta.copy()
    within[k] = robot.upper[k] + 5e-7
    assert verify(robot, checker, plan, within).passed


def test_palm_centre_outside_the_inset_face_fails_inside_face(robot, checker, plan, theta):
    """The palms' faces +y/-y span the box's x and z; shrink x so the half extent minus the inset is < 0."""
    assert set(plan.faces.values()) == {"+y", "-y"}
    _, sy, sz = plan.problem.box.size
    small = Box(size=(2 * A - 0.01, sy, sz), pose=plan.problem.box.pose)
    report = verify(robot, checker, plan, theta, box=small)
    assert failed(report) == {"inside_face_left", "inside_face_right"}
    for arm in robot.arms:
        check = report.check(f"inside_face_{arm}")
        assert check.value >= 0.005 - 1e-4  # the centre is >= ~5 mm beyond the inset edge [m]
    # Sliding the box along x until the centres are 1e-5 m beyond the inset edge also fails them.
    poses = robot.palm_poses(theta)
    face = plan.problem.box.face("+y")
    F = face.T_world_face
    x_axis = plan.problem.box.pose[:3, 0]
    k = int(np.argmax([abs(F[:3, 0] @ x_axis), abs(F[:3, 1] @ x_axis)]))  # the face axis along box x
    offset = float(F[:3, k] @ (poses["left"][:3, 3] - F[:3, 3]))
    shift = (face.half_extents[k] - A) - abs(offset) + 1e-5
    moved = plan.problem.box.pose.copy()
    moved[:3, 3] -= (1.0 if offset >= 0 else -1.0) * shift * F[:3, k]
    report = verify(robot, checker, plan, theta, box=Box(size=plan.problem.box.size, pose=moved))
    assert "inside_face_left" in failed(report)
    assert report.check("inside_face_left").value == pytest.approx(1e-5, abs=1e-9)
    assert failed(report) <= {"inside_face_left", "inside_face_right"}


def test_too_little_friction_is_not_an_fcgc(robot, checker, plan, theta):
    report = verify(robot, checker, plan, theta, mu=0.2)  # 2a/mu = 0.6 m > the 0.4 m width
    assert failed(report) == {"closure_margin", "paper_algorithm"}
    assert report.margin < 0.0 and report.check("closure_margin").value == report.margin
    assert report.check("paper_algorithm").value.startswith("not FCGC")
    assert not report.passed
    # Both checks switch at the required friction (0.3 for coaxial palms 0.4 m apart: 2a/w).
    poses = robot.palm_poses(theta)
    mu_star = required_friction(poses["left"], poses["right"], A)
    assert mu_star == pytest.approx(2 * A / 0.4, rel=1e-6)
    assert failed(verify(robot, checker, plan, theta, mu=mu_star * (1 - 1e-3))) == {"closure_margin",
                                                                                  "paper_algorithm"}
    assert verify(robot, checker, plan, theta, mu=mu_star * (1 + 1e-3)).passed


def test_unconverged_solver_fails_the_solver_check(robot, checker, plan, theta):
    report = verify(robot, checker, plan, theta, status="Maximum_Iterations_Exceeded", converged=False)
    assert failed(report) == {"solver"}
    assert report.check("solver").value == "Maximum_Iterations_Exceeded"
    assert report.check("solver").tolerance is None
    assert not report.passed


def test_an_obstacle_around_a_forearm_fails_collision_obstacles(robot, checker, plan, theta):
    """The carton, and an obstacle box around the left forearm: only the obstacle check fails."""
    placement = None
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.configuration(theta))
    for obj in robot.collision_model.geometryObjects:
        if obj.name == "left_lower_forearm_0":
            placement = (data.oMi[obj.parentJoint] * obj.placement).homogeneous
    assert placement is not None
    pose = np.eye(4)
    pose[:3, 3] = placement[:3, 3]
    report = verify(robot, checker, plan, theta, obstacles=Obstacles(boxes=(Box(size=(0.05, 0.05, 0.05), pose=pose),)))
    assert failed(report) == {"collision_obstacles"} and report.collisions_alone
    assert "left_lower_forearm_0/obstacle 0" in report.check("collision_obstacles").detail
    assert report.check("collision_obstacles").value >= 1.0


def test_a_box_reaching_back_to_the_forearms_fails_collision_box(robot, checker, plan, theta):
    """The carton stretched 0.8 m back towards the robot (same +y/-y face planes, the palms still inside
    their faces): it reaches the shoulders and the torso, and only the box collision check fails."""
    box = plan.problem.box
    sx, sy, sz = box.size
    pose = box.pose.copy()
    pose[:3, 3] -= 0.4 * box.pose[:3, 0]
    report = verify(robot, checker, plan, theta, box=Box(size=(sx + 0.8, sy, sz), pose=pose))
    assert failed(report) == {"collision_box"} and report.collisions_alone
    contacts = report.check("collision_box").detail
    assert "left_upper_shoulder_0" in contacts and "torso_0" in contacts, contacts
    assert report.check("collision_box").value >= 1.0


def test_joint_names_name_each_entry_of_the_joint_vector(robot):
    names = robot.joint_names
    assert names == tuple(robot.model.names[1:])
    assert len(names) == robot.nv


def test_joint_names_of_a_two_copy_setup():
    ur5 = load_robot("dual_ur5")
    names = ur5.joint_names
    assert len(names) == ur5.nv
    model = ur5.model
    for jid in range(1, model.njoints):
        assert names[model.joints[jid].idx_v] == model.names[jid]


def test_to_dict_is_plain_json(robot, checker, plan, theta):
    for report in (verify(robot, checker, plan, theta), verify(robot, checker, plan, theta, mu=0.2,
                                                               converged=False, status="Infeasible")):
        d = report.to_dict()
        back = json.loads(json.dumps(d, allow_nan=False))
        assert back["passed"] == report.passed
        assert [c["name"] for c in back["checks"]] == [c.name for c in report.checks]
        assert [c["passed"] for c in back["checks"]] == [c.passed for c in report.checks]
    # Non-finite values become None.
    assert Check("x", math.inf, 0.0, False).to_dict()["value"] is None
    assert Check("x", math.nan, None, False).to_dict()["value"] is None
    assert Check("x", "status", None, True).to_dict()["value"] == "status"
    json.dumps(Check("x", -math.inf, 0.0, False).to_dict(), allow_nan=False)


def test_collisions_alone_needs_a_failure_and_only_collision_ones():
    ok, box, limit = (Check("solver", "ok", None, True), Check("collision_box", 1.0, 0.0, False),
                      Check("joint_limits", 1e-3, 1e-6, False))
    report = lambda *checks: VerificationReport(checks, {}, 0.1, np.zeros(3))  # noqa: E731
    assert not report(ok).collisions_alone  # it passed
    assert report(ok, box).collisions_alone
    assert not report(ok, box, limit).collisions_alone and not report(ok, limit).collisions_alone
