"""The pruned clearance Hessian (or Jacobian) against casadi's full one, on whole plans of moved boxes.

Run: ``python -m planner.benchmarks.clearance_hessian --moves 100 --seed 31``.

For each built-in problem whose plan needs the clearance NLP (``--problems``: default
``baxter_elbow_obstacle`` and ``dual_ur5_crossed``), its box is moved ``--moves`` times by up to 2 cm
and 3 degrees (:func:`planner.benchmarks.planning.moved_boxes`, seed ``--seed``) and each moved
problem is planned cold twice in one process, interleaved: with the default options (the pruned
Hessian and Jacobian, :mod:`planner.clearance_hessian`) and with ``ClearanceOptions(pruned_hessian=False)``
(``--exact jacobian``: ``pruned_jacobian=False``; ``--exact both``: both False).
``--suite ROBOT ...`` plans the first ``--suite-problems`` of those robots' benchmark suites
(seed ``--suite-seed``) instead. Printed per problem (or suite): the verified plans of each, on how
many moves the pruned one found a larger (or only it a) verified margin and on how many a smaller one
(by more than 1e-6 m), and the total and median plan time of each. The pruned and the full derivatives
agree to rounding (``tests/test_clearance_hessian.py``); the last bits still send IPOPT down other
paths in ill-conditioned clearance solves, which is what the better/worse counts show.

Both sides plan without the branch search (``PlannerOptions(branch_starts=0)``, :mod:`planner.branches`):
it now finds aligned postures clear of the box on most of these problems before any clearance solve,
which would leave the two derivatives nothing to compare.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Iterable

from ..clearance import ClearanceOptions
from ..nlp import NLPOptions
from ..plan import GraspPlanner, PlannerOptions
from ..problem import GraspProblem, load_problem
from .planning import moved_boxes
from .suite import generate_suite

DEFAULT_PROBLEMS = ("baxter_elbow_obstacle", "dual_ur5_crossed")
"""The built-in problems whose plans need the clearance NLP without the branch search
(``baxter_on_table``'s moved boxes pass through its table: no candidate)."""


EXACT = {"hessian": ("pruned_hessian",), "jacobian": ("pruned_jacobian",),
         "both": ("pruned_hessian", "pruned_jacobian")}
"""``--exact`` choice -> the :class:`~planner.clearance.ClearanceOptions` fields the full side turns off."""


def compare(name: str, moves: int, seed: int, exact: str = "hessian") -> dict:
    """Cold plans of ``name``'s moved boxes with the pruned and the full derivatives ``exact`` (module
    docstring)."""
    problem = load_problem(name)
    return compare_problems(problem.robot, moved_boxes(problem, moves, seed=seed), exact)


def compare_problems(robot: str, problems: Iterable[GraspProblem], exact: str = "hessian") -> dict:
    """Cold plans of ``problems`` (of ``robot``) with the pruned and the full derivatives ``exact``,
    interleaved: verified counts, better and worse margins of the pruned side, total and median times."""
    planners = {pruned: GraspPlanner(robot, PlannerOptions(branch_starts=0, nlp=NLPOptions(  # (module docstring)
        clearance=ClearanceOptions(**{field: pruned for field in EXACT[exact]})))) for pruned in (True, False)}
    verified = {True: 0, False: 0}
    times: dict[bool, list[float]] = {True: [], False: []}
    better = worse = count = 0
    for problem in problems:
        count += 1
        margins = {}
        for pruned, planner in planners.items():
            t0 = time.perf_counter()
            plan = planner.plan(problem)
            times[pruned].append(time.perf_counter() - t0)
            verified[pruned] += plan.success
            margins[pruned] = plan.margin if plan.success else None
        a, b = margins[True], margins[False]
        better += a is not None and (b is None or a > b + 1e-6)
        worse += b is not None and (a is None or a < b - 1e-6)
    return {"moves": count, "verified_pruned": verified[True], "verified_full": verified[False], "better": better,
            "worse": worse, "total_pruned_s": sum(times[True]), "total_full_s": sum(times[False]),
            "median_pruned_s": statistics.median(times[True]), "median_full_s": statistics.median(times[False])}


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print one line per problem."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", nargs="+", default=list(DEFAULT_PROBLEMS), help="built-in problem names")
    parser.add_argument("--moves", type=int, default=30, help="moved boxes per problem (default 30)")
    parser.add_argument("--seed", type=int, default=31, help="seed of the moves (default 31)")
    parser.add_argument("--exact", choices=sorted(EXACT), default="hessian",
                        help="what the full side takes from casadi: the Hessian (default), the Jacobian, or both")
    parser.add_argument("--suite", nargs="+", metavar="ROBOT", default=[],
                        help="benchmark suites to plan instead of the moved boxes (their first --suite-problems)")
    parser.add_argument("--suite-problems", type=int, default=100, help="problems per suite (default 100)")
    parser.add_argument("--suite-seed", type=int, default=0, help="the suites' seed (default 0)")
    args = parser.parse_args(argv)
    print(f"{'problem':24s} {'verified pruned':>15s} {'full':>6s} {'better':>7s} {'worse':>6s} "
          f"{'time pruned':>12s} {'full':>9s} {'median pruned':>14s} {'full':>9s}")
    runs = [(f"{robot}-suite-s{args.suite_seed}", lambda robot=robot: compare_problems(
        robot, (c.problem for c in generate_suite(robot, args.suite_problems, args.suite_seed)), args.exact))
        for robot in args.suite]
    if not args.suite:
        runs = [(name, lambda name=name: compare(name, args.moves, args.seed, args.exact)) for name in args.problems]
    for name, run in runs:
        r = run()
        print(f"{name:24s} {r['verified_pruned']:>9d}/{r['moves']:<5d} {r['verified_full']:>6d} {r['better']:>7d} "
              f"{r['worse']:>6d} {r['total_pruned_s']:>11.1f}s {r['total_full_s']:>8.1f}s "
              f"{1e3 * r['median_pruned_s']:>12.0f}ms {1e3 * r['median_full_s']:>7.0f}ms")
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
