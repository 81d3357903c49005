"""Tests of planner.clearance: the NLP's clearance rows are smooth lower bounds of coal's true distances."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
import pytest
from custom_robots import TALOS, IndependentSelfCollision

from planner import Box, ClearanceUse, GraspProblem, InputError, plan_grasp
from planner.clearance import ClearanceOptions, box_distance_lower_numeric, clearance_layout, softmin
from planner.collision_pairs import PairKind
from planner.data import data_dir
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
    """At random postures each row is <= the true (coal) distance of the geometry it guards, when separated:
    the box (arm links not exempt), the obstacle, and the checked pairs of each kind (palm disks at the
    problem's radius; the arm rows leave the palms to the box rows and the verification)."""
    robot, box, obstacles, nlp = baxter_scene
    faces = (box.face("+y"), box.face("-y"))
    spheres = robot.spheres
    layout = clearance_layout(robot, spheres, ClearanceOptions())
    gm = robot.collision_model
    gd, data = pin.GeometryData(gm), robot.model.createData()
    arm_geometries = {s.geometry for s in spheres.spheres}
    fully_guarded = {g for g in arm_geometries
                     if all(i not in layout.palm_exempt for i, s in enumerate(spheres.spheres) if s.geometry == g)}
    palms = {palm.frame: palm for palm in robot.palms.values()}
    pairs = {kind: [p for p in robot.collision_pairs.of_kind(kind)
                    if kind is not PairKind.ARMS or not {p.first, p.second} & set(palms)] for kind in PairKind}
    obstacle = obstacles.boxes[0]
    problem = GraspProblem(box=box, mu=0.5, palm_radius=0.06, obstacles=obstacles)
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(40):
        theta = rng.uniform(robot.lower, robot.upper)
        rows = nlp.clearances(theta, problem, faces)
        pin.updateGeometryPlacements(robot.model, data, gm, gd, robot.configuration(theta))
        poses = robot.palm_poses(theta)

        def geom(name, poses=poses):
            if name in palms:  # the disk at the problem's radius, its body behind the contact face
                T = poses[palms[name].arm] @ make_transform(None, (0.0, 0.0, -0.5 * palms[name].thickness_m))
                return coal.Cylinder(0.06, palms[name].thickness_m), pin.SE3(T)
            gid = gm.getGeometryId(name)
            return gm.geometryObjects[gid].geometry, gd.oMg[gid]

        truth = {"clear_box": min(coal_distance(*geom(g), coal.Box(*box.size), box.pose) for g in fully_guarded),
                 "clear_obstacle_0": min(coal_distance(*geom(g), coal.Box(*obstacle.size), obstacle.pose)
                                         for g in arm_geometries)}
        for kind, row in ((PairKind.ARMS, "clear_arms"), (PairKind.SELF, "clear_self"), (PairKind.BODY, "clear_body")):
            truth[row] = min(coal_distance(*geom(p.first), *geom(p.second)) for p in pairs[kind])
        for row, true in truth.items():
            if true > 0:
                assert rows[row] <= true + 1e-9, (row, rows[row], true)
                checked += 1
            else:
                assert rows[row] <= 0.0, (row, rows[row], true)
    assert checked > 120


# --------------------------------------------------------------------------------------
# The rows the NLP uses, against an independent numpy implementation of the same formulas


def np_softmin(values: np.ndarray, k: float) -> float:
    m = values.min()
    return float(m - np.log(np.exp(-k * (values - m)).sum()) / k)


def np_box_lower(p: np.ndarray, R: np.ndarray, o: np.ndarray, half: np.ndarray, k: float) -> float:
    """LSE_k of the six face-plane distances, less log(6)/k (a smooth lower bound of the distance to the box)."""
    q = R.T @ (p - o)
    a = np.r_[q - half, -q - half]
    m = a.max()
    return float(m + np.log(np.exp(k * (a - m)).sum()) / k - math.log(6.0) / k)


def np_palm_spheres(T: np.ndarray, a: float, t: float) -> list[tuple[np.ndarray, float]]:
    """Seven spheres of radius sqrt(a^2 + t^2)/2 on the palm's mid-plane: the centre and a ring at sqrt(3)/2 a."""
    r = 0.5 * math.hypot(a, t)
    ring = 0.5 * math.sqrt(3.0) * a
    offsets = [(0.0, 0.0)] + [(ring * math.cos(f), ring * math.sin(f)) for f in np.arange(6) * math.pi / 3.0]
    return [(T[:3, :3] @ np.array([x, y, -0.5 * t]) + T[:3, 3], r) for x, y in offsets]


def numpy_rows(robot, nlp, layout, theta: np.ndarray, problem: GraspProblem, faces) -> dict[str, float]:
    """Every clearance row at ``theta``, from pinocchio's forward kinematics and numpy (no CasADi)."""
    k, spheres = nlp.options.clearance.sharpness, robot.spheres
    centres = spheres.world_centres(robot, theta)
    radii = np.array([s.radius for s in spheres.spheres])
    poses = robot.palm_poses(theta)
    a = problem.palm_radius
    parts = [(c, r) for c, r in zip(centres, radii, strict=True)] + [None] * len(spheres.fixed) + \
        [(s.centre, s.radius) for s in spheres.fixed_spheres]
    for arm in robot.arms:
        parts += np_palm_spheres(poses[arm], a, robot.palms[arm].thickness_m)
    face = faces[0]
    F = face.T_world_face
    half = np.r_[face.half_extents, 0.5 * face.width]
    o = F[:3, 3] + half[2] * F[:3, 2]
    rows = {"clear_box": np_softmin(np.array([np_box_lower(centres[i], F[:3, :3], o, half, k) - radii[i]
                                              for i in range(len(centres)) if i not in layout.palm_exempt]), k)}
    for n, b in enumerate(problem.obstacles.boxes):
        rows[f"clear_obstacle_{n}"] = np_softmin(np.array([np_box_lower(c, b.pose[:3, :3], b.pose[:3, 3],
                                                                        b.half_size, k) - r
                                                           for c, r in zip(centres, radii, strict=True)]), k)
    if problem.obstacles.table_height_m is not None:
        h = problem.obstacles.table_height_m
        terms = [centres[i][2] - h - radii[i] for i in range(len(centres)) if i not in layout.table_exempt]
        for arm in robot.arms:
            T, thickness = poses[arm], robot.palms[arm].thickness_m
            rim = a * math.sqrt(1.0 - T[2, 2] ** 2 + 1e-12)
            terms += [T[2, 3] - rim - h, T[2, 3] - thickness * T[2, 2] - rim - h]
        rows["clear_table"] = np_softmin(np.array(terms), k)

    def distance(i: int, j: int) -> float:
        if parts[j] is None:  # a box of the fixed body
            b = spheres.fixed[j - len(centres)]
            return np_box_lower(parts[i][0], b.T_world_box[:3, :3], b.T_world_box[:3, 3], b.half_size, k) - parts[i][1]
        return float(math.sqrt(np.sum((parts[i][0] - parts[j][0]) ** 2) + 1e-12) - parts[i][1] - parts[j][1])

    for name, pairs in (("clear_arms", layout.arm_pairs), ("clear_self", layout.self_pairs),
                        ("clear_body", layout.body_pairs)):
        if pairs:
            rows[name] = np_softmin(np.array([distance(i, j) for i, j in pairs]), k)
    return rows


@pytest.fixture(scope="module", params=["baxter", "dual_ur5", str(TALOS)])
def scene(request):
    """A robot, a problem with a table and an obstacle near its palms, and the NLP the planner solves for it."""
    robot = load_robot(request.param)
    poses = robot.palm_poses(robot.rest)
    mid = 0.5 * (poses[robot.arms[0]][:3, 3] + poses[robot.arms[1]][:3, 3])
    box = Box((0.3, 0.3, 0.25), make_transform(rot_z(0.2), mid))
    obstacle = Box((0.1, 0.1, 0.1), make_transform(None, mid + np.array([0.0, 0.3, 0.25])))
    problem = GraspProblem(box=box, mu=0.5, palm_radius=0.05,
                           obstacles=Obstacles(table_height_m=float(mid[2]) - 0.3, boxes=(obstacle,)))
    nlp = GraspPlanner(robot).nlp(problem.obstacles)
    return robot, problem, nlp, clearance_layout(robot, robot.spheres, nlp.options.clearance)


def nlp_rows(nlp, problem, faces, theta):
    """The clearance rows (and their Jacobian) out of the NLP's own constraint function ``nlp_jac_g``."""
    x = np.r_[theta, 0.0]
    g, J = (np.asarray(v) for v in nlp._solver.get_function("nlp_jac_g")(x, nlp.parameter_vector(problem, faces)))
    n = len(nlp.clearance_names)
    return dict(zip(nlp.clearance_names, g.ravel()[-n:], strict=True)), J[-n:]


def test_the_nlps_rows_are_the_formulas(scene):
    """At 15 random postures (seed 11), the NLP's clearance rows equal the numpy formulas to 1e-9 m: box,
    obstacle, table, the arms, each arm against itself and against the fixed body."""
    robot, problem, nlp, layout = scene
    faces = (problem.box.face("+y"), problem.box.face("-y"))
    assert set(nlp.clearance_names) == {"clear_box", "clear_obstacle_0", "clear_table", "clear_arms", "clear_self",
                                        "clear_body"}
    rng = np.random.default_rng(11)
    for _ in range(15):
        theta = np.clip(robot.rest + rng.normal(scale=0.6, size=robot.nv), robot.lower, robot.upper)
        rows, _ = nlp_rows(nlp, problem, faces, theta)
        expected = numpy_rows(robot, nlp, layout, theta, problem, faces)
        for name, value in rows.items():
            assert value == pytest.approx(expected[name], abs=1e-9), name
        assert nlp.clearances(theta, problem, faces) == pytest.approx(rows, abs=1e-12)


def test_the_nlps_row_gradients_match_finite_differences_of_the_formulas(scene):
    """IPOPT's Jacobian of the clearance rows against central differences (h = 1e-6 rad) of the numpy formulas,
    at 3 random postures (seed 12): agreement to 1e-5 (the rows' curvature is about k = 1000/m)."""
    robot, problem, nlp, layout = scene
    faces = (problem.box.face("+y"), problem.box.face("-y"))
    rng = np.random.default_rng(12)
    h = 1e-6
    for _ in range(3):
        theta = np.clip(robot.rest + rng.normal(scale=0.4, size=robot.nv), robot.lower + 1e-3, robot.upper - 1e-3)
        _, J = nlp_rows(nlp, problem, faces, theta)
        for col in range(robot.nv):
            e = np.zeros(robot.nv)
            e[col] = h
            up = numpy_rows(robot, nlp, layout, theta + e, problem, faces)
            down = numpy_rows(robot, nlp, layout, theta - e, problem, faces)
            fd = np.array([(up[n] - down[n]) / (2 * h) for n in nlp.clearance_names])
            np.testing.assert_allclose(J[:, col], fd, atol=1e-5, err_msg=f"joint {robot.joint_names[col]}")
        np.testing.assert_allclose(J[:, -1], 0.0)  # the rows do not depend on the margin variable


@pytest.mark.parametrize("name", ["baxter_on_table", "baxter_elbow_obstacle", "dual_ur5_crossed"])
def test_collision_free_grasp_differs_from_the_unconstrained_one(name):
    """The grasp NLP alone collides (real meshes); with collision avoidance the plan is verified and different.
    Both without the branch search (planner.branches), which finds aligned postures clear of the box on these
    problems with no clearance row at all (the default plan passes the same checks)."""
    problem = load_problem(name)
    # no outcome that hangs on load (no budget)
    planner = GraspPlanner(problem.robot, PlannerOptions(time_budget_s=None, branch_starts=0))
    robot = planner.robot
    problem = problem.for_robot(robot)  # the robot's palm radius (one palm), as the planner resolves it
    free = GraspPlanner(robot, PlannerOptions(nlp=NLPOptions(clearance=None), time_budget_s=None,
                                              branch_starts=0)).plan(dataclasses.replace(problem, obstacles=None))
    assert free.q, "the unconstrained planner reached a posture"
    report = verify_grasp(robot, problem, free.faces, robot.joint_vector(free.q), "n/a", True, planner.collisions)
    collided = set(report.collisions)
    assert collided, f"{name}: the unconstrained grasp should collide"
    plan = planner.plan(problem)
    assert plan.success, plan.reason
    assert all(plan.verification.check(c).passed for c in collided)
    assert plan.solver.clearance in (ClearanceUse.ENFORCED, ClearanceUse.ELASTIC)
    assert plan.joint_targets != free.joint_targets
    default = GraspPlanner(robot, PlannerOptions(time_budget_s=None)).plan(problem)
    assert default.success and default.margin >= plan.margin - 1e-9, default.reason
    assert all(default.verification.check(c).passed for c in collided)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"clearance_m": -0.01}, "clearance_m"),
    ({"clearance_m": math.nan}, "clearance_m"),
    ({"sharpness": 0.0}, "sharpness"),
    ({"self_collision": "yes"}, "self_collision"),
    ({"elastic_weight": 0.0}, "elastic_weight"),
    ({"elastic_weight": -1.0}, "elastic_weight"),
    ({"elastic_weight": math.inf}, "elastic_weight"),
    ({"elastic_weight": "high"}, "elastic_weight"),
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


def test_a_relaxed_optimum_the_meshes_show_free_is_kept(monkeypatch):
    """Issue 12's dual_panda-0002 on +y/-y: the grasp NLP's optimum breaks a sphere row, but the real meshes show
    it collision-free, so it is kept without a second solve (before: the rows cut it to 0.0417 m). Asked for more,
    the lazy scheme would solve the rows, elastic first (from this optimum every row holds at the elastic optimum,
    ``enforced``), then hard."""
    import dataclasses

    from planner.benchmarks.suite import generate_suite
    from planner.lazy_clearance import solve_lazily

    problem = dataclasses.replace(generate_suite("dual_panda", 3, 0)[2].problem, faces=("+y", "-y"))
    planner = GraspPlanner("dual_panda", PlannerOptions(time_budget_s=None))
    plan = planner.plan(problem)
    free = GraspPlanner(planner.robot, PlannerOptions(nlp=NLPOptions(clearance=None), time_budget_s=None)).plan(
        problem)
    assert plan.success and plan.solver.clearance is ClearanceUse.MESHES
    assert plan.margin == pytest.approx(free.margin, abs=1e-9) and plan.margin > 0.18
    theta = planner.robot.joint_vector(plan.q)
    problem = plan.problem
    faces = tuple(problem.box.face(plan.faces[arm]) for arm in planner.robot.arms)
    nlp = planner.nlp(problem.obstacles)
    assert not nlp.clearance_satisfied(theta, problem, faces)
    # The lazy scheme offers that optimum to the meshes first; only then would it solve the rows.
    calls = []
    for method, form in (("solve", None), ("solve_elastic", "elastic")):
        original = getattr(GraspNLP, method)

        def spy(self, *args, original=original, form=form, **kwargs):
            calls.append(form or ("hard" if self is nlp else "relaxed"))
            return original(self, *args, **kwargs)

        monkeypatch.setattr(GraspNLP, method, spy)
    solutions = solve_lazily(nlp, planner._relaxation, problem, faces, theta)
    assert next(solutions).clearance is ClearanceUse.MESHES and calls == ["relaxed"]
    assert next(solutions).clearance in (ClearanceUse.ELASTIC, ClearanceUse.ENFORCED)  # then the rows, elastic first
    assert calls == ["relaxed", "elastic"]
    assert next(solutions).clearance is ClearanceUse.ENFORCED and calls == ["relaxed", "elastic", "hard"]
    assert next(solutions, None) is None


def test_a_layout_of_another_robot_is_refused():
    import casadi as ca

    from planner.clearance import clearance_terms

    baxter, ur5 = load_robot("baxter"), load_robot("dual_ur5")
    layout = clearance_layout(ur5, ur5.spheres, ClearanceOptions())
    poses = {s.joint: ca.SX.eye(4) for s in baxter.spheres.spheres}
    box = (ca.SX.eye(3), ca.SX.zeros(3), ca.SX.ones(3))
    with pytest.raises(InputError, match="layout"):
        clearance_terms(baxter.spheres, layout, poses, [ca.SX.eye(4)] * 2, box, None, [], ca.SX(0.05),
                        [0.02, 0.02], ClearanceOptions())


@pytest.fixture(scope="module")
def held_back_panda():
    """Held-back dual_panda-0029 on +z/-z (issue 12): its optimum without the rows runs the right arm
    through the box; random postures verified 0.2154 m there, the hard clearance NLP stopped as infeasible."""
    from planner.benchmarks.held_back import HELD_BACK_SEED
    from planner.benchmarks.suite import generate_suite

    problem = dataclasses.replace(generate_suite("dual_panda", 30, HELD_BACK_SEED)[29].problem, faces=("+z", "-z"))
    planner = GraspPlanner("dual_panda", PlannerOptions(time_budget_s=None))
    problem = problem.for_robot(planner.robot)
    faces = tuple(problem.box.face(f) for f in ("+z", "-z"))
    relaxed = planner._relaxation.solve(problem, faces, planner.robot.rest)
    return planner, problem, faces, relaxed


def test_the_elastic_clearance_nlp_frees_a_posture_deep_in_the_box(held_back_panda):
    from planner.geometry.margin import closure_margin

    planner, problem, faces, relaxed = held_back_panda
    robot, nlp = planner.robot, planner.nlp(problem.obstacles)
    face_names = dict(zip(robot.arms, ("+z", "-z"), strict=True))
    assert relaxed.converged
    before = verify_grasp(robot, problem, face_names, relaxed.theta, relaxed.status, True, planner.collisions)
    assert before.collisions, "the optimum without the rows collides"
    assert nlp.elastic
    sol = nlp.solve_elastic(problem, faces, relaxed.theta)
    assert sol.converged, sol.status
    report = verify_grasp(robot, problem, face_names, sol.theta, sol.status, sol.converged, planner.collisions)
    assert report.passed, [c.name for c in report.failures]
    assert report.margin >= 0.2154  # at least what the random postures verified
    # Clear of the box by a check from the URDF alone, though the spheres overlap it.
    checker = IndependentSelfCollision(data_dir("robots") / "dual_panda.toml")
    def box_distance(theta):
        return checker.box_distance(dict(zip(robot.joint_names, theta, strict=True)), problem.box)

    assert box_distance(relaxed.theta)[0] <= 0.0  # the check sees the optimum without the rows in the box
    distance, name = box_distance(sol.theta)
    assert distance > 0.0, (name, distance)
    # The slack it reports is what the rows (their own CasADi function) fall short by there.
    rows = nlp.clearances(sol.theta, problem, faces)
    short = max(0.0, max(nlp.options.clearance.clearance_m - v for v in rows.values()))
    assert sol.clearance_slack_m == pytest.approx(short, abs=1e-6) and sol.clearance_slack_m > 1e-3
    # Its margin variable never over-states the exact margin (independent geometry).
    poses = robot.palm_poses(sol.theta)
    exact = closure_margin(poses[robot.arms[0]], poses[robot.arms[1]], problem.palm_radius, problem.mu)
    assert sol.margin_lower_bound <= exact + 1e-9 and exact == pytest.approx(report.margin, abs=1e-9)


def test_the_elastic_form_can_be_turned_off(held_back_panda):
    from planner.lazy_clearance import solve_lazily

    planner, problem, faces, relaxed = held_back_panda
    hard = GraspNLP(planner.robot, NLPOptions(clearance=ClearanceOptions(elastic_weight=None)))
    assert not hard.elastic
    with pytest.raises(InputError, match="elastic_weight"):
        hard.solve_elastic(problem, faces, relaxed.theta)
    solutions = list(solve_lazily(hard, planner._relaxation, problem, faces, relaxed.theta, enforce=True))
    assert [s.clearance for s in solutions] == [ClearanceUse.ENFORCED]
    assert solutions[0].solution.clearance_slack_m == 0.0


@pytest.fixture(scope="module")
def panda_at_its_bound():
    """Suite problem dual_panda-0041 on +y/-y (seed 0): the optimum without the rows (from the face IK, the
    planner's first seed) breaks a sphere row, and postures that keep every row reach its margin (from
    another seed the planner's elastic NLP ran into its iteration cap there)."""
    from planner.benchmarks.suite import generate_suite
    from planner.seeds import face_ik

    problem = dataclasses.replace(generate_suite("dual_panda", 42, 0)[41].problem, faces=("+y", "-y"))
    planner = GraspPlanner("dual_panda", PlannerOptions(time_budget_s=None))
    problem = problem.for_robot(planner.robot)
    faces = tuple(problem.box.face(f) for f in ("+y", "-y"))
    ik = face_ik(planner.robot, faces, planner.robot.rest, problem.inset_m)
    relaxed = planner._relaxation.solve(problem, faces, ik.theta)
    return planner, problem, faces, relaxed


@pytest.mark.parametrize("elastic", [True, False])
def test_a_clearance_solve_stops_where_it_keeps_every_row_at_the_relaxations_margin(panda_at_its_bound, elastic):
    from planner.geometry.margin import closure_margin
    from planner.nlp import BOUND_STATUS, SLACK_HOLDS_M, SUCCESS_STATUSES

    planner, problem, faces, relaxed = panda_at_its_bound
    robot, nlp = planner.robot, planner.nlp(problem.obstacles)
    assert relaxed.converged and not nlp.clearance_satisfied(relaxed.theta, problem, faces)
    solve = nlp.solve_elastic if elastic else nlp.solve
    full = solve(problem, faces, relaxed.theta)  # IPOPT to its own end
    stopped = solve(problem, faces, relaxed.theta, margin_bound=relaxed.margin_lower_bound)
    assert stopped.status == BOUND_STATUS and stopped.converged
    if elastic:  # from this start the elastic solve stops 10 of its 28 iterations early (the hard one at its end)
        assert stopped.iterations < full.iterations, (stopped.iterations, full.iterations, full.status)
    # The margin IPOPT reaches when it goes on, and the relaxation's: nothing was given up.
    assert stopped.margin_lower_bound >= relaxed.margin_lower_bound - 1e-9
    if full.status in SUCCESS_STATUSES:
        assert stopped.margin_lower_bound >= full.margin_lower_bound - 1e-9
    # Every row holds (the rows' own CasADi function), to the slack that counts as zero.
    assert stopped.clearance_slack_m <= SLACK_HOLDS_M
    rows = nlp.clearances(stopped.theta, problem, faces)
    assert min(rows.values()) >= nlp.options.clearance.clearance_m - SLACK_HOLDS_M, rows
    # Independent checks: the exact margin from the palm poses, and the URDF's meshes clear of the box.
    poses = robot.palm_poses(stopped.theta)
    exact = closure_margin(poses[robot.arms[0]], poses[robot.arms[1]], problem.palm_radius, problem.mu)
    assert stopped.margin_lower_bound <= exact + 1e-9
    checker = IndependentSelfCollision(data_dir("robots") / "dual_panda.toml")
    joints = dict(zip(robot.joint_names, stopped.theta, strict=True))
    distance, name = checker.box_distance(joints, problem.box)
    assert distance > 0.0, (name, distance)
    assert checker.collisions(joints, problem.palm_radius) == []  # no SRDF pair of the URDF in collision
    report = verify_grasp(robot, problem, dict(zip(robot.arms, ("+y", "-y"), strict=True)), stopped.theta,
                          stopped.status, stopped.converged, planner.collisions)
    assert report.passed, [c.name for c in report.failures]


def test_the_bound_stop_takes_rows_within_the_slack_tolerance_as_holding(panda_at_its_bound, monkeypatch):
    """Every row within SLACK_HOLDS_M (1e-8 m) counts as holding for the bound stop; a looser constr_viol_tol of the
    user's counts instead. The stopped iterate keeps every row to that tolerance (the rows' own numbers)."""
    import planner.nlp as nlp_module
    from planner.nlp import BOUND_STATUS, SLACK_HOLDS_M, GraspNLP, NLPOptions, _Bound

    planner, problem, faces, relaxed = panda_at_its_bound
    made = []
    monkeypatch.setattr(nlp_module, "_Bound", lambda *a, **k: made.append(_Bound(*a, **k)) or made[-1])
    nlp = planner.nlp(problem.obstacles)
    stopped = nlp.solve_elastic(problem, faces, relaxed.theta, margin_bound=relaxed.margin_lower_bound)
    assert stopped.status == BOUND_STATUS and [b.tolerance for b in made] == [SLACK_HOLDS_M]
    assert stopped.max_violation <= SLACK_HOLDS_M
    loose = GraspNLP(planner.robot, NLPOptions(constr_viol_tol=1e-6))
    loose.solve_elastic(problem, faces, relaxed.theta, margin_bound=relaxed.margin_lower_bound)
    assert made[-1].tolerance == 1e-6


def test_the_bound_stop_needs_every_row_and_the_margin():
    from planner.nlp import SLACK_HOLDS_M, _Bound

    lbg, ubg = np.array([0.0, 0.005]), np.array([0.0, np.inf])
    bound = _Bound(s_index=2, margin_m=0.1, lbg=lbg, ubg=ubg, tolerance=1e-9, slack_from=3)
    at = np.array([0.3, -0.2, 0.1, 0.0])
    assert bound.reached(at, np.array([0.0, 0.006]))
    assert not bound.reached(at - np.array([0, 0, 1e-6, 0]), np.array([0.0, 0.006]))  # below the margin
    assert not bound.reached(at + np.array([0, 0, 0, 2 * SLACK_HOLDS_M]), np.array([0.0, 0.006]))  # a slack left
    assert not bound.reached(at, np.array([1e-6, 0.006]))  # an equality row off
    assert not bound.reached(at, np.array([0.0, 0.0049]))  # a clearance row short
    hard = dataclasses.replace(bound, slack_from=None)
    assert hard.reached(at[:3], np.array([0.0, 0.006]))


def test_a_hard_clearance_solve_keeps_its_iterations_after_a_converged_elastic_one():
    """The crossed UR5 arms, box moved (the planning benchmark's 4th move): the elastic solve on -z/+z converges
    with a slack the meshes reject, and the hard rows from the same start reach the relaxation's margin only after
    65-70 iterations. A cap of 60 on that hard solve (tried, measured on the suites) lost the grasp to -x/+x.
    Without the branch search (planner.branches), which finds +y/-y's aligned posture clear of the box there."""
    from planner.benchmarks.planning import moved_boxes
    from planner.nlp import BOUND_STATUS

    problem = load_problem("dual_ur5_crossed")
    planner = GraspPlanner(problem.robot, PlannerOptions(branch_starts=0))
    plan = planner.plan(list(moved_boxes(problem, 10))[3])
    assert plan.success and dict(plan.faces) == {"left": "-z", "right": "+z"}, (plan.faces, plan.margin)
    assert plan.margin >= 0.0643
    assert plan.solver.clearance is ClearanceUse.ENFORCED and plan.solver.status == BOUND_STATUS


def test_a_clearance_solve_that_keeps_too_little_margin_leaves_the_next_start_to_be_solved():
    """dual_ur5-0067 of suite seed 3, with the relaxations run to IPOPT's end (``NLPOptions(pair_bound_stop=False)``,
    the default before the stop at the pair's bound): on +z/-z the first clearance start verifies below 99 % of its
    relaxed optimum, so the candidate's second clearance start is solved too and keeps 0.0300 m; with one start the
    plan keeps less (+x/-x, 0.0163 m). The independent audit (URDF and SRDF alone) passes the grasp. With the stop
    (the default) the first start keeps the 0.0300 m: a one-off scan of the clearance plans of suite seeds 0-4 and of
    baxter_elbow_obstacle's moved boxes found no default plan whose second start gains. (Seed 2's dual_panda-0025,
    this test's problem before the capped solves of candidates off their faces started from the face IK's nearest
    posture, now verifies +x/-x's aligned posture at 0.0701 m.)"""
    from planner.benchmarks.audit import Auditor
    from planner.benchmarks.suite import generate_suite
    from planner.plan import CLEARANCE_RETRY_FRACTION

    problem = next(p.problem for p in generate_suite("dual_ur5", 68, seed=3) if p.id == "dual_ur5-0067")
    to_the_end = NLPOptions(pair_bound_stop=False)
    planner = GraspPlanner("dual_ur5", PlannerOptions(nlp=to_the_end))
    plan = planner.plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "+z", "right": "-z"}
    assert plan.margin == pytest.approx(0.0300, abs=1e-4)
    assert plan.solver.clearance in (ClearanceUse.ENFORCED, ClearanceUse.ELASTIC)  # a clearance solve's posture
    with_one_start = GraspPlanner("dual_ur5", PlannerOptions(nlp=to_the_end, clearance_solves=1)).plan(problem)
    assert with_one_start.success and with_one_start.margin < CLEARANCE_RETRY_FRACTION * plan.margin
    audit = Auditor(planner.robot.setup).audit(plan.joint_targets, plan.faces, problem, plan.margin)
    assert audit.passed, audit
    default = GraspPlanner("dual_ur5").plan(problem)
    assert dict(default.faces) == dict(plan.faces) and default.margin == pytest.approx(plan.margin, abs=1e-8)


def test_aligned_postures_that_collide_are_not_solved_without_the_rows_once_one_optimum_was_rejected():
    """dual_panda-0037 (suite seed 0): on +y/-y every face IK start puts the palms coaxially on their faces (the
    pair's bound) with the forearm in the box. The NLP without the rows from such a posture never verified on the
    suites: after the first aligned posture's relaxed optimum (rejected by the meshes, the clearance NLP's start)
    none is solved. Three solves: that one, the rest posture's and the clearance solve (7 before the rule: one
    relaxed solve per aligned posture, each rejected by the meshes). Without the branch search, which runs
    before the rest posture's solve and finds another aligned posture clear of the box (the same margin, one solve)."""
    from planner.benchmarks.suite import generate_suite
    from planner.seeds import face_ik

    problem = next(p.problem for p in generate_suite("dual_panda", 38, seed=0) if p.id == "dual_panda-0037")
    planner = GraspPlanner("dual_panda", PlannerOptions(branch_starts=0))
    plan = planner.plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "+y", "right": "-y"}
    assert plan.solver.seed == "ik" and plan.solver.clearance is ClearanceUse.ENFORCED
    assert plan.solver.total_solves == 3
    assert plan.margin == pytest.approx(plan.margin_bound, abs=1e-6)  # the clearance rows cost no margin here
    pair = tuple(problem.for_robot(planner.robot).box.face(plan.faces[arm]) for arm in planner.robot.arms)
    aligned = face_ik(planner.robot, pair, planner.robot.rest, problem.inset_m)
    assert aligned.centred
    report = verify_grasp(planner.robot, problem, plan.faces, aligned.theta, "aligned", True, planner.collisions)
    assert [c.name for c in report.failures] == ["collision_box"]  # the premise: the meshes alone reject it


def test_a_clearance_nlp_waits_for_a_pair_with_a_higher_bound_still_to_be_seeded():
    """dual_panda-0002 (suite seed 0): the face IK puts the palms on -x/+x (bound 0.0875 m) but not on +y/-y (0.184 m),
    so -x/+x is seeded first, and its relaxed optima collide with the box. Its clearance NLP (about 50 ms) now waits
    for +y/-y, whose own relaxed optimum verifies at its bound: the clearance NLP and the lower pairs are not needed.
    Before, -x/+x verified 0.0875 m through the clearance rows, which decided the -z/+z pairs; then +y/-y won.
    Without the branch search, which verifies -x/+x's aligned posture clear of the box before the wait."""
    from planner.benchmarks.suite import generate_suite
    from planner.candidates import CandidateOutcome

    problem = next(p.problem for p in generate_suite("dual_panda", 3, seed=0) if p.id == "dual_panda-0002")
    plan = GraspPlanner("dual_panda", PlannerOptions(branch_starts=0)).plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "+y", "right": "-y"}
    assert plan.margin == pytest.approx(plan.margin_bound, abs=1e-6)
    assert plan.solver.clearance is ClearanceUse.MESHES  # the relaxed optimum, free on the meshes
    outcomes = {tuple(c.faces.values()): c.outcome for c in plan.candidates}
    assert outcomes[("-x", "+x")] is CandidateOutcome.NOT_NEEDED
    assert plan.solver.total_solves == 3  # -x/+x from its face IK and from rest, then +y/-y: no clearance solve


def test_no_hard_clearance_solve_follows_an_elastic_optimum_without_a_closure():
    """dual_ur5-0020 (suite seed 0) on -z/+z: from the face IK's relaxed optimum (its forearm in the box) the elastic
    clearance NLP converges where a row still falls short and the margin is negative: no posture near that start
    keeps both the closure and the rows. The hard rows from the same start never verified after such an optimum
    on the suites (0 of 12), so none is solved: one solution, the elastic one. Without the branch search the plan
    still finds the grasp on -x/+x that was the suite's reference (with it, -z/+z's aligned posture clear of the
    box: tests/test_branches.py)."""
    from planner.benchmarks.suite import generate_suite
    from planner.lazy_clearance import solve_lazily
    from planner.seeds import face_ik

    problem = next(p.problem for p in generate_suite("dual_ur5", 21, seed=0) if p.id == "dual_ur5-0020")
    planner = GraspPlanner("dual_ur5")
    resolved = problem.for_robot(planner.robot)
    pair = tuple(resolved.box.face(f) for f in ("-z", "+z"))
    ik = face_ik(planner.robot, pair, planner.robot.rest, resolved.inset_m)
    relaxed = planner._relaxation.solve(resolved, pair, ik.theta)
    nlp = planner.nlp(resolved.obstacles)
    assert relaxed.converged and not nlp.clearance_satisfied(relaxed.theta, resolved, pair)
    solutions = list(solve_lazily(nlp, planner._relaxation, resolved, pair, relaxed.theta, enforce=True,
                                  margin_bound=relaxed.margin_lower_bound))
    assert [s.clearance for s in solutions] == [ClearanceUse.ELASTIC]
    assert solutions[0].solution.converged and solutions[0].solution.margin_lower_bound < 0.0
    assert solutions[0].solution.clearance_slack_m > 1e-3
    plan = GraspPlanner("dual_ur5", PlannerOptions(branch_starts=0)).plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "-x", "right": "+x"}
    assert plan.margin == pytest.approx(0.18497, abs=1e-4)


def test_a_hard_clearance_solve_may_need_more_than_100_iterations():
    """baxter_elbow_obstacle without its mass, the box moved (the 13th move of the clearance-derivative benchmark's
    seed 2; seed 31's 14th, this test's move before the relaxations stopped at the pair's bound (planner.nlp.
    PAIR_BOUND_STATUS), now ends in the elastic form, and a one-off scan of seeds 1-12 and 31 found 6 such solves of
    101-136 iterations, 2 of them hard): on +y/-y every seed's posture touches the obstacle, and the hard rows reach
    the relaxation's margin after more than 100 iterations. With a cap of 100 on the clearance solves the plan fails
    (tried before on the suites: none of their verified clearance solves took more than 92)."""
    from planner.benchmarks.planning import moved_boxes
    from planner.nlp import BOUND_STATUS

    problem = dataclasses.replace(load_problem("baxter_elbow_obstacle"), mass_kg=None)
    box = moved_boxes(problem, 13, seed=2)[12]
    # without the branch search, which finds +y/-y's aligned posture clear of the obstacle there
    plan = GraspPlanner(problem.robot, PlannerOptions(branch_starts=0)).plan(box)
    assert plan.success and dict(plan.faces) == {"left": "+y", "right": "-y"}, plan.reason
    assert plan.margin == pytest.approx(0.07155, abs=1e-5)
    assert plan.solver.clearance is ClearanceUse.ENFORCED and plan.solver.status == BOUND_STATUS
    assert plan.solver.iterations > 100
    assert not GraspPlanner(problem.robot, PlannerOptions(branch_starts=0, clearance_iterations=100)).plan(box).success
