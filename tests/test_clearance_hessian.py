"""The pruned Hessian and Jacobian of the clearance rows against casadi's exact ones of every term.

References: ``ca.hessian`` and ``ca.jacobian`` of the full expression (the plain smooth minimum of
every term, no grouping, no switch), and the NLP built with
``ClearanceOptions(pruned_hessian=False, pruned_jacobian=False)``, whose ``hess_lag`` and ``jac_g``
casadi generates from the whole graph.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.benchmarks.suite import generate_suite
from planner.clearance import ClearanceOptions, softmin
from planner.clearance_hessian import PRUNE_GAP, RowCurvature, pruned_constraint_jacobian, pruned_lagrangian_hessian
from planner.lazy_clearance import ClearanceUse
from planner.nlp import GraspNLP, NLPOptions
from planner.robot_model import load_robot

K = 1000.0  # [1/m], the default sharpness
EXACT = ClearanceOptions(pruned_hessian=False, pruned_jacobian=False)  # casadi's derivatives of every term


def synthetic_rows(theta: ca.SX, p: ca.SX, far_m: float, poison: bool = True):
    """One row of 2 x 20 terms: a near group on joints (0, 1) and a group ``far_m`` above it on joint 2.
    With ``poison`` the far terms' values are finite but their derivatives NaN (``sqrt`` at 0 times a
    zero slope), so a far group that is evaluated shows in the Hessian."""
    near = [0.02 + 0.01 * ca.sin(theta[0] + 0.1 * i) * ca.cos(theta[1] - 0.05 * i) + 0.001 * p for i in range(20)]
    extra = ca.sqrt(ca.fmax(theta[2] - 10.0, 0.0)) if poison else 0.0
    far = [0.02 + far_m + 0.01 * ca.cos(theta[2] + 0.1 * i) + extra for i in range(20)]
    return near, far


@pytest.mark.parametrize("far_m", [0.08, 0.5])
def test_a_group_far_above_the_minimum_is_not_evaluated_and_the_rest_is_exact(far_m):
    theta, s, p = ca.SX.sym("theta", 3), ca.SX.sym("s"), ca.SX.sym("p")
    near, far = synthetic_rows(theta, p, far_m)
    x = ca.vertcat(theta, s)
    f = -s + 0.1 * ca.sumsqr(theta)
    g = ca.vertcat(ca.sin(theta[0]) * s, softmin(ca.vertcat(*near, *far), K) + s)
    curvature = RowCurvature(theta, p, {1: [*near, *far]}, K)
    H = pruned_lagrangian_hessian(x, p, f, g, theta, curvature)
    # The reference: the far group's weights are exp(-k * far_m) <= exp(-80) of the near ones: in
    # floating point they vanish from the exact Hessian, which is taken without the poisoned terms.
    g_near = ca.vertcat(g[0], softmin(ca.vertcat(*near), K) + s)
    lam_f, lam_g = ca.SX.sym("lf"), ca.SX.sym("lg", 2)
    exact = ca.Function("exact", [x, p, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g_near), x)[0])])
    rng = np.random.default_rng(3)
    for _ in range(20):
        xv = rng.uniform(-1, 1, 4)
        args = (xv, rng.uniform(-1, 1), rng.uniform(0.5, 2), rng.uniform(-3, 3, 2))
        got, want = np.array(H(*args).full()), np.array(exact(*args).full())
        assert np.all(np.isfinite(got))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9 * np.abs(want).max())
        assert curvature.evaluated_groups(xv[:3], args[1]) == {1: (1, 2)}  # what the diagnostic reports


def test_a_group_within_the_gap_is_evaluated():
    theta, s, p = ca.SX.sym("theta", 3), ca.SX.sym("s"), ca.SX.sym("p")
    x = ca.vertcat(theta, s)
    xv = np.r_[0.3, -0.2, 0.5, 0.0]
    near, far = synthetic_rows(theta, p, 0.5 * PRUNE_GAP / K)  # 2 cm above: weights ~exp(-20), kept
    curvature = RowCurvature(theta, p, {0: [*near, *far]}, K)
    H = pruned_lagrangian_hessian(x, p, -s, softmin(ca.vertcat(*near, *far), K), theta, curvature)
    assert np.isnan(np.array(H(xv, 0.1, 1.0, 1.0).full())).any()  # the poisoned group was evaluated
    assert curvature.evaluated_groups(xv[:3], 0.1) == {0: (2, 2)}
    near, far = synthetic_rows(theta, p, 0.5 * PRUNE_GAP / K, poison=False)
    g = softmin(ca.vertcat(*near, *far), K)
    H = pruned_lagrangian_hessian(x, p, -s, g, theta, RowCurvature(theta, p, {0: [*near, *far]}, K))
    lam = ca.SX.sym("lg")
    exact = ca.Function("exact", [x, p, lam], [ca.triu(ca.hessian(lam * g, x)[0])])
    want = np.array(exact(xv, 0.1, 2.0).full())
    assert np.abs(want[2, 2]) > 1e-6  # the far group's curvature counts here
    np.testing.assert_allclose(np.array(H(xv, 0.1, 0.0, 2.0).full()), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("far_m", [0.08, 0.5])
def test_the_jacobian_counts_every_term(far_m):
    theta, s, sigma, p = ca.SX.sym("theta", 3), ca.SX.sym("s"), ca.SX.sym("sigma"), ca.SX.sym("p")
    near, far = synthetic_rows(theta, p, far_m, poison=False)
    x = ca.vertcat(theta, s, sigma)
    g = ca.vertcat(ca.sin(theta[0]) * s, softmin(ca.vertcat(*near, *far), K) + sigma - 2.0 * s)  # an elastic row
    J = pruned_constraint_jacobian(x, p, g, theta, RowCurvature(theta, p, {1: [*near, *far]}, K))
    exact = ca.Function("exact", [x, p], [g, ca.jacobian(g, x)])
    assert J.sparsity_out(1) == ca.jacobian_sparsity(g, x)  # casadi's own structure
    rng = np.random.default_rng(4)
    for _ in range(20):
        args = (rng.uniform(-1, 1, 5), rng.uniform(-1, 1))
        (got_g, got), (want_g, want) = J(*args), exact(*args)
        np.testing.assert_allclose(got_g.full(), want_g.full(), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(got.full(), want.full(), rtol=1e-12, atol=1e-14)


def test_terms_written_in_intermediates_get_the_derivatives_of_the_composition():
    """Terms of intermediates ``z(theta)`` (two blocks, nonlinear in theta, like two link poses): the pruned
    Hessian and the Jacobian against casadi's of the terms written in theta directly."""
    theta, s, p = ca.SX.sym("theta", 3), ca.SX.sym("s"), ca.SX.sym("p")
    z = ca.SX.sym("z", 4)
    z_of_theta = ca.vertcat(ca.sin(theta[0]) * ca.cos(theta[1]), theta[0] * theta[1] + p,
                            ca.cos(theta[2]) * theta[1], ca.exp(0.3 * theta[2]))
    # two groups (the terms on both blocks, the terms on the second alone), both near the row's minimum: every
    # term's curvature counts, through the intermediates' own curvature too
    both = [0.02 + 0.01 * ca.sin(z[0] + 0.1 * i) * ca.cos(z[1] - 0.05 * i) + 0.002 * z[2] * z[3] for i in range(20)]
    second = [0.02 + 0.0004 * (1 + 0.1 * i) + 0.01 * ca.cos(z[2] + 0.1 * i) * z[3] for i in range(20)]
    g = softmin(ca.vertcat(*both, *second), K) + s
    in_theta = ca.substitute(g, z, z_of_theta)
    x = ca.vertcat(theta, s)
    curvature = RowCurvature(theta, p, {0: [*both, *second]}, K, intermediates=(z, z_of_theta, [[0, 1], [2, 3]]))
    H = pruned_lagrangian_hessian(x, p, -s, in_theta, theta, curvature)
    J = pruned_constraint_jacobian(x, p, in_theta, theta, curvature)
    lam = ca.SX.sym("lg")
    exact_h = ca.Function("exact", [x, p, lam], [ca.triu(ca.hessian(lam * in_theta, x)[0])])
    exact_j = ca.Function("exact_j", [x, p], [ca.jacobian(in_theta, x)])
    rng = np.random.default_rng(6)
    for _ in range(20):
        xv, pv, lv = rng.uniform(-1, 1, 4), rng.uniform(-0.5, 0.5), rng.uniform(0.5, 2)
        want = np.array(exact_h(xv, pv, lv).full())
        assert np.abs(want[:3, :3]).max() > 1e-6
        np.testing.assert_allclose(np.array(H(xv, pv, 0.0, lv).full()), want, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(J(xv, pv)[1].full(), exact_j(xv, pv).full(), rtol=1e-12, atol=1e-14)
    assert curvature.evaluated_groups(np.zeros(3), 0.0) == {0: (2, 2)}  # both groups evaluated


def test_a_row_not_linear_beyond_theta_is_refused():
    theta, s, p = ca.SX.sym("theta", 3), ca.SX.sym("s"), ca.SX.sym("p")
    near, far = synthetic_rows(theta, p, 0.5, poison=False)
    g = softmin(ca.vertcat(*near, *far), K) + s ** 2
    with pytest.raises(ValueError, match="not linear"):
        pruned_constraint_jacobian(ca.vertcat(theta, s), p, g, theta, RowCurvature(theta, p, {0: [*near, *far]}, K))


@pytest.fixture(scope="module")
def dual_panda():
    return load_robot("dual_panda")


@pytest.fixture(scope="module")
def panda_nlps(dual_panda):
    return GraspNLP(dual_panda), GraspNLP(dual_panda, NLPOptions(clearance=EXACT))


def postures(robot, n, seed):
    """Suite problems (a face pair each) and postures near rest, near the limits and between."""
    rng = np.random.default_rng(seed)
    for i, case in enumerate(generate_suite("dual_panda", n, seed=seed)):
        problem = case.problem.for_robot(robot)
        faces = problem.box.faces()
        pair = (faces[2 * (i % 3)], faces[2 * (i % 3) + 1])
        spread = (0.1, 0.6, 1.5)[i % 3]
        theta = np.clip(robot.rest + spread * rng.uniform(-1, 1, robot.model.nv), robot.lower, robot.upper)
        yield theta, problem, pair, rng


@pytest.mark.parametrize("form", ["hard", "elastic"])
def test_the_nlps_hessian_and_jacobian_are_casadis_exact_ones(panda_nlps, dual_panda, form):
    pruned, exact = panda_nlps
    index = 0 if form == "hard" else 3
    with pruned._functions.checkout() as a, exact._functions.checkout() as b:
        Ha, Hb = a[index].get_function("nlp_hess_l"), b[index].get_function("nlp_hess_l")
        Ja, Jb = a[index].get_function("nlp_jac_g"), b[index].get_function("nlp_jac_g")
    assert Ha.sparsity_out(0).is_triu() and Ha.size_out(0) == Hb.size_out(0)
    assert Ja.sparsity_out(1) == Jb.sparsity_out(1)  # the same KKT structure for IPOPT
    n_clear = len(pruned.clearance_names)
    skipped = 0
    for theta, problem, pair, rng in postures(dual_panda, 12, seed=5):
        p = pruned.parameter_vector(problem, pair)
        groups = pruned.pruned_groups(theta, problem, pair)
        assert set(groups) == {"clear_box", "clear_arms", "clear_self", "clear_body"}
        assert all(1 <= evaluated <= total for evaluated, total in groups.values())
        skipped += sum(total - evaluated for evaluated, total in groups.values())
        x = np.r_[theta, 0.05, rng.uniform(0, 0.01, n_clear)] if form == "elastic" else np.r_[theta, 0.05]
        lam_g = rng.uniform(-2, 2, Ha.size1_in(3))
        got, want = np.array(Ha(x, p, 1.0, lam_g).full()), np.array(Hb(x, p, 1.0, lam_g).full())
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        (ga, got), (gb, want) = Ja(x, p), Jb(x, p)
        np.testing.assert_allclose(ga.full(), gb.full(), rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(got.full(), want.full(), rtol=1e-10, atol=1e-10 * np.abs(want.full()).max())
    assert skipped > 0  # the comparison covers skipped groups, not only a full evaluation


@pytest.mark.parametrize("form", ["hard", "elastic"])
def test_the_derivatives_agree_on_every_iterate_of_a_clearance_solve(panda_nlps, dual_panda, form, monkeypatch):
    """dual_panda-0041 on +y/-y from the optimum without the rows (which breaks a sphere row): the
    planner's clearance solve, with casadi's full Hessian and Jacobian, its iterates and multipliers recorded."""
    import dataclasses

    import planner.nlp as nlp_module
    from planner.seeds import face_ik

    pruned, exact = panda_nlps
    problem = dataclasses.replace(generate_suite("dual_panda", 42, 0)[41].problem, faces=("+y", "-y"))
    problem = problem.for_robot(dual_panda)
    faces = tuple(problem.box.face(f) for f in ("+y", "-y"))
    relaxation = GraspNLP(dual_panda, NLPOptions(clearance=None))
    relaxed = relaxation.solve(problem, faces, face_ik(dual_panda, faces, dual_panda.rest, problem.inset_m).theta)
    assert not exact.clearance_satisfied(relaxed.theta, problem, faces)
    iterates = []
    lam_g = ca.nlpsol_out().index("lam_g")
    evaluate = nlp_module.Deadline.eval_buffer

    def spy(self, arg, res):  # (IPOPT's iteration callback, called with casadi's buffers)
        iterates.append((np.frombuffer(arg[0], dtype=float).copy(), np.frombuffer(arg[lam_g], dtype=float).copy()))
        return evaluate(self, arg, res)

    monkeypatch.setattr(nlp_module.Deadline, "eval_buffer", spy)
    solve = exact.solve_elastic if form == "elastic" else exact.solve
    solution = solve(problem, faces, relaxed.theta)
    # (iteration 0 is a call; IPOPT calls it again at the same iterate as a restoration phase starts and ends)
    assert solution.converged and len(iterates) >= solution.iterations + 1
    index = 3 if form == "elastic" else 0
    with pruned._functions.checkout() as a, exact._functions.checkout() as b:
        Ha, Hb = a[index].get_function("nlp_hess_l"), b[index].get_function("nlp_hess_l")
        Ja, Jb = a[index].get_function("nlp_jac_g"), b[index].get_function("nlp_jac_g")
    p, skipped = pruned.parameter_vector(problem, faces), 0
    for x, lam in iterates:
        want = np.array(Hb(x, p, 1.0, lam).full())
        np.testing.assert_allclose(np.array(Ha(x, p, 1.0, lam).full()), want, rtol=1e-10,
                                   atol=1e-10 * np.abs(want).max())
        want = Jb(x, p)[1].full()
        np.testing.assert_allclose(Ja(x, p)[1].full(), want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
        groups = pruned.pruned_groups(x[:dual_panda.nv], problem, faces)
        skipped += sum(total - evaluated for evaluated, total in groups.values())
    assert skipped > 0


def test_a_plan_with_the_pruned_derivatives_is_the_exact_ones_plan(dual_panda):
    from planner.plan import GraspPlanner, PlannerOptions

    problem = next(c.problem for c in generate_suite("dual_panda", 60, seed=0) if c.problem.name == "dual_panda-0041")
    # without the branch search, which finds +y/-y's aligned posture clear of the box with no clearance solve
    exact = GraspPlanner(dual_panda, PlannerOptions(nlp=NLPOptions(clearance=EXACT), branch_starts=0)).plan(problem)
    pruned = GraspPlanner(dual_panda, PlannerOptions(branch_starts=0)).plan(problem)
    assert pruned.success and exact.success
    assert pruned.faces == exact.faces
    assert pruned.solver.clearance in (ClearanceUse.ENFORCED, ClearanceUse.ELASTIC)  # the clearance NLP decided
    assert pruned.solver.clearance == exact.solver.clearance
    assert abs(pruned.margin - exact.margin) <= 1e-9
    np.testing.assert_allclose(dual_panda.joint_vector(pruned.q), dual_panda.joint_vector(exact.q), atol=1e-6)


def test_the_option_is_checked():
    from planner.exceptions import InputError

    with pytest.raises(InputError, match="pruned_hessian"):
        ClearanceOptions(pruned_hessian="yes")
    with pytest.raises(InputError, match="pruned_jacobian"):
        ClearanceOptions(pruned_jacobian=1)


def comparison(capsys, argv: list[str], label: str, count: int) -> None:
    """Run the plan comparison benchmark on ``argv``; its one row, ``label``, over ``count`` problems is consistent:
    each side verified at least one and at most all, and the better/worse counts explain the difference."""
    from planner.benchmarks import clearance_hessian

    assert clearance_hessian.main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and out[1].startswith(label)
    fields = out[1].split()
    verified_pruned, problems = (int(v) for v in fields[1].split("/"))
    verified_full, better, worse = int(fields[2]), int(fields[3]), int(fields[4])
    assert problems == count and 1 <= verified_pruned <= count and 1 <= verified_full <= count
    assert better + worse <= count and verified_pruned - verified_full <= better


def test_the_plan_comparison_benchmark_runs_both_hessians(capsys):
    argv = ["--problems", "baxter_elbow_obstacle", "--moves", "2", "--seed", "31"]
    comparison(capsys, argv, "baxter_elbow_obstacle", 2)


def test_the_plan_comparison_benchmark_plans_suites_with_either_jacobian(capsys):
    argv = ["--suite", "dual_panda", "--suite-problems", "3", "--exact", "jacobian"]
    comparison(capsys, argv, "dual_panda-suite-s0", 3)


def test_the_plan_comparison_benchmark_plans_through_the_clearance_nlp(monkeypatch):
    """Both sides plan without the branch search, so the elbow's moved boxes reach the clearance NLP, whose
    derivatives the benchmark compares (with the search, an aligned posture clear of the obstacle decides
    them first)."""
    from planner.benchmarks import clearance_hessian
    from planner.plan import GraspPlanner

    uses = []
    original = GraspPlanner.plan

    def spy(self, problem, **kwargs):
        plan = original(self, problem, **kwargs)
        uses.append((self.options.branch_starts, plan.solver.clearance if plan.solver else None))
        return plan

    monkeypatch.setattr(GraspPlanner, "plan", spy)
    clearance_hessian.compare("baxter_elbow_obstacle", 2, 31)
    assert uses and all(starts == 0 for starts, _ in uses)
    assert any(use in (ClearanceUse.ENFORCED, ClearanceUse.ELASTIC) for _, use in uses)
