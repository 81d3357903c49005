"""Tests of planner.clearance: the NLP's clearance rows are smooth lower bounds of coal's true distances."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
import pytest

from planner import Box, ClearanceUse, GraspProblem, InputError, plan_grasp
from planner.clearance import ClearanceOptions, box_distance_lower_numeric, clearance_layout, softmin
from planner.nlp import GraspNLP, NLPOptions
from planner.obstacles import Obstacles
from planner.plan import GraspPlanner, PlannerOptions
from planner.problem import load_problem
from planner.robot_model import load_robot
from planner.transforms import make_transform, rot_z
from planner.verification import verify_grasp

K = ClearanceOptions().sharpness


def exact_box_distance(p: np.ndarray, B: np.ndarray, o: np.ndarray, half: np.ndarray) -> float:
    q = np.abs(B.T @ (p - o)) - half
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))


def test_box_distance_bound_is_below_the_exact_distance_and_tight_in_front_of_faces():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        B = rot_z(rng.uniform(-np.pi, np.pi))
        o, half = rng.uniform(-1, 1, 3), rng.uniform(0.05, 0.4, 3)
        p = o + rng.uniform(-1, 1, 3)
        exact = exact_box_distance(p, B, o, half)
        lower = box_distance_lower_numeric(p, B, o, half, K)
        assert lower <= exact + 1e-12
        q = np.abs(B.T @ (p - o)) - half
        if np.count_nonzero(q > 0) <= 1:  # in front of a face or inside: off by at most log(6)/k
            assert lower >= exact - math.log(6) / K - 1e-12


def test_softmin_brackets_the_minimum():
    rng = np.random.default_rng(2)
    x = ca.SX.sym("x", 50)
    f = ca.Function("f", [x], [softmin(x, K)])
    for _ in range(200):
        v = rng.uniform(-0.5, 0.5, 50)
        s = float(f(v))
        assert v.min() - math.log(50) / K - 1e-12 <= s <= v.min() + 1e-12


@pytest.fixture(scope="module")
def baxter_scene():
    robot = load_robot("baxter")
    box = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
    obstacles = Obstacles(table_height_m=-0.4, boxes=(Box((0.1, 0.1, 0.1), make_transform(None, (0.47, 0.42, 0.34))),))
    return robot, box, obstacles, GraspNLP(robot, table=True, n_obstacles=1)


def coal_distance(g1, M1: pin.SE3, g2, T2: np.ndarray | pin.SE3) -> float:
    T2 = T2.homogeneous if isinstance(T2, pin.SE3) else T2
    return coal.distance(g1, coal.Transform3s(M1.rotation, M1.translation), g2,
                         coal.Transform3s(T2[:3, :3], T2[:3, 3]), coal.DistanceRequest(), coal.DistanceResult())


def test_clearance_rows_never_exceed_coal_distances(baxter_scene):
    """At random postures each row is <= the true (coal) distance of the geometry it guards, when separated."""
    robot, box, obstacles, nlp = baxter_scene
    faces = (box.face("+y"), box.face("-y"))
    spheres = robot.spheres
    layout = clearance_layout(robot, spheres, ClearanceOptions())
    gm = robot.collision_model
    gd, data = pin.GeometryData(gm), robot.model.createData()
    arm_geometries = {s.geometry for s in spheres.spheres}
    fully_guarded = {g for g in arm_geometries
                     if all(i not in layout.palm_exempt for i, s in enumerate(spheres.spheres) if s.geometry == g)}
    left = {s.geometry for s in spheres.spheres if s.arm == "left"}
    right = arm_geometries - left
    obstacle = obstacles.boxes[0]
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        theta = rng.uniform(robot.lower, robot.upper)
        rows = nlp.clearances(theta, GraspProblem(box=box, mu=0.5, palm_radius=0.06, obstacles=obstacles), faces)
        pin.updateGeometryPlacements(robot.model, data, gm, gd, robot.configuration(theta))

        def geom(name):
            gid = gm.getGeometryId(name)
            return gm.geometryObjects[gid].geometry, gd.oMg[gid]

        box_true = min(coal_distance(*geom(g), coal.Box(*box.size), box.pose) for g in fully_guarded)
        obstacle_true = min(coal_distance(*geom(g), coal.Box(*obstacle.size), obstacle.pose) for g in arm_geometries)
        arms_true = min(coal_distance(*geom(a), *geom(b)) for a in left for b in right)
        for row, true in (("clear_box", box_true), ("clear_obstacle_0", obstacle_true), ("clear_arms", arms_true)):
            if true > 0:
                assert rows[row] <= true + 1e-9, (row, rows[row], true)
                checked += 1
            else:
                assert rows[row] <= 0.0, (row, rows[row], true)
    assert checked > 60


def test_clearance_rows_are_smooth_enough_for_ipopt(baxter_scene):
    """IPOPT's constraint Jacobian of the clearance rows vs central finite differences at random points."""
    robot, box, obstacles, nlp = baxter_scene
    faces = (box.face("+y"), box.face("-y"))
    p = nlp.parameter_vector(GraspProblem(box=box, mu=0.5, palm_radius=0.06, obstacles=obstacles), faces)
    jac_g = nlp._solver.get_function("nlp_jac_g")
    n_rows = len(nlp.clearance_names)
    rng = np.random.default_rng(4)
    for _ in range(4):
        x = np.r_[rng.uniform(robot.lower, robot.upper), 0.0]
        _, J = (np.asarray(v) for v in jac_g(x, p))
        h = 1e-6
        fd = np.column_stack([(np.asarray(jac_g(x + h * e, p)[0]) - np.asarray(jac_g(x - h * e, p)[0])).ravel()
                              / (2 * h) for e in np.eye(len(x))])
        np.testing.assert_allclose(J[-n_rows:], fd[-n_rows:], atol=1e-5)  # h = 1e-6, curvature ~k = 1000/m


@pytest.mark.parametrize("name", ["baxter_on_table", "baxter_elbow_obstacle", "dual_ur5_crossed"])
def test_collision_free_grasp_differs_from_the_unconstrained_one(name):
    """The grasp NLP alone collides (real meshes); with collision avoidance the plan is verified and different."""
    problem = load_problem(name)
    planner = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None))  # no outcome that hangs on load
    robot = planner.robot
    free = GraspPlanner(robot, PlannerOptions(nlp=NLPOptions(clearance=None), time_budget_s=None)).plan(
        dataclasses.replace(problem, obstacles=None))
    assert free.q, "the unconstrained planner reached a posture"
    report = verify_grasp(robot, problem, free.faces, robot.joint_vector(free.q), "n/a", True, planner.collisions)
    collided = set(report.collisions)
    assert collided, f"{name}: the unconstrained grasp should collide"
    plan = planner.plan(problem)
    assert plan.success, plan.reason
    assert all(plan.verification.check(c).passed for c in collided)
    assert plan.solver.clearance is ClearanceUse.ENFORCED
    assert plan.joint_targets != free.joint_targets


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"clearance_m": -0.01}, "clearance_m"),
    ({"clearance_m": math.nan}, "clearance_m"),
    ({"sharpness": 0.0}, "sharpness"),
    ({"self_collision": "yes"}, "self_collision"),
])
def test_bad_clearance_options(kwargs, field):
    with pytest.raises(InputError) as info:
        ClearanceOptions(**kwargs)
    assert info.value.field == field


def test_bad_obstacles():
    with pytest.raises(InputError, match="table_height_m"):
        Obstacles(table_height_m=math.inf)
    with pytest.raises(InputError, match=r"obstacles.boxes\[0\]"):
        Obstacles(boxes=("not a box",))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="obstacles"):
        plan_grasp(Box((0.3, 0.4, 0.3)), "baxter", obstacles="table")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="clearance"):
        GraspNLP(load_robot("baxter"), NLPOptions(clearance=None), table=True)
    with pytest.raises(InputError, match="clearance"):  # the planner refuses before any candidate
        GraspPlanner("baxter", PlannerOptions(nlp=NLPOptions(clearance=None))).plan(
            GraspProblem(box=Box((0.3, 0.4, 0.3)), mu=0.5, palm_radius=0.06,
                         obstacles=Obstacles(table_height_m=0.0)))
