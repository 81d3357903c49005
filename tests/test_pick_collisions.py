"""Tests of planner.pick.collisions: posture contacts, and the step-bound proof against a dense check."""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest

from planner import load_problem
from planner.box import Box
from planner.pick.collisions import Carried, PickCollisions
from planner.robot_model import load_robot
from planner.transforms import pose_from_xyz_rpy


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



def test_the_carried_box_drift_is_a_slack_in_metres(baxter):
    """While the box is carried, each arm part against the box gets the box's drift relative to the palms as a
    constant slack (4 e: the distance may change by 2 e in each half of a stretch), not as a lever arm that a
    joint's travel would scale; nothing else gets one. With no joint travel a stretch is proven only if the
    two end distances exceed that slack."""
    robot, collisions = baxter
    problem = load_problem("baxter_carton")
    palms = robot.palm_poses(robot.home)
    carried = Carried({arm: np.linalg.inv(T) @ problem.box.pose for arm, T in palms.items()}, False)
    scene = collisions.scene(problem, carried=carried, drift_m=1e-3)
    names = [p.name for p in scene.parts]
    box = names.index("box")
    arm_part = np.array([scene.parts[i].kind == "body" and scene.parts[i].arm is not None for i in scene.first])
    to_box = (scene.second == box) & arm_part  # the fixed body has no palm to drift from
    assert to_box.sum() > 10
    np.testing.assert_array_equal(scene.slack[to_box], 4e-3)
    np.testing.assert_array_equal(scene.slack[~to_box], 0.0)

    def proven(drift_m: float) -> bool:
        scene = collisions.scene(problem, carried=carried, drift_m=drift_m)
        snap = collisions.snapshot(scene, robot.home)
        return collisions.certify(scene, snap, snap, np.zeros(robot.nv))[0]

    assert proven(1e-9)  # the home posture is clear of the box: no travel, a tiny drift, proven
    assert not proven(1.0)  # a 1 m drift: the parts near the box are not

def test_the_proof_covers_the_robots_own_pairs(baxter):
    """Every pair the posture check checks (the robot's SRDF pairs: an arm against itself and against the
    fixed body too) is kept apart between checks, moved only by the joints that move one part against the
    other (a joint on both chains turns both rigidly)."""
    robot, collisions = baxter
    scene = collisions.scene(load_problem("baxter_carton"))
    names = [p.name for p in scene.parts]
    kept = {frozenset((names[i], names[j])): bounds for i, j, bounds in zip(scene.first, scene.second, scene.bounds,
                                                                            strict=True)}
    own = [p for p in robot.collision_pairs.checked if p.first in names and p.second in names]
    assert len(own) > 100  # Baxter checks 174 pairs, most of them an arm against itself or the body
    assert all(frozenset((p.first, p.second)) in kept for p in own)
    joint_of = {obj.name: int(obj.parentJoint) for obj in robot.collision_model.geometryObjects}
    model = robot.model
    for p in own:
        chains = []
        for name in (p.first, p.second):
            j, chain = joint_of[name], set()
            while j > 0:
                chain.add(j)
                j = int(model.parents[j])
            chains.append(chain)
        bounds = kept[frozenset((p.first, p.second))]
        for j in chains[0] & chains[1]:
            assert bounds[model.joints[j].idx_v] == 0.0
        for j in chains[0] ^ chains[1]:
            assert bounds[model.joints[j].idx_v] > 0.0


def test_a_posture_with_an_arm_in_the_body_is_not_clear(baxter):
    """The posture check of every pick stage finds the robot against itself and its fixed body, by the
    pairs an independent pinocchio model of the URDF and SRDF checks (a reach once ended with Baxter's
    left forearm in its torso: the posture check saw only arm against arm)."""
    from custom_robots import IndependentSelfCollision

    from planner.data import data_dir

    robot, collisions = baxter
    independent = IndependentSelfCollision(data_dir("robots") / "baxter.toml")
    problem = load_problem("baxter_carton")
    far = dataclasses.replace(problem, box=Box(problem.box.size, pose_from_xyz_rpy([3.0, 0.0, 0.5])))

    def across(pair: str) -> bool:  # one arm against the other
        return {name.split("_")[0] for name in pair.replace(" / ", "/").split("/")} == {"left", "right"}

    rng = np.random.default_rng(7)
    found = 0
    for _ in range(2000):
        theta = rng.uniform(robot.lower, robot.upper)
        hits = independent.collisions(dict(zip(robot.joint_names, theta, strict=True)), far.palm_radius)
        if not hits or any(across(h) for h in hits):
            continue  # wanted: postures where only an arm against itself or the body touches
        found += 1
        contacts = collisions.contacts(theta, far)
        assert contacts and not any(across(c) for c in contacts), (hits, contacts)
        if found == 10:
            break
    assert found == 10
