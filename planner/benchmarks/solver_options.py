"""IPOPT options measured on the solves the planner really runs (issue 12: measure before choosing).

Run: ``python -m planner.benchmarks.solver_options --robot baxter --problems 40``.

The planner's NLP solves on the first ``--problems`` of the benchmark suite are recorded
(problem, faces, starting posture, with or without the clearance rows); each option set
then solves every recorded instance again, in the same process, and the table shows how
many converge, the median and p90 time, the IPOPT iterations and the time per iteration.
Option sets: the planner's (MUMPS, ``mu_strategy=adaptive``), ``monotone``, a looser
``tol``, a limited-memory Hessian, and SPRAL; ``--fatrop`` adds casadi's fatrop plugin
(general NLP, no stage structure) for the NLP without the clearance rows.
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
}
"""Name -> IPOPT options on top of the planner's (``linear_solver`` selects :class:`NLPOptions`'s)."""


@dataclass(frozen=True)
class Instance:
    """One NLP solve the planner ran: its problem, faces, start and NLP kind."""

    problem: object
    faces: tuple
    theta0: np.ndarray
    clearance: bool


def record(robot: str, problems: int, limit: int) -> list[Instance]:
    """The planner's solves on the first ``problems`` of ``robot``'s suite (at most ``limit``)."""
    from .. import nlp as nlp_module
    from ..plan import GraspPlanner
    from .suite import generate_suite

    out: list[Instance] = []
    original = nlp_module.GraspNLP.solve

    def spy(self, problem, faces, theta0, **kwargs):
        if len(out) < limit:
            out.append(Instance(problem, faces, np.array(theta0, dtype=float), bool(self.clearance_names)))
        return original(self, problem, faces, theta0, **kwargs)

    nlp_module.GraspNLP.solve = spy
    try:
        planner = GraspPlanner(robot)
        for p in generate_suite(robot, problems, 0):
            planner.plan(p.problem)
    finally:
        nlp_module.GraspNLP.solve = original
    return out


def measure(robot: str, instances: list[Instance], fatrop: bool = False) -> list[tuple[str, bool, dict]]:
    """Solve every instance with each option set; rows ``(name, clearance, stats)``."""
    from ..nlp import GraspNLP, NLPOptions
    from ..robot_model import load_robot

    model = load_robot(robot)
    rows = []
    for clearance in (False, True):
        todo = [i for i in instances if i.clearance == clearance]
        if not todo:
            continue
        sets = dict(OPTION_SETS)
        if fatrop and not clearance:
            sets["fatrop (casadi plugin)"] = None
        for name, ipopt in sets.items():
            base = NLPOptions() if clearance else NLPOptions(clearance=None)
            if ipopt is None:
                solve = _fatrop(model, base)
            else:
                solver = dict(ipopt)
                linear = solver.pop("linear_solver", base.linear_solver)
                nlps: dict[tuple, GraspNLP] = {}

                def solve(inst, solver=solver, linear=linear, nlps=nlps, base=base):
                    layout = (inst.problem.obstacles.table_height_m is not None, len(inst.problem.obstacles.boxes))
                    if layout not in nlps:
                        options = NLPOptions(linear_solver=linear, ipopt=solver,
                                             clearance=base.clearance)
                        nlps[layout] = GraspNLP(model, options, table=layout[0], n_obstacles=layout[1])
                    s = nlps[layout].solve(inst.problem, inst.faces, inst.theta0)
                    return s.converged, s.iterations, s.time_s
            results = [solve(i) for i in todo]
            times = [r[2] for r in results]
            iters = sum(r[1] for r in results)
            rows.append((name, clearance, {"n": len(todo), "converged": sum(r[0] for r in results),
                                           "median_s": statistics.median(times),
                                           "p90_s": float(np.quantile(times, 0.9)),
                                           "iterations": iters, "per_iteration_s": sum(times) / max(iters, 1)}))
    return rows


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
        s = nlp.solve(inst.problem, inst.faces, inst.theta0)
        verdict = s.max_violation < 1e-6 and s.status in ("0", "Solve_Succeeded")
        return verdict, s.iterations, time.perf_counter() - t0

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
    print(f"{args.robot}: {len(instances)} recorded solves ({sum(i.clearance for i in instances)} with the "
          "clearance rows)")
    print(f"{'options':28s} {'rows':>9s} {'converged':>10s} {'median':>9s} {'p90':>9s} {'iters':>6s} {'per iter':>9s}")
    for name, clearance, s in measure(args.robot, instances, args.fatrop):
        print(f"{name:28s} {'clearance' if clearance else 'grasp':>9s} {s['converged']:>4d}/{s['n']:<5d} "
              f"{1e3 * s['median_s']:7.2f}ms {1e3 * s['p90_s']:7.1f}ms {s['iterations']:6d} "
              f"{1e3 * s['per_iteration_s']:7.3f}ms")
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
