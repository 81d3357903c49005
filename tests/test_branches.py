"""Tests of planner.branches: each arm's face-IK branches clear of the box, combined into aligned postures."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import InputError
from planner.benchmarks.suite import generate_suite
from planner.box import FACE_PAIRS, Box
from planner.branches import CENTRED_M, OFFSET_DIRECTIONS, BranchSearch, branch_starts, coaxial_offsets
from planner.candidates import face_pair_bound
from planner.lazy_clearance import ClearanceUse
from planner.plan import ALIGNED_STATUS, GraspPlanner, PlannerOptions
from planner.seeds import face_ik
from planner.transforms import make_transform, rpy_to_matrix
from planner.verification import verify_grasp

AT_BOUND_M = 5 * CENTRED_M
"""How close to the pair's bound a combination's exact margin comes: its palms are within CENTRED_M of
their targets and their normals within CENTRED_M of the faces' (the branch search accepts a face IK
run that stopped there, not only the ones that converged to 1e-10), and the margin moves with the palm
centres (factor 1) and their tilt (the cone apex's lever a / mu, at most about 0.2 m here)."""


def suite_problem(robot: str, seed: int, problem_id: str):
    index = int(problem_id.rsplit("-", 1)[1])
    return next(p.problem for p in generate_suite(robot, index + 1, seed=seed) if p.id == problem_id)


@pytest.fixture(scope="module")
def ur5():
    return GraspPlanner("dual_ur5")


def urdf_palm_poses(robot, theta: np.ndarray) -> dict[str, np.ndarray]:
    """The palms' world poses by pinocchio's numeric FK on a configuration filled joint by joint from the
    joint names (not the planner's configuration map, nor its palm_poses)."""
    model = robot.model
    data = model.createData()
    q = pin.neutral(model)
    for name, value in zip(robot.joint_names, theta, strict=True):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # a continuous joint: (cos, sin)
            q[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q[joint.idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    return {arm: data.oMf[model.getFrameId(robot.palms[arm].frame)].homogeneous for arm in robot.arms}


def test_branch_starts_are_fixed_and_within_the_joint_limits(ur5):
    robot = ur5.robot
    starts = branch_starts(robot, 64)
    assert len(starts) == 64 and branch_starts(robot, 0) == ()
    again = branch_starts(robot, 64)
    assert all(np.array_equal(a, b) for a, b in zip(starts, again, strict=True))
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    assert all(np.all(s >= lower) and np.all(s <= upper) for s in starts)
    assert np.ptp(np.array(starts), axis=0).min() > 0.5 * (upper - lower).min()  # spread over the range


def test_arms_in_contact_names_the_arms_by_their_own_geometry(ur5):
    """dual_ur5-0020's box against random postures: the arms named are those whose geometry the report's
    box contacts name (dual_ur5's setup prefixes each copy's links with its arm), and an arm's verdict
    follows its own joints: a posture mixing two postures' arms keeps each arm's verdict (what combining
    branches relies on)."""
    robot, checker = ur5.robot, ur5.collisions
    problem = suite_problem("dual_ur5", 0, "dual_ur5-0020").for_robot(robot)
    rng = np.random.default_rng(7)
    lower, upper = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)

    def blocked(theta):
        report = checker.check(theta, problem, robot.palm_poses(theta))
        return report, checker.arms_in_contact(report)

    seen = set()
    for _ in range(40):
        a, b = rng.uniform(lower, upper), rng.uniform(lower, upper)
        (report_a, in_a), (_, in_b) = blocked(a), blocked(b)
        if not report_a.robot_contacts and not report_a.obstacle_contacts:
            assert in_a == {name.split("_", 1)[0] for name in report_a.box_contacts}
        mixed = a.copy()
        right = robot.arm_joint_indices["right"]
        mixed[right] = b[right]
        _, in_mixed = blocked(mixed)
        assert ("left" in in_mixed) == ("left" in in_a) and ("right" in in_mixed) == ("right" in in_b)
        seen |= {("left" in in_a), ("right" in in_b)}
    assert seen == {True, False}  # both verdicts occurred


@pytest.mark.parametrize(("robot", "seed", "problem_id", "faces"), [
    ("dual_ur5", 0, "dual_ur5-0020", ("-z", "+z")),
    ("dual_ur5", 1, "dual_ur5-0029", ("+y", "-y")),
])
def test_combined_branches_are_aligned_grasps_at_the_bound(robot, seed, problem_id, faces):
    """Every combination the search returns puts both palms on their face centres (pinocchio's FK from the
    URDF, to CENTRED_M), passes the verification (the real meshes, the exact margin), and its margin is
    the pair's bound; some combine branches found from different starts (the arms are independent)."""
    planner = GraspPlanner(robot)
    model = planner.robot
    problem = suite_problem(robot, seed, problem_id).for_robot(model)
    pair = tuple(problem.box.face(f) for f in faces)
    bound = face_pair_bound(pair[0].width, problem.mu, problem.contact_radius_m)
    search = BranchSearch(model, planner.collisions, problem, pair, model.rest)
    origin = {arm: [] for arm in model.arms}  # the start each branch came from
    combined = []
    for k, start in enumerate(branch_starts(model, 64)):
        theta = face_ik(model, pair, start, problem.inset_m, max_iter=15, relax=False).theta
        before = {arm: len(search.branches[arm]) for arm in model.arms}
        combined += search.add(theta)
        for arm in model.arms:
            origin[arm] += [k] * (len(search.branches[arm]) - before[arm])
    assert combined, "no combination of clear branches"
    first, second = model.arms
    pairs = [ij for ij, *_ in combined]  # every pair of clear branches, each once
    assert sorted(pairs) == [(i, j) for i in range(len(search.branches[first]))
                             for j in range(len(search.branches[second]))]
    mixed = 0
    for (i, j), theta, dp, dz in combined:
        poses = urdf_palm_poses(model, theta)
        for arm, face in zip(model.arms, pair, strict=True):
            assert np.linalg.norm(poses[arm][:3, 3] - face.T_world_face[:3, 3]) < CENTRED_M
            assert np.linalg.norm(poses[arm][:3, 2] - face.T_world_face[:3, 2]) < CENTRED_M
        assert dp < CENTRED_M and dz < CENTRED_M
        report = verify_grasp(model, problem, dict(zip(model.arms, faces, strict=True)), theta, ALIGNED_STATUS,
                              True, planner.collisions, planner.options.tolerances)
        if report.passed:
            assert report.margin == pytest.approx(bound, abs=AT_BOUND_M)
            mixed += origin[first][i] != origin[second][j]
        else:  # what the combination itself decides: the arms against each other, the joint limits
            assert {c.name for c in report.failures} <= {"collision_arms", "joint_limits"}, report.failures
    assert mixed >= 1


def test_the_branch_search_reaches_a_bound_the_nearest_branches_miss():
    """dual_ur5-0029 (suite seed 1): on +y/-y the face IK from the rest posture and the four fixed starts puts
    a forearm in the box, and without the branch search the plan settles for +x/-x at 0.1018 m (after a
    second of clearance solves). The branch search finds +y/-y's aligned posture clear of the box: its
    bound, 0.2033 m, twice the margin."""
    problem = suite_problem("dual_ur5", 1, "dual_ur5-0029")
    without = GraspPlanner("dual_ur5", PlannerOptions(branch_starts=0)).plan(problem)
    assert without.success and dict(without.faces) == {"left": "+x", "right": "-x"}
    assert without.margin == pytest.approx(0.10176, abs=1e-4)
    plan = GraspPlanner("dual_ur5").plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "+y", "right": "-y"}
    assert plan.solver.seed.startswith("branch_") and plan.solver.status == ALIGNED_STATUS
    bound = next(c.bound_m for c in plan.candidates if dict(c.faces) == {"left": "+y", "right": "-y"})
    assert plan.margin == pytest.approx(bound, abs=AT_BOUND_M) and plan.margin == pytest.approx(0.20328, abs=1e-4)
    assert plan.verification.passed


def test_no_branch_search_without_an_aligned_posture_in_collision(monkeypatch):
    """Suite problem baxter-0034: its candidates' seeds fail off their faces (the solver, the contact planes),
    never an aligned posture on collisions alone, so no branch search runs, although the search reaches the
    point where it would (with the gate forced open it runs there)."""
    import planner.plan as plan_module

    problem = suite_problem("baxter", 0, "baxter-0034")
    planner = GraspPlanner("baxter", PlannerOptions(time_budget_s=None))
    built = []
    original = BranchSearch.__init__

    def spy(self, *args, **kwargs):
        built.append(1)
        original(self, *args, **kwargs)

    monkeypatch.setattr(BranchSearch, "__init__", spy)
    plan = planner.plan(problem)
    assert plan.success and not built
    assert not plan.solver.seed.startswith("branch_")
    monkeypatch.setattr(plan_module._Run, "_rejected_for_collisions", staticmethod(lambda state, optima=False: True))
    planner.plan(problem)
    assert built  # the search would run there but for the gate


def test_a_relaxed_optimum_in_collision_opens_the_branch_search_before_the_clearance_nlp(monkeypatch):
    """dual_ur5-0083 (suite seed 1): on -z/+z no aligned posture collides; the relaxed optimum the meshes reject (the
    box) is the candidate's only such posture. With the gate open to aligned postures alone, the plan settles for
    -x/+x at 0.0292 m; opened by that optimum (before the clearance NLP, and since the relaxations stop at the
    pair's bound also before the NLP from the other face IK postures), the branch search's off-centre targets
    reach -z/+z's bound, 0.1159 m."""
    import planner.plan as plan_module

    problem = suite_problem("dual_ur5", 1, "dual_ur5-0083")
    plan = GraspPlanner("dual_ur5", PlannerOptions(time_budget_s=None)).plan(problem)
    assert plan.success and dict(plan.faces) == {"left": "-z", "right": "+z"}
    assert plan.solver.seed.startswith("offset_") and plan.solver.status == ALIGNED_STATUS
    bound = next(c.bound_m for c in plan.candidates if dict(c.faces) == {"left": "-z", "right": "+z"})
    assert plan.margin == pytest.approx(bound, abs=AT_BOUND_M) and plan.margin == pytest.approx(0.11592, abs=1e-4)
    assert plan.verification.passed
    monkeypatch.setattr(plan_module._Run, "_rejected_for_collisions",  # aligned postures alone open it
                        staticmethod(lambda state, optima=False: any(
                            t.solved.solution.status == ALIGNED_STATUS and t.report.collisions_alone
                            for t in state.attempts)))
    aligned_only = GraspPlanner("dual_ur5", PlannerOptions(time_budget_s=None)).plan(problem)
    assert aligned_only.success and dict(aligned_only.faces) == {"left": "-x", "right": "+x"}
    assert aligned_only.margin == pytest.approx(0.02920, abs=1e-4)


@settings(derandomize=True, database=None, max_examples=60, deadline=None)
@given(size=st.tuples(*[st.floats(0.05, 1.0)] * 3), rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3),
       xyz=st.tuples(*[st.floats(-1.0, 1.0)] * 3), pair=st.sampled_from([*FACE_PAIRS, *(p[::-1] for p in FACE_PAIRS)]),
       inset=st.floats(0.0, 0.2), fraction=st.floats(0.05, 1.0))
def test_coaxial_offsets_lie_on_one_normal_line_inside_both_faces(size, rpy, xyz, pair, inset, fraction):
    """Each target pair: the first face's point ``fraction`` of its inset half extents from its centre in one
    of the directions, and the second face's point where that point's normal line, followed the box's width
    along the inward normal, meets it (straight geometry, not the function's projection); both inside their
    inset faces, all distinct, one per direction unless an inset extent is zero."""
    box = Box(size, make_transform(rpy_to_matrix(*rpy), np.array(xyz)))
    f1, f2 = box.face(pair[0]), box.face(pair[1])
    targets = coaxial_offsets((f1, f2), inset, fraction)
    half = np.maximum(np.array(f1.half_extents) - inset, 0.0)
    assert len(targets) == (len(OFFSET_DIRECTIONS) if np.all(half > 0) else 2 * int(np.any(half > 0)))
    expected = []  # the first face's offsets, in the directions' order, none at the centre or repeated
    for direction in OFFSET_DIRECTIONS:
        xy = fraction * half * np.array(direction)
        if np.any(xy) and not any(np.array_equal(xy, e) for e in expected):
            expected.append(xy)
    assert len(targets) == len(expected)
    points = set()
    for (xy1, xy2), xy in zip(targets, expected, strict=True):
        p1 = f1.T_world_face[:3, 3] + f1.T_world_face[:3, :2] @ np.array(xy1)
        p2 = f2.T_world_face[:3, 3] + f2.T_world_face[:3, :2] @ np.array(xy2)
        assert np.allclose(p2, p1 + f1.width * f1.T_world_face[:3, 2], atol=1e-12)
        assert np.array_equal(np.array(xy1), xy)
        for xy, face in ((xy1, f1), (xy2, f2)):
            assert np.all(np.abs(xy) <= np.maximum(np.array(face.half_extents) - inset, 0.0) + 1e-12)
        points.add(tuple(np.round(p1, 9)))
    assert len(points) == len(targets)


def test_off_centre_branches_are_coaxial_grasps_at_the_bound(ur5):
    """dual_ur5-0012 on +y/-y: at the face centres the left arm has no branch clear of the box (its upper
    arm is in it) in the 64 starts; tracked from those starts' branches to the off-centre targets, every
    combination puts both palms on their targets (pinocchio's FK from the URDF, to CENTRED_M), where they are
    coaxial 12 cm off the centres, and the ones that pass the verification have the pair's bound as their
    exact margin."""
    model = ur5.robot
    problem = suite_problem("dual_ur5", 0, "dual_ur5-0012").for_robot(model)
    pair = (problem.box.face("+y"), problem.box.face("-y"))
    bound = face_pair_bound(pair[0].width, problem.mu, problem.contact_radius_m)
    centre = BranchSearch(model, ur5.collisions, problem, pair, model.rest)
    for start in branch_starts(model, 64):
        assert not centre.add(face_ik(model, pair, start, problem.inset_m, max_iter=15, relax=False).theta)
    assert not centre.branches["left"] and centre.branches["right"] and centre.sources
    offsets = coaxial_offsets(pair, problem.inset_m, 0.5)[2]  # along the first face's +y
    search = BranchSearch(model, ur5.collisions, problem, pair, model.rest, offsets)
    combined = []
    for start in centre.sources:
        combined += search.add(face_ik(model, pair, start, problem.inset_m, max_iter=15, relax=False,
                                       offsets_m=offsets).theta)
    assert search.branches["left"] and combined
    passed = 0
    for _, theta, dp, dz in combined:
        assert dp < CENTRED_M and dz < CENTRED_M
        poses = urdf_palm_poses(model, theta)
        for arm, target in zip(model.arms, search.targets, strict=True):
            assert np.linalg.norm(poses[arm][:3, 3] - target) < CENTRED_M
        left, right = poses["left"][:3, 3], poses["right"][:3, 3]
        n = pair[0].T_world_face[:3, 2]
        assert np.linalg.norm(np.cross(right - left, n)) < 1e-7  # on one normal line
        assert np.linalg.norm(left - pair[0].T_world_face[:3, 3]) > 0.1  # off the centre
        report = verify_grasp(model, problem, {"left": "+y", "right": "-y"}, theta, ALIGNED_STATUS, True,
                              ur5.collisions, ur5.options.tolerances)
        if report.passed:
            assert report.margin == pytest.approx(bound, abs=AT_BOUND_M)
            passed += 1
        else:
            assert {c.name for c in report.failures} <= {"collision_arms", "joint_limits"}, report.failures
    assert passed >= 1


@pytest.mark.parametrize(("robot", "problem_id", "without_faces", "faces", "reference"), [
    # the reference search's best (random starting postures), twice the default plan's margin before
    ("dual_ur5", "dual_ur5-0012", ("+z", "-z"), ("+y", "-y"), 0.20865),
    # without the targets the clearance NLP verifies this pair (its rows enforced), at a margin just below the bound
    ("dual_panda", "dual_panda-0057", ("+z", "-z"), ("+z", "-z"), 0.08220),
])
def test_the_off_centre_targets_reach_the_bound_where_the_centres_are_blocked(robot, problem_id, without_faces,
                                                                              faces, reference):
    """On both problems the branch search at the face centres finds no combination clear of the box. Without
    the off-centre targets dual_ur5-0012 settles for +z/-z at 0.1252 m and dual_panda-0057's clearance NLP
    verifies +z/-z below its bound; with them both plans are aligned postures off the centres, at the pair's
    bound (dual_ur5-0012: the reference margin of the benchmark)."""
    problem = suite_problem(robot, 0, problem_id)
    without = GraspPlanner(robot, PlannerOptions(branch_offset_fraction=None)).plan(problem)
    assert without.success and tuple(without.faces.values()) == without_faces
    assert not without.solver.seed.startswith("offset_")
    plan = GraspPlanner(robot).plan(problem)
    assert plan.success and plan.verification.passed and tuple(plan.faces.values()) == faces
    assert plan.solver.seed.startswith("offset_") and plan.solver.status == ALIGNED_STATUS
    bound = next(c.bound_m for c in plan.candidates if tuple(c.faces.values()) == faces)
    assert plan.margin == pytest.approx(bound, abs=AT_BOUND_M) and plan.margin == pytest.approx(reference, abs=1e-5)
    if problem_id.startswith("dual_ur5"):
        assert plan.margin > without.margin + 0.05
    else:  # the same pair, at least as good, without the clearance NLP (IPOPT's 'enforced' rows)
        assert plan.margin >= without.margin - AT_BOUND_M
        assert without.solver.clearance is ClearanceUse.ENFORCED
        assert plan.solver.total_solves < without.solver.total_solves
    k = int(plan.solver.seed.split("_")[1]) - 1  # the target the seed names: both palms on it
    model = GraspPlanner(robot).robot
    pair = tuple(problem.box.face(f) for f in faces)
    offsets = coaxial_offsets(pair, problem.for_robot(model).inset_m, 0.5)[k]
    poses = urdf_palm_poses(model, model.joint_vector(dict(plan.q)))
    for arm, face, xy in zip(model.arms, pair, offsets, strict=True):
        target = face.T_world_face[:3, 3] + face.T_world_face[:3, :2] @ np.array(xy)
        assert np.linalg.norm(poses[arm][:3, 3] - target) < 1e-6


def test_the_off_centre_targets_run_before_the_capped_nlp_from_the_rest_posture(monkeypatch):
    """dual_panda-0027 (suite seed 0): on +z/-z the NLP from the face IK's posture ends in the box and the branch
    search at the centres finds no combination clear of it. The off-centre targets come next and verify the pair's
    bound, so the capped NLP from the rest posture (which ran out its iterations there) is not solved: one NLP solve.
    Without the targets the rest posture's NLP is solved, and the plan is no better (before MUMPS ran without its
    permuting and scaling, planner.nlp.MUMPS_UNSCALED, the clearance NLP then verified +z/-z just below the bound;
    now it does not, and the branch search verifies -x/+x at 0.2988 m against the targets' 0.3203)."""
    import planner.plan as plan_module

    solved = []
    solve = plan_module._Run._solve

    def recording(self, candidate, name, *args, **kwargs):
        solved.append((tuple(candidate.faces.values()), name))
        return solve(self, candidate, name, *args, **kwargs)

    monkeypatch.setattr(plan_module._Run, "_solve", recording)
    problem = suite_problem("dual_panda", 0, "dual_panda-0027")
    plan = GraspPlanner("dual_panda", PlannerOptions(time_budget_s=None)).plan(problem)
    assert plan.success and plan.verification.passed and dict(plan.faces) == {"left": "+z", "right": "-z"}
    assert plan.solver.seed.startswith("offset_") and plan.solver.status == ALIGNED_STATUS
    bound = next(c.bound_m for c in plan.candidates if dict(c.faces) == {"left": "+z", "right": "-z"})
    assert plan.margin == pytest.approx(bound, abs=AT_BOUND_M)
    assert solved == [(("+z", "-z"), "ik")] and plan.solver.total_solves == 1
    solved.clear()
    without = GraspPlanner("dual_panda", PlannerOptions(time_budget_s=None, branch_offset_fraction=None)).plan(problem)
    assert (("+z", "-z"), "rest") in solved
    assert without.success and plan.margin >= without.margin - AT_BOUND_M


@pytest.mark.parametrize(("field", "value"), [("branch_starts", -1), ("branch_iterations", 0),
                                              ("branch_starts", 2.5), ("rest_distance_m", -0.1),
                                              ("rest_distance_m", math.nan), ("branch_offset_fraction", 0.0),
                                              ("branch_offset_fraction", 1.5), ("branch_offset_fraction", "half")])
def test_bad_branch_options_are_input_errors(field, value):
    """(``rest_distance_m`` and ``branch_offset_fraction``, the other new search options, are checked here too.)"""
    with pytest.raises(InputError, match="^" + field):
        PlannerOptions(**{field: value})
