"""IPOPT options measured on the solves the planner really runs (issue 12: measure before choosing).

Run: ``python -m planner.benchmarks.solver_options --robot baxter --problems 40``.

The planner's NLP solves on the first ``--problems`` of the benchmark suite are recorded
(problem, faces, starting posture, iteration cap and margin bound; without the clearance rows,
with them hard, or elastic); each option set then solves every recorded instance again, in the
same process, and the table shows how many converge, the median and p90 time, the IPOPT
iterations, the time per iteration and, of it, in the Lagrangian's Hessian and the rows' Jacobian
(casadi's statistics, :attr:`planner.nlp.NLPSolution.function_times_s`), and the largest margin
difference from the planner's own options where both converged. Option sets: the planner's
(MUMPS without its permuting and scaling, ``mu_strategy=adaptive``), ``monotone``, a looser ``tol``, a
limited-memory Hessian, SPRAL, and MUMPS with IPOPT's default permuting and scaling
(:data:`planner.nlp.MUMPS_UNSCALED`); for the solves with the clearance rows also casadi's Hessian of
every clearance term in place of the pruned one (``ClearanceOptions(pruned_hessian=False)``,
:mod:`planner.clearance_hessian`), the same for the Jacobian (``pruned_jacobian=False``) and the solves
without their margin bound (IPOPT to its own end, no ``Relaxation_Bound_Reached``); for the solves
without the rows the same without the stop at the pair's bound (``NLPOptions(pair_bound_stop=False)``, no
``Pair_Bound_Reached``); and for every kind casadi's AD of the contact and closure rows in place of their
derivatives through the chain (:mod:`planner.grasp_rows`); ``--fatrop`` adds casadi's fatrop plugin
(general NLP, no stage structure) for the NLP without the rows.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass

import numpy as np

OPTION_SETS = {
    "planner (mumps, adaptive)": {},
    "mu_strategy monotone": {"mu_strategy": "monotone"},
    "tol 1e-6": {"tol": 1e-6},
    "limited-memory Hessian": {"hessian_approximation": "limited-memory"},
    "spral": {"linear_solver": "spral"},
    "MUMPS scaled (IPOPT's)": {"mumps_permuting_scaling": 7, "mumps_scaling": 77},
}
"""Name -> IPOPT options on top of the planner's (``linear_solver`` selects :class:`NLPOptions`'s)."""

EXACT_CLEARANCE_HESSIAN = "exact clearance Hessian"
"""The option set (solves with the clearance rows only) with casadi's Hessian of every clearance term."""

EXACT_CLEARANCE_JACOBIAN = "exact clearance Jacobian"
"""The option set (solves with the clearance rows only) with casadi's Jacobian of every clearance term."""

CASADI_DERIVATIVES = "casadi's row derivatives"
"""The option set with casadi's AD of the contact and closure rows in place of their derivatives through the kinematic
chain (``NLPOptions(chain_derivatives=False)``, :mod:`planner.grasp_rows`)."""

NO_BOUND_STOP = "no bound stop"
"""The option set (solves with the clearance rows only) that leaves out the margin bound: IPOPT runs to its own end
(:data:`planner.nlp.BOUND_STATUS`)."""

NO_PAIR_BOUND_STOP = "no pair-bound stop"
"""The option set (solves without the clearance rows only) without the stop at the pair's bound: IPOPT runs to its
own end (``NLPOptions(pair_bound_stop=False)``, :data:`planner.nlp.PAIR_BOUND_STATUS`)."""

KINDS = ("grasp", "clearance", "elastic")
"""The recorded solves: without the clearance rows, with them (hard), in elastic form."""


@dataclass(frozen=True)
class Instance:
    """One NLP solve the planner ran: its problem, faces, start, NLP kind (:data:`KINDS`), iteration
    cap and margin bound (the deadline is left out: a re-solve must not depend on the machine)."""

    problem: object
    faces: tuple
    theta0: np.ndarray
    kind: str
    max_iter: int | None = None
    margin_bound: float | None = None


def record(robot: str, problems: int, limit: int) -> list[Instance]:
    """The planner's solves on the first ``problems`` of ``robot``'s suite (at most ``limit``)."""
    from .. import nlp as nlp_module
    from ..plan import GraspPlanner
    from .suite import generate_suite

    out: list[Instance] = []
    originals = {name: getattr(nlp_module.GraspNLP, name) for name in ("solve", "solve_elastic")}

    def spy(name):
        def solve(self, problem, faces, theta0, **kwargs):
            if len(out) < limit:
                kind = "elastic" if name == "solve_elastic" else "clearance" if self.clearance_names else "grasp"
                out.append(Instance(problem, faces, np.array(theta0, dtype=float), kind, kwargs.get("max_iter"),
                                    kwargs.get("margin_bound")))
            return originals[name](self, problem, faces, theta0, **kwargs)
        return solve

    for name in originals:
        setattr(nlp_module.GraspNLP, name, spy(name))
    try:
        planner = GraspPlanner(robot)
        for p in generate_suite(robot, problems, 0):
            planner.plan(p.problem)
    finally:
        for name, original in originals.items():
            setattr(nlp_module.GraspNLP, name, original)
    return out


def measure(robot: str, instances: list[Instance], fatrop: bool = False) -> list[tuple[str, str, dict]]:
    """Solve every instance with each option set; rows ``(name, kind, stats)``."""
    from ..clearance import ClearanceOptions
    from ..nlp import GraspNLP, NLPOptions
    from ..robot_model import load_robot

    model = load_robot(robot)
    rows = []
    for kind in KINDS:
        todo = [i for i in instances if i.kind == kind]
        if not todo:
            continue
        sets: dict[str, dict | None] = dict(OPTION_SETS)
        sets[CASADI_DERIVATIVES] = {}
        if kind != "grasp":
            sets[EXACT_CLEARANCE_HESSIAN] = {}
            sets[EXACT_CLEARANCE_JACOBIAN] = {}
            sets[NO_BOUND_STOP] = {}
        else:
            sets[NO_PAIR_BOUND_STOP] = {}
        if fatrop and kind == "grasp":
            sets["fatrop (casadi plugin)"] = None
        solvers = {}
        for name, ipopt in sets.items():
            clearance = None if kind == "grasp" else ClearanceOptions(pruned_hessian=name != EXACT_CLEARANCE_HESSIAN,
                                                                      pruned_jacobian=name != EXACT_CLEARANCE_JACOBIAN)
            base = NLPOptions(clearance=clearance)
            if ipopt is None:
                solvers[name] = _fatrop(model, base)
                continue
            solver = dict(ipopt)
            linear = solver.pop("linear_solver", base.linear_solver)
            nlps: dict[tuple, GraspNLP] = {}

            def solve(inst, solver=solver, linear=linear, nlps=nlps, base=base, bound=name != NO_BOUND_STOP,
                      chain=name != CASADI_DERIVATIVES, pair=name != NO_PAIR_BOUND_STOP):
                layout = _layout(inst)
                if layout not in nlps:
                    options = NLPOptions(linear_solver=linear, ipopt=solver, clearance=base.clearance,
                                         chain_derivatives=chain, pair_bound_stop=pair)
                    nlps[layout] = GraspNLP(model, options, table=layout[0], n_obstacles=layout[1])
                nlp = nlps[layout]
                run = nlp.solve_elastic if inst.kind == "elastic" else nlp.solve
                s = run(inst.problem, inst.faces, inst.theta0, max_iter=inst.max_iter,
                        margin_bound=inst.margin_bound if bound else None)
                return s.converged, s.iterations, s.time_s, s.margin_lower_bound, s.function_times_s

            for first in {_layout(i): i for i in todo}.values():
                solve(first)  # build every NLP before the timed solves
            solvers[name] = solve
        results: dict[str, list] = {name: [] for name in solvers}
        for inst in todo:  # interleaved: a change of the machine's load hits every option set alike
            for name, solve in solvers.items():
                results[name].append(solve(inst))
        reference = results[next(iter(results))]  # the planner's option set
        for name, res in results.items():
            times = [r[2] for r in res]
            iters = sum(r[1] for r in res)
            both = [abs(r[3] - q[3]) for r, q in zip(res, reference, strict=True) if r[0] and q[0]]
            parts = {f"{part}_per_iteration_s": sum(r[4].get(part, 0.0) for r in res) / max(iters, 1)
                     for part in ("hess_lag", "jac_g")}
            rows.append((name, kind, {"n": len(todo), "converged": sum(r[0] for r in res),
                                      "median_s": statistics.median(times),
                                      "p90_s": float(np.quantile(times, 0.9)),
                                      "iterations": iters, "per_iteration_s": sum(times) / max(iters, 1),
                                      **parts, "max_margin_diff_m": max(both, default=0.0)}))
    return rows


def _layout(inst: Instance) -> tuple[bool, int]:
    """The NLP structure the planner solved an instance with (:func:`planner.nlp.obstacle_layout`)."""
    from ..nlp import obstacle_layout

    return obstacle_layout(inst.problem.obstacles)


def _fatrop(model, base):
    """A solve function through casadi's fatrop plugin on the same NLP (no clearance rows)."""
    import casadi as ca

    from .. import nlp as nlp_module

    original = ca.nlpsol

    def fatrop_nlpsol(name, plugin, problem, options):
        return original(name, "fatrop", problem, {"print_time": False, "error_on_fail": False,
                                                  "structure_detection": "none", "fatrop": {"print_level": 0}})

    nlp_module.ca.nlpsol = fatrop_nlpsol
    try:
        nlp = nlp_module.GraspNLP(model, base)
    finally:
        nlp_module.ca.nlpsol = original

    def solve(inst):
        t0 = time.perf_counter()
        s = nlp.solve(inst.problem, inst.faces, inst.theta0, max_iter=inst.max_iter)
        verdict = s.max_violation < 1e-6 and s.status in ("0", "Solve_Succeeded")
        return verdict, s.iterations, time.perf_counter() - t0, s.margin_lower_bound, s.function_times_s

    return solve


def main(argv: list[str] | None = None) -> int:
    """Record the planner's solves, re-solve them with each option set and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="baxter")
    parser.add_argument("--problems", type=int, default=40, help="suite problems to record solves on (default 40)")
    parser.add_argument("--limit", type=int, default=120, help="most recorded solves (default 120)")
    parser.add_argument("--fatrop", action="store_true", help="also casadi's fatrop plugin (no clearance rows)")
    args = parser.parse_args(argv)
    instances = record(args.robot, args.problems, args.limit)
    counts = ", ".join(f"{sum(i.kind == kind for i in instances)} {kind}" for kind in KINDS)
    print(f"{args.robot}: {len(instances)} recorded solves ({counts})")
    print(f"{'options':28s} {'rows':>9s} {'converged':>10s} {'median':>9s} {'p90':>9s} {'iters':>6s} {'per iter':>9s} "
          f"{'Hessian':>9s} {'Jacobian':>9s} {'max |ds| [m]':>12s}")
    for name, kind, s in measure(args.robot, instances, args.fatrop):
        print(f"{name:28s} {kind:>9s} {s['converged']:>4d}/{s['n']:<5d} "
              f"{1e3 * s['median_s']:7.2f}ms {1e3 * s['p90_s']:7.1f}ms {s['iterations']:6d} "
              f"{1e3 * s['per_iteration_s']:7.3f}ms {1e3 * s['hess_lag_per_iteration_s']:7.3f}ms "
              f"{1e3 * s['jac_g_per_iteration_s']:7.3f}ms {s['max_margin_diff_m']:12.1e}")
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
