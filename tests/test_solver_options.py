"""The solver-options benchmark, end to end on a few suite problems that need the clearance rows."""

from __future__ import annotations

import re

from planner.benchmarks import solver_options


def test_it_re_solves_the_planners_clearance_solves_with_the_exact_derivatives(monkeypatch, capsys):
    # Only the planner's own IPOPT options (the others cost minutes, not what this test is about).
    monkeypatch.setattr(solver_options, "OPTION_SETS", {"planner (mumps, adaptive)": {}})
    assert solver_options.main(["--robot", "dual_panda", "--problems", "18", "--limit", "60"]) == 0
    lines = capsys.readouterr().out.splitlines()
    elastic = int(re.search(r"(\d+) elastic", lines[0]).group(1))
    # dual_panda-0017's relaxed optima collide: the elastic clearance NLP ran (dual_panda-0002's, the vehicle before,
    # is not needed since its clearance NLP waits for a higher pair: tests/test_clearance.py)
    assert elastic >= 1
    rows = {}
    for line in lines[2:]:
        name, kind = line[:28].strip(), line[28:38].strip()
        converged, n = line[38:49].split("/")
        fields = line.split()
        rows[(name, kind)] = (int(converged), int(n), float(fields[-1]), int(fields[-5]))
        # the time per iteration in the Hessian and the Jacobian, from casadi's statistics of each solve
        assert all(float(f.removesuffix("ms")) > 0.0 for f in fields[-3:-1]), line
    exact_sets = (solver_options.EXACT_CLEARANCE_HESSIAN, solver_options.EXACT_CLEARANCE_JACOBIAN)
    casadi = solver_options.CASADI_DERIVATIVES
    assert set(rows) == {("planner (mumps, adaptive)", "grasp"), ("planner (mumps, adaptive)", "elastic"),
                         *((name, "elastic") for name in exact_sets), (solver_options.NO_BOUND_STOP, "elastic"),
                         (casadi, "grasp"), (casadi, "elastic"), (solver_options.NO_PAIR_BOUND_STOP, "grasp")}
    for kind in ("grasp", "elastic"):  # casadi's derivatives of the rows reach the chained ones' margins
        assert rows[(casadi, kind)][1] == rows[("planner (mumps, adaptive)", kind)][1]
        assert rows[(casadi, kind)][2] <= 1e-8
    planner = rows[("planner (mumps, adaptive)", "elastic")]
    for name in exact_sets:
        exact = rows[(name, "elastic")]
        assert planner[1] == exact[1] == elastic and planner[0] == exact[0]
        # The pruned derivatives and casadi's of every term reach the same margins; so does IPOPT run to its end.
        assert exact[2] <= 1e-8
    unbounded = rows[(solver_options.NO_BOUND_STOP, "elastic")]
    assert unbounded[1] == planner[1] and unbounded[2] <= 1e-8
    # Without the stop at the pair's bound the relaxations reach the same margins in more iterations, and converge no
    # more often (a capped solve may reach the bound within its cap only with the stop: dual_ur5's 40 problems, 22/21)
    grasp, to_the_end = rows[("planner (mumps, adaptive)", "grasp")], rows[(solver_options.NO_PAIR_BOUND_STOP, "grasp")]
    assert to_the_end[1] == grasp[1] and to_the_end[0] <= grasp[0]
    assert to_the_end[2] <= 1e-8 and to_the_end[3] > grasp[3]
