"""The grasp NLP (planner/nlp.py) on Baxter, against independent references.

- Closure constraints vs the exact closure margin (planner.geometry.margin, pinocchio palm poses):
  the K-gon rim margins never exceed the exact margin (the circumscribed polygon contains
  the disk and the point margin is concave), and fall short of it by at most
  ``a (1/cos(pi/K) - 1)`` (the point margin is 1-Lipschitz) plus the |d_perp| smoothing
  (eps = 1e-6 m).
- The constraint vector against a numpy re-implementation on pinocchio's forward
  kinematics (1e-12), and the solver's own Jacobian / objective gradient (the functions
  IPOPT calls, ``nlp_jac_g`` and ``nlp_grad_f``) against central finite differences of
  that reference (h = 1e-6 rad, tolerance 1e-7).
- A solve on the default carton reaches the K-gon bound of aligned palms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rim_rows import grasp_rows

from planner import InputError
from planner.exceptions import SolverError
from planner.geometry.margin import closure_margin
from planner.nlp import PAIR_BOUND_STATUS, SUCCESS_STATUSES, GraspNLP, NLPOptions
from planner.problem import GraspProblem, load_problem
from planner.robot_model import load_robot
from planner.seeds import face_ik

MU, A = 0.5, 0.06
PERP_EPS = 1e-6  # the NLP's smoothing of |d_perp| [m]


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


GRASP_ONLY = NLPOptions(clearance=None)  # these tests are about the grasp rows; tests/test_clearance.py covers the rest


@pytest.fixture(scope="module")
def nlp(robot):
    return GraspNLP(robot, GRASP_ONLY)


@pytest.fixture(scope="module")
def carton():
    """The default problem's box; Baxter's left arm (+y side) on +y, the right on -y."""
    return load_problem("baxter_carton").box


@pytest.fixture(scope="module")
def faces(carton):
    return carton.face("+y"), carton.face("-y")


@pytest.fixture(scope="module")
def solved(robot, nlp, carton, faces):
    seed = face_ik(robot, faces, robot.rest, A)
    return nlp.solve(problem_of(carton), faces, seed.theta)


def problem_of(box, inset: float | None = None) -> GraspProblem:
    """The test problem of ``box`` (mu, palm radius A, the inset: A unless given)."""
    return GraspProblem(box=box, mu=MU, palm_radius=A, face_inset_m=inset)


def g_reference(robot, faces, x: np.ndarray, K: int) -> np.ndarray:
    """The constraint vector of planner.nlp's docstring, on pinocchio's palm poses (closure rows minus ``s``)."""
    theta, s = x[:-1], x[-1]
    poses = robot.palm_poses(theta)
    frames = [(f.T_world_face[:3, :3], f.T_world_face[:3, 3]) for f in faces]
    rows = grasp_rows([poses[arm] for arm in robot.arms], frames, K, MU, A, PERP_EPS)
    rows[12:] -= s
    return rows


def central_jacobian(fun, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((np.atleast_1d(fun(x + e)) - np.atleast_1d(fun(x - e))) / (2.0 * h))
    return np.column_stack(cols)


# --------------------------------------------------------------------------------------
# (1) Closure constraints are conservative


def check_closure_bounds(robot, nlp, p: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    K = nlp.options.rim_points
    slack = A * (1.0 / math.cos(math.pi / K) - 1.0)
    exact_all = []
    for theta in thetas:
        rim = float(np.min(np.asarray(nlp._closure(theta, p))))
        poses = robot.palm_poses(theta)
        exact = closure_margin(poses[robot.arms[0]], poses[robot.arms[1]], A, MU)
        # Never above the exact margin (1e-9: the exact margin's own accuracy is 1e-9 a).
        assert rim <= exact + 1e-9, (theta, rim, exact)
        # At most the polygon's overshoot below it (1e-6 covers the eps smoothing).
        assert rim >= exact - slack - 1e-6, (theta, rim, exact)
        exact_all.append(exact)
    return np.array(exact_all)


def test_closure_constraints_never_overestimate_the_exact_margin(robot, nlp, faces):
    """200 joint vectors uniform within the limits (seed 11)."""
    rng = np.random.default_rng(11)
    p = GraspNLP.parameters(faces, MU, A, robot.rest)
    thetas = rng.uniform(robot.lower, robot.upper, size=(200, robot.nv))
    check_closure_bounds(robot, nlp, p, thetas)


def test_closure_constraints_near_a_grasp(robot, nlp, faces, solved):
    """100 postures around the solved grasp (seed 12): facing palms, margins of both signs."""
    rng = np.random.default_rng(12)
    p = GraspNLP.parameters(faces, MU, A, robot.rest)
    thetas = np.clip(solved.theta + rng.normal(scale=0.08, size=(100, robot.nv)), robot.lower, robot.upper)
    for theta in thetas:  # the palms face each other
        poses = robot.palm_poses(theta)
        L, R = poses[robot.arms[0]], poses[robot.arms[1]]
        d = R[:3, 3] - L[:3, 3]
        assert L[:3, 2] @ d > 0.0 and R[:3, 2] @ -d > 0.0
    exact = check_closure_bounds(robot, nlp, p, thetas)
    assert (exact > 0).sum() >= 10 and (exact < 0).sum() >= 10  # both sides of the FCGC boundary


def test_closure_constraints_match_numpy_reference(robot, nlp, faces):
    rng = np.random.default_rng(13)
    p = GraspNLP.parameters(faces, MU, A, robot.rest)
    K = nlp.options.rim_points
    for theta in rng.uniform(robot.lower, robot.upper, size=(10, robot.nv)):
        x = np.r_[theta, 0.0]
        ref = g_reference(robot, faces, x, K)[12:]
        np.testing.assert_allclose(np.asarray(nlp._closure(theta, p)).ravel(), ref, atol=1e-12)


# --------------------------------------------------------------------------------------
# (2) Derivatives used by IPOPT vs finite differences


def test_constraint_values_and_jacobian(robot, nlp, faces, solved):
    """g and IPOPT's jac_g at 5 random points and at the solution vs numpy / central differences."""
    rng = np.random.default_rng(21)
    p = GraspNLP.parameters(faces, MU, A, robot.rest)
    jac_g = nlp._solver.get_function("nlp_jac_g")
    K = nlp.options.rim_points
    points = [np.r_[th, rng.uniform(-0.1, 0.1)] for th in rng.uniform(robot.lower, robot.upper, size=(5, robot.nv))]
    points.append(np.r_[solved.theta, solved.margin_lower_bound])
    for x in points:
        g, J = (np.asarray(v) for v in jac_g(x, p))
        np.testing.assert_allclose(g.ravel(), g_reference(robot, faces, x, K), atol=1e-12)
        J_fd = central_jacobian(lambda y: g_reference(robot, faces, y, K), x)
        assert J.shape == J_fd.shape == (12 + 2 * K, robot.nv + 1)
        # Central differences, h = 1e-6: truncation ~1e-12, round-off ~1e-10.
        np.testing.assert_allclose(J, J_fd, atol=1e-7)
        np.testing.assert_array_equal(J[12:, -1], -1.0)  # d(closure - s)/ds


@pytest.mark.parametrize("w", [0.0, 0.05])
def test_objective_gradient(robot, faces, w):
    nlp = GraspNLP(robot, NLPOptions(regularization=w, clearance=None))
    rng = np.random.default_rng(22)
    rest = rng.uniform(robot.lower, robot.upper)
    p = GraspNLP.parameters(faces, MU, A, rest)
    grad_f = nlp._solver.get_function("nlp_grad_f")

    def f_ref(x):
        return -x[-1] / A + w * np.sum((x[:-1] - rest) ** 2) / robot.nv

    for _ in range(3):
        x = np.r_[rng.uniform(robot.lower, robot.upper), rng.uniform(-0.1, 0.1)]
        f, grad = (np.asarray(v).ravel() for v in grad_f(x, p))
        assert f[0] == pytest.approx(f_ref(x), abs=1e-12)
        np.testing.assert_allclose(grad, central_jacobian(f_ref, x).ravel(), atol=1e-7)
        np.testing.assert_allclose(grad, np.r_[2.0 * w * (x[:-1] - rest) / robot.nv, -1.0 / A], atol=1e-12)


# --------------------------------------------------------------------------------------
# (3) A solve reaches the aligned bound


def kgon_aligned_bound(width: float, K: int) -> float:
    """Margin of coaxial palms ``width`` apart with the rim on the circumscribed K-gon."""
    return (MU * (width - A / MU) - A / math.cos(math.pi / K)) / math.sqrt(1.0 + MU**2)


def check_solution(robot, nlp, faces, solution, inset: float) -> None:
    K = nlp.options.rim_points
    # IPOPT's convergence, or the stop at the pair's bound (the margin below is checked against the bound written here)
    assert solution.converged and solution.status in SUCCESS_STATUSES | {PAIR_BOUND_STATUS}, solution.status
    assert np.all(solution.theta >= robot.lower) and np.all(solution.theta <= robot.upper)
    assert solution.max_violation <= 1e-8
    poses = robot.palm_poses(solution.theta)
    for arm, face in zip(robot.arms, faces, strict=True):
        T, F = poses[arm], face.T_world_face
        d, n = T[:3, 3] - F[:3, 3], T[:3, 2]
        assert abs(F[:3, 2] @ d) <= 1e-8            # palm centre on the face plane [m]
        assert abs(F[:3, 0] @ n) <= 1e-8 and abs(F[:3, 1] @ n) <= 1e-8
        assert F[:3, 2] @ n >= 1.0 - 1e-8            # palm normal = inward face normal
        ex, ey = face.half_extents
        assert abs(F[:3, 0] @ d) <= ex - inset + 1e-8 and abs(F[:3, 1] @ d) <= ey - inset + 1e-8
    width = faces[0].width
    assert solution.margin_lower_bound == pytest.approx(kgon_aligned_bound(width, K), abs=1e-6)
    exact = closure_margin(poses[robot.arms[0]], poses[robot.arms[1]], A, MU)
    assert solution.margin_lower_bound <= exact + 1e-9
    assert exact == pytest.approx((MU * width - 2 * A) / math.sqrt(1 + MU**2), abs=1e-6)  # aligned palms


def test_solve_reaches_the_kgon_aligned_bound(robot, nlp, carton, faces, solved):
    """The face IK puts the palms coaxially on their faces: the solve stops at its start, the pair's bound; IPOPT
    run to its own end (pair_bound_stop=False) iterates and reaches the same bound."""
    check_solution(robot, nlp, faces, solved, A)
    assert solved.status == PAIR_BOUND_STATUS and solved.iterations == 0 and solved.time_s > 0.0
    seed = face_ik(robot, faces, robot.rest, A)
    full = GraspNLP(robot, NLPOptions(clearance=None, pair_bound_stop=False)).solve(problem_of(carton), faces,
                                                                                   seed.theta)
    check_solution(robot, nlp, faces, full, A)
    assert full.status in SUCCESS_STATUSES and full.iterations >= 1


def test_another_box_reuses_the_same_nlp(robot, nlp, carton):
    """A shifted, narrower box with the same NLP object: no rebuild, its own bound."""
    from planner.box import Box

    pose = carton.pose.copy()
    pose[:3, 3] += [-0.05, 0.02, 0.08]
    box = Box(size=(0.28, 0.34, 0.26), pose=pose)
    faces = (box.face("+y"), box.face("-y"))
    seed = face_ik(robot, faces, robot.rest, A)
    check_solution(robot, nlp, faces, nlp.solve(problem_of(box), faces, seed.theta), A)


def test_unreachable_box_returns_unconverged_without_raising(robot, nlp):
    from planner.box import Box

    box = load_problem("baxter_out_of_reach").box
    assert isinstance(box, Box)
    faces = (box.face("+y"), box.face("-y"))
    solution = nlp.solve(problem_of(box), faces, robot.rest)
    assert not solution.converged and solution.status not in SUCCESS_STATUSES
    assert isinstance(solution.status, str) and solution.status


def test_start_outside_the_limits_is_clipped(robot, nlp, carton, faces, solved):
    theta0 = solved.theta.copy()
    theta0[0] = robot.upper[0] + 1.0
    solution = nlp.solve(problem_of(carton), faces, theta0)
    assert np.all(solution.theta >= robot.lower) and np.all(solution.theta <= robot.upper)


# --------------------------------------------------------------------------------------
# (4) Option validation, (5) caching


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"rim_points": 5}, "rim_points"),
    ({"rim_points": 0}, "rim_points"),
    ({"rim_points": 16.0}, "rim_points"),
    ({"regularization": -1e-3}, "regularization"),
    ({"regularization": math.nan}, "regularization"),
    ({"regularization": math.inf}, "regularization"),
    ({"max_iter": 0}, "max_iter"),
    ({"max_iter": 10.5}, "max_iter"),
    ({"tol": 0.0}, "tol"),
    ({"tol": math.nan}, "tol"),
    ({"constr_viol_tol": -1e-9}, "constr_viol_tol"),
])
def test_bad_options_raise_input_error(kwargs, field):
    with pytest.raises(InputError, match=rf"^{field}: ") as info:
        NLPOptions(**kwargs)
    assert info.value.field == field


def test_unavailable_linear_solver_names_the_valid_ones():
    with pytest.raises(InputError, match=r"^linear_solver: 'ma27'.*'mumps', 'spral'"):
        NLPOptions(linear_solver="ma27")


@pytest.mark.parametrize(("kwargs", "field"), [({"regularization": "small"}, "regularization"),
                                               ({"regularization": True}, "regularization"),
                                               ({"tol": None}, "tol"),
                                               ({"constr_viol_tol": "tiny"}, "constr_viol_tol")])
def test_non_numeric_option_raises_input_error(kwargs, field):
    with pytest.raises(InputError, match=rf"^{field}: "):
        NLPOptions(**kwargs)


def test_non_mapping_ipopt_options_raise_input_error():
    with pytest.raises(InputError, match=r"^ipopt: "):
        NLPOptions(ipopt=3)  # type: ignore[arg-type]


def test_inset_larger_than_the_face_is_an_input_error(robot, nlp, carton, faces):
    with pytest.raises(InputError, match=r"^inset: 0.2 m is more than face \+y's half extents"):
        nlp.solve(problem_of(carton, inset=0.2), faces, robot.rest)  # half extents are 0.15 m


def test_unknown_ipopt_option_is_a_solver_error_at_build(robot):
    with pytest.raises(SolverError, match=r"(?s)could not build the IPOPT solver.*no_such_option"):
        GraspNLP(robot, NLPOptions(ipopt={"no_such_option": 1}))


def test_options_are_frozen_and_keyed():
    extra = {"print_level": 0}
    options = NLPOptions(ipopt=extra)
    extra["print_level"] = 5  # copied: the caller's dict does not change the options
    assert options.ipopt["print_level"] == 0
    with pytest.raises(TypeError):
        options.ipopt["print_level"] = 5  # type: ignore[index]
    assert options.key() == NLPOptions(ipopt={"print_level": 0}).key()
    assert options.key() != NLPOptions().key()
    hash(options.key())


def test_nlp_structure_follows_its_options(robot, nlp):
    other = GraspNLP(robot, NLPOptions(rim_points=8, clearance=None))
    assert other.options.rim_points == 8
    assert other._n_closure == 16 and nlp._n_closure == 32
    assert nlp.build_time_s < 2.0  # the one-time build target [s]


def test_mumps_gets_neither_permutation_nor_scaling_unless_the_options_say_so(robot, nlp, carton, faces):
    """The NLP's MUMPS runs without its permuting and scaling (planner.nlp.MUMPS_UNSCALED): the default solve is
    bit for bit the one with those options given, and not the one with IPOPT's own (7 and 77), which
    NLPOptions.ipopt restores."""
    from planner.nlp import MUMPS_UNSCALED

    assert dict(MUMPS_UNSCALED) == {"mumps_permuting_scaling": 0, "mumps_scaling": 0}
    seed = face_ik(robot, faces, robot.rest, A).theta + 0.05  # off the faces: a solve of several iterations
    problem = problem_of(carton)
    default = nlp.solve(problem, faces, seed)
    given = GraspNLP(robot, NLPOptions(clearance=None, ipopt=dict(MUMPS_UNSCALED))).solve(problem, faces, seed)
    scaled = GraspNLP(robot, NLPOptions(clearance=None, ipopt={"mumps_permuting_scaling": 7, "mumps_scaling": 77}))
    ipopt_defaults = scaled.solve(problem, faces, seed)
    assert default.converged and ipopt_defaults.converged and default.iterations > 5
    assert default.theta.tobytes() == given.theta.tobytes() and default.iterations == given.iterations
    assert default.theta.tobytes() != ipopt_defaults.theta.tobytes()
    assert abs(default.margin_lower_bound - ipopt_defaults.margin_lower_bound) < 1e-9  # the same optimum


@pytest.mark.parametrize("kwargs, field", [
    (dict(after=0), "after"), (dict(after=4, window=5), "window"), (dict(window=0), "window"),
    (dict(violation=0.0), "violation"), (dict(ratio=-1.0), "ratio"), (dict(after=2.5), "after"),
])
def test_bad_stall_rules_raise_input_errors_naming_the_field(kwargs, field):
    from planner.nlp import Stall

    with pytest.raises(InputError, match=rf"^{field}: "):
        Stall(**kwargs)


def test_a_stalled_solve_stops_where_its_rule_fires_on_the_capped_solves_iterates(robot, nlp, carton, faces):
    """The default stall rule (planner.nlp.Stall) against its own definition, applied to a reference trajectory
    built without it: the row violation after k iterations is that of the solve capped at k (the cap stops at
    the same iterate). From the rest posture + 0.3 rad the rows stay 1.5 m/rad short (IPOPT alone ends
    infeasible after 112 iterations): the stalled solve stops at the first k the definition picks, at that
    capped solve's iterate bit for bit. From + 1.0 rad the solve converges after 28 iterations, its violation
    falling on the way: the rule leaves it alone, bit for bit."""
    from planner.nlp import CAP_STATUS, STALL_STATUS, Stall

    problem = problem_of(carton)
    rule = Stall()
    seed = robot.rest + 0.3
    reference = [nlp.solve(problem, faces, seed, max_iter=k) for k in range(31)]
    assert all(r.status == CAP_STATUS for r in reference[1:])  # none converged in 30 iterations
    v = [r.max_violation for r in reference]
    fires = next(k for k in range(rule.after, 31) if v[k] > rule.violation and v[k] > rule.ratio * v[k - rule.window])
    stalled = nlp.solve(problem, faces, seed, max_iter=30, stall=rule)
    assert stalled.status == STALL_STATUS and not stalled.converged
    assert stalled.iterations == fires < 30
    assert stalled.theta.tobytes() == reference[fires].theta.tobytes()

    seed = robot.rest + 1.0
    alone = nlp.solve(problem, faces, seed, max_iter=30)
    kept = nlp.solve(problem, faces, seed, max_iter=30, stall=rule)
    assert alone.converged and alone.iterations > rule.after + rule.window
    assert kept.status == alone.status and kept.iterations == alone.iterations
    assert kept.theta.tobytes() == alone.theta.tobytes()


def test_the_pair_bound_is_the_most_the_closure_rows_admit_on_the_faces(nlp, carton, faces):
    """GraspNLP.pair_bound against the rows of tests/rim_rows.py (no planner code) on palms lying on the carton's
    +y/-y faces: coaxial palms, at any in-plane turn of either polygon, reach it to 1e-12; 2000 random lateral
    offsets and turns (seed 5) never exceed it. Faces that are not opposite have none."""
    from rim_rows import rim_margins

    K = nlp.options.rim_points
    bound = nlp.pair_bound(faces, MU, A)
    frames = [f.T_world_face for f in faces]

    def palm(F, offset, turn):
        T = np.eye(4)
        R = F[:3, :3] @ np.array([[math.cos(turn), -math.sin(turn), 0.0], [math.sin(turn), math.cos(turn), 0.0],
                                  [0.0, 0.0, 1.0]])
        T[:3, :3], T[:3, 3] = R, F[:3, 3] + F[:3, :2] @ offset
        return T

    def s_max(T1, T2):
        return min(np.min(rim_margins(T1, T2, K, MU, A, PERP_EPS)), np.min(rim_margins(T2, T1, K, MU, A, PERP_EPS)))

    rng = np.random.default_rng(5)
    # the second face's frame: its x axis mirrored through the first's, so equal offsets are coaxial
    F2 = frames[1]
    along = lambda o: np.linalg.lstsq(F2[:3, :2], frames[0][:3, :2] @ o, rcond=None)[0]  # noqa: E731
    for _ in range(20):
        o, t1, t2 = rng.uniform(-0.05, 0.05, 2), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        assert s_max(palm(frames[0], o, t1), palm(F2, along(o), t2)) == pytest.approx(bound, abs=1e-12)
    for _ in range(2000):
        T1 = palm(frames[0], rng.uniform(-0.1, 0.1, 2), rng.uniform(-math.pi, math.pi))
        T2 = palm(F2, rng.uniform(-0.1, 0.1, 2), rng.uniform(-math.pi, math.pi))
        assert s_max(T1, T2) <= bound + 1e-15
    assert nlp.pair_bound((carton.face("+y"), carton.face("+x")), MU, A) is None
    assert nlp.pair_bound((carton.face("+y"), carton.face("+y")), MU, A) is None


def test_a_solve_that_reaches_the_pair_bound_stops_there(robot, nlp, carton, faces):
    """From a seed off the faces the solve reaches the pair bound with every row holding and stops
    (PAIR_BOUND_STATUS, converged), in fewer iterations than IPOPT's own convergence to the same margin (to 1e-8);
    the option pair_bound_stop=False leaves IPOPT to its end."""
    problem = problem_of(carton)
    seed = face_ik(robot, faces, robot.rest, A).theta + 0.05  # (11 against 15 iterations)
    stopped = nlp.solve(problem, faces, seed)
    full = GraspNLP(robot, NLPOptions(clearance=None, pair_bound_stop=False)).solve(problem, faces, seed)
    bound = nlp.pair_bound(faces, MU, A)
    assert stopped.status == PAIR_BOUND_STATUS and stopped.converged
    assert full.status in SUCCESS_STATUSES and full.iterations > stopped.iterations
    assert stopped.margin_lower_bound >= bound - 1e-9 and abs(full.margin_lower_bound - bound) < 1e-8
    assert stopped.max_violation <= 1e-8
    with pytest.raises(InputError, match=r"^pair_bound_stop: "):
        NLPOptions(pair_bound_stop=1)  # type: ignore[arg-type]
