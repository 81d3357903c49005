"""Tests of planner.pick.collisions: posture contacts, and the step-bound proof against a dense check."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from planner import load_problem
from planner.pick.collisions import Carried, PickCollisions
from planner.robot_model import load_robot


@pytest.fixture(scope="module")
def baxter():
    robot = load_robot("baxter")
    return robot, PickCollisions(robot)


def dense_min_distance(robot, problem, a, b, n=40):
    """The smallest coal distance between the arms' geometry and the box along the joint segment a-b."""
    data, gdata = robot.model.createData(), pin.GeometryData(robot.collision_model)
    box, T_box = coal.Box(*problem.box.size), problem.box.pose
    palms = {p.frame for p in robot.palms.values()}
    best = np.inf
    for u in np.linspace(0.0, 1.0, n):
        pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata,
                                     robot.configuration(a + u * (b - a)))
        for g, obj in enumerate(robot.collision_model.geometryObjects):
            if obj.name in palms:
                continue
            M = gdata.oMg[g]
            d = coal.distance(obj.geometry, coal.Transform3s(M.rotation, M.translation), box,
                              coal.Transform3s(T_box[:3, :3], T_box[:3, 3]), coal.DistanceRequest(),
                              coal.DistanceResult())
            best = min(best, d)
    return best


def test_the_proof_never_clears_a_segment_that_touches(baxter):
    """Random joint segments near the carton: whenever the proof says clear, a dense check agrees."""
    robot, collisions = baxter
    problem = load_problem("baxter_carton")
    scene = collisions.scene(problem)
    rng = np.random.default_rng(4)
    proven = touched = 0
    for _ in range(15):
        a = np.clip(robot.home + rng.normal(0, 0.6, robot.nv), robot.lower, robot.upper)
        b = np.clip(a + rng.normal(0, 0.05, robot.nv), robot.lower, robot.upper)
        if collisions.contacts(a, problem) or collisions.contacts(b, problem):
            continue
        ok, _ = collisions.certify(scene, collisions.snapshot(scene, a), collisions.snapshot(scene, b), np.abs(b - a))
        if ok:
            proven += 1
            assert dense_min_distance(robot, problem, a, b) > 0.0
        else:
            touched += 1
    assert proven > 0


def test_the_proof_refuses_a_segment_through_the_box(baxter):
    robot, collisions = baxter
    problem = load_problem("baxter_carton")
    scene = collisions.scene(problem)
    a, b = robot.home.copy(), robot.home.copy()
    i = robot.arm_joint_indices["left"][0]
    a[i], b[i] = 0.6, -0.6  # the left shoulder sweeps the forearm across the carton
    ok, why = collisions.certify(scene, collisions.snapshot(scene, a), collisions.snapshot(scene, b), np.abs(b - a))
    assert not ok and "/box" in why


def test_contacts_palms_against_the_box_only_when_asked(baxter):
    robot, collisions = baxter
    problem = load_problem("baxter_carton")
    assert "left_palm/box" in collisions.contacts(robot.rest, problem, palms_vs_box=True)
    assert "left_palm/box" not in collisions.contacts(robot.rest, problem)
    assert collisions.contacts(robot.home, problem, palms_vs_box=True) == ()


def test_a_carried_box_is_checked_against_the_obstacles(baxter):
    from planner import Box, Obstacles

    robot, collisions = baxter
    problem = load_problem("baxter_carton")
    lid = Box((0.2, 0.2, 0.02), np.array([[1, 0, 0, 0.75], [0, 1, 0, 0], [0, 0, 1, 0.3], [0, 0, 0, 1.0]]))
    blocked = type(problem)(box=problem.box, mu=problem.mu, palm_radius=problem.palm_radius,
                            obstacles=Obstacles(boxes=(lid,)))
    raised = problem.box.pose.copy()
    raised[2, 3] += 0.05
    assert "box/obstacle 0" in collisions.contacts(robot.home, blocked, box_pose=raised)
    assert "box/obstacle 0" not in collisions.contacts(robot.home, blocked)
    palms = robot.palm_poses(robot.home)
    carried = Carried({arm: np.linalg.inv(T) @ problem.box.pose for arm, T in palms.items()}, False)
    scene = collisions.scene(blocked, carried=carried)
    assert any(scene.parts[j].name == "obstacle 0" for j in scene.second)
