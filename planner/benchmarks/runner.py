"""The benchmark run: every method side by side, on the same problems, in one process.

For each robot setup: the suite (:mod:`planner.benchmarks.suite`, or the stored subset
in quick mode), its references (:mod:`planner.benchmarks.reference`, cached), then

1. ``planner``: :func:`planner.plan_grasp` with its defaults, timed after the one-time
   build (the planner is built and warmed up on the first problem before timing), and
   ``planner_no_clearance``: the same without its collision-avoidance rows (the cost and
   the effect of collision avoidance, issue 7);
2. ``antipodal``: :func:`planner.baselines.antipodal_grasp`, and ``drake``: Drake's
   ``InverseKinematics`` with SNOPT (:mod:`planner.benchmarks.drake_baseline`, when PyPI
   ``drake`` is installed: the ``bench`` extra), interleaved with 1 so load changes hit
   all alike;
3. ``sampling_<X>x``: :func:`planner.baselines.sampling_grasp` with a time budget of X
   times the planner's median time on this setup's reference-feasible problems (the
   time it takes to find a grasp that exists; its time to give up on the others would
   make the budget a measure of the hopeless problems), for each X of ``budgets``. The
   first budget runs on every problem; the longer ones only on the reference-feasible
   problems (the only ones where success and margin are judged; elsewhere the sampler
   spends its whole budget by construction), which keeps a full run affordable.

Every timed call runs with Python's cyclic garbage collector paused (:func:`collector_paused`, as
:mod:`timeit` times): the collections of this process's large heap run between the calls.

Every success a method claims is re-verified by the independent audit
(:mod:`planner.benchmarks.audit`); one that fails it is a false success. The *reference*
margin of a problem is the best audited margin that any method verified in the run, or
the expensive forced-face search (:mod:`planner.benchmarks.reference`) found: the
planner is judged against every method, so it can fall short and the table shows it. A method's
*collision failures* are the problems where the posture it ended with failed a collision
check of the verification (real meshes: box, the robot against itself, obstacles), and its
*self-collision failures* those of them where an arm hit itself or the robot's fixed body
(the SRDF's pairs). A robot is a built-in setup or a setup file (``--robot FILE``; named
by its stem in the table). Run it as
``palmgrasp bench`` (:mod:`planner.commands.bench`) or ``python -m planner.benchmarks.runner``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import gc
import json
import math
import platform
import statistics
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .audit import Auditor, joint_targets_of
from .progress import Progress
from .reference import Reference, ReferenceParams, planner_sources, references
from .suite import BenchProblem, SuiteParams, generate_suite, load_subset, robot_label

DEFAULT_PROBLEMS = {"baxter": 300}
"""Suite size per robot in full mode (others: ``DEFAULT_OTHER``)."""
DEFAULT_OTHER = 200
QUICK_CUSTOM = 8
"""Problems of a setup file in quick mode (it has no stored subset): the first of its generated suite."""
QUICK_REFERENCE = ReferenceParams(starts=0)
"""Quick mode's cheap reference: the planner's defaults per forced face assignment."""

TARGETS = {"success_rate": 0.99, "margin_ratio_median": 0.99, "margin_ratio_p10": 0.99, "time_median_s": 0.005,
           "time_p90_s": 0.100, "drake_time_ratio": 0.5, "over_budget": 0, "false_successes": 0}
"""Issues 6 and 12's targets for the planner (the 5 ms median is Baxter's; reported for every setup)."""

BUDGET_SLACK = 1.10
"""A plan may overrun its time budget by 10 % (issue 12); more counts in ``over_budget``."""


@dataclass(frozen=True)
class BenchConfig:
    """What to run.

    Attributes:
        robots: Robot setup names or setup file paths.
        problems: Problems per robot (None: the full-mode defaults, or the stored subset
            in quick mode).
        seed: Suite seed.
        budgets: Time budgets of the sampling baseline, as multiples of the planner's
            median time.
        quick: Stored subset and cheap reference unless ``problems``/``reference`` say otherwise.
        reference: Reference effort (None: :class:`ReferenceParams` defaults, or
            :data:`QUICK_REFERENCE` in quick mode).
        out: Output folder (JSON, markdown, PNGs, reference caches).
        figures: Optional extra folder for the two PNGs (the README's).
        progress: Draw progress bars on stderr.
        suite: The suite's distribution.
        allow_stale_references: Use cached references computed with other planner
            sources (the report counts them).
        budget_cap_s: Largest sampling budget per problem [s] (None: no cap); the
            budgets in effect are in the report.
        drake: Run the Drake baseline (if pydrake is installed; the report says whether it ran).
    """

    robots: tuple[str, ...]
    problems: int | None = None
    seed: int = 0
    budgets: tuple[float, ...] = (10.0, 100.0)
    quick: bool = False
    reference: ReferenceParams | None = None
    out: Path = Path("bench-out")
    figures: Path | None = None
    progress: bool = True
    suite: SuiteParams = field(default_factory=SuiteParams)
    allow_stale_references: bool = False
    budget_cap_s: float | None = None
    drake: bool = True

    def reference_params(self) -> ReferenceParams:
        """The reference effort in effect."""
        if self.reference is not None:
            return self.reference
        return QUICK_REFERENCE if self.quick else ReferenceParams()


def problems_for(config: BenchConfig, robot: str) -> list[BenchProblem]:
    """The problems of ``robot`` for ``config``."""
    if config.problems is None and config.quick:
        return load_subset(robot) if robot_label(robot) == robot else generate_suite(robot, QUICK_CUSTOM, config.seed,
                                                                                      config.suite)
    n = config.problems if config.problems is not None else DEFAULT_PROBLEMS.get(robot, DEFAULT_OTHER)
    return generate_suite(robot, n, config.seed, config.suite)


def method_names(budgets: tuple[float, ...], drake: bool = False) -> list[str]:
    """Method labels in report order."""
    return (["planner", "planner_no_clearance", "antipodal"] + (["drake"] if drake else [])
            + [f"sampling_{_label(b)}x" for b in budgets])


def collided(verification) -> bool:
    """Whether a verification report (or None) failed one of its collision checks."""
    return verification is not None and bool(verification.collisions)


def self_collided(verification) -> bool:
    """Whether a verification report (or None) found an arm against itself or the robot's fixed body."""
    return verification is not None and bool(verification.self_collisions)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for one timed call, as :mod:`timeit` times (every method alike).

    The benchmark's process holds Drake's plant, every method's structures and the records (about 150 000
    tracked objects): a collection of its older generations took 17-111 ms in a run of the benchmark, and
    lands in whichever timed call crosses the collector's threshold (in that run dual_panda-0020's plan without
    the clearance rows, 111 of its 126 ms, and dual_ur5-0025's plan, 73 of 130 ms). The collections run
    between the timed calls instead. Reference counting, which frees all but cyclic garbage, is unaffected.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def run_bench(config: BenchConfig) -> dict:
    """Run the benchmark; write ``bench.json``, ``bench.md`` and the PNGs to ``config.out``.

    Returns:
        The report (the content of ``bench.json``).
    """
    from ..baselines import antipodal_grasp, sampling_grasp
    from ..collision import CollisionChecker
    from ..nlp import NLPOptions
    from ..plan import GraspPlanner, PlannerOptions
    from ..robot_model import load_robot
    from .drake_baseline import DrakeBaseline, drake_available

    use_drake = config.drake and drake_available()
    methods = method_names(config.budgets, use_drake)

    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    ref_params = config.reference_params()
    t_start = time.perf_counter()
    records: list[dict] = []
    setups: dict[str, dict] = {}
    with Progress(enabled=config.progress) as bar:
        for robot_source in config.robots:
            robot_name = robot_label(robot_source)
            problems = problems_for(config, robot_source)
            robot = load_robot(robot_source)
            t0 = time.perf_counter()
            planner = GraspPlanner(robot)  # the one-time build
            build_s = time.perf_counter() - t0
            free_planner = GraspPlanner(robot, PlannerOptions(nlp=NLPOptions(clearance=None)))
            collisions = CollisionChecker(robot)
            drake = DrakeBaseline(robot, collisions) if use_drake else None
            refs = references(problems, robot_source, config.seed, config.suite.key(), ref_params, out, bar.update,
                              allow_stale=config.allow_stale_references)
            auditor = Auditor(robot.setup)
            if problems:  # warm-up, untimed
                planner.plan(problems[0].problem)
                free_planner.plan(problems[0].problem)
            rows: dict[str, dict[str, dict]] = {p.id: {} for p in problems}
            for i, p in enumerate(problems):
                with collector_paused():
                    t0 = time.perf_counter()
                    plan = planner.plan(p.problem)
                    elapsed = time.perf_counter() - t0
                rows[p.id]["planner"] = _record(auditor, p, plan.success, plan.margin, plan.faces,
                                                plan.joint_targets, elapsed, plan.palm_mounts,
                                                {"reason": plan.reason,
                                                 "solves": plan.solver.total_solves if plan.solver else 0,
                                                 "collision_failure": collided(plan.verification),
                                                 "self_collision_failure": self_collided(plan.verification),
                                                 "candidates": [c.to_dict() for c in plan.candidates]})
                with collector_paused():
                    t0 = time.perf_counter()
                    free = free_planner.plan(p.problem)
                    elapsed = time.perf_counter() - t0
                rows[p.id]["planner_no_clearance"] = _record(
                    auditor, p, free.success, free.margin, free.faces, free.joint_targets, elapsed, free.palm_mounts,
                    {"reason": free.reason, "collision_failure": collided(free.verification),
                     "self_collision_failure": self_collided(free.verification)})
                with collector_paused():
                    base = antipodal_grasp(robot, p.problem, collisions=collisions)
                rows[p.id]["antipodal"] = _baseline_record(auditor, robot, p, base)
                if drake is not None:
                    index = int(p.id.rsplit("-", 1)[1])
                    with collector_paused():
                        solved = drake.solve(p.problem, seed=index)
                    rows[p.id]["drake"] = _baseline_record(auditor, robot, p, solved)
                bar.update(i + 1, len(problems), f"planner+baselines {robot_name}")
            planner_median = statistics.median(r["planner"]["time_s"] for r in rows.values()) if rows else 0.0
            feasible = [p for p in problems if refs[p.id].feasible]
            budget_base = (statistics.median(rows[p.id]["planner"]["time_s"] for p in feasible) if feasible
                           else planner_median)
            budgets_s = {}
            for k, factor in enumerate(config.budgets):
                name = f"sampling_{_label(factor)}x"
                budgets_s[name] = factor * budget_base
                if config.budget_cap_s is not None:
                    budgets_s[name] = min(budgets_s[name], config.budget_cap_s)
                todo = problems if k == 0 else feasible
                for p in problems:
                    rows[p.id][name] = dict(_SKIPPED)
                for i, p in enumerate(todo):
                    index = int(p.id.rsplit("-", 1)[1])
                    seed = int(np.random.SeedSequence((config.seed, index, k)).generate_state(1)[0])
                    with collector_paused():
                        base = sampling_grasp(robot, p.problem, budget_s=max(budgets_s[name], 1e-4), seed=seed,
                                              collisions=collisions)
                    rows[p.id][name] = _baseline_record(auditor, robot, p, base)
                    bar.update(i + 1, len(todo), f"{name} {robot_name}")
            searched = refs
            refs = {p.id: best_reference(refs[p.id], rows[p.id]) for p in problems}
            for p in problems:
                ref = refs[p.id]
                for method, row in rows[p.id].items():
                    records.append({"problem": p.id, "robot": robot_name, "method": method,
                                    "reference_feasible": ref.feasible, "reference_margin": ref.margin,
                                    "robot_source": robot_source, **row})
            setups[robot_name] = summarize_setup(robot_name, problems, refs, rows, methods, searched,
                                                 planner.options.time_budget_s)
            setups[robot_name].update(build_s=build_s, planner_median_time_s=planner_median,
                                      budget_base_s=budget_base, sampling_budgets_s=budgets_s,
                                      stale_references=sum(r.planner_sources != planner_sources()
                                                           for r in searched.values()))
    report = {
        "config": {"robots": list(config.robots), "problems": config.problems, "seed": config.seed,
                   "budget_cap_s": config.budget_cap_s,
                   "budgets": list(config.budgets), "quick": config.quick, "reference": asdict(ref_params),
                   "drake": use_drake, "drake_requested": config.drake,
                   "suite": asdict(config.suite), "suite_key": config.suite.key()},
        "environment": {"python": platform.python_version(), "machine": platform.machine(),
                        "planner_sources": planner_sources()},
        "targets": TARGETS,
        "methods": methods,
        "setups": setups,
        "problems": [p.to_dict() for r in config.robots for p in problems_for(config, r)],
        "robot_sources": {robot_label(r): r for r in config.robots},
        "records": records,
        "total_time_s": time.perf_counter() - t_start,
    }
    from .report import markdown_table, write_plots

    (out / "bench.json").write_text(json.dumps(_plain(report), indent=1))
    (out / "bench.md").write_text(markdown_table(report))
    write_plots(report, out)
    if config.figures is not None:
        write_plots(report, Path(config.figures))
    return report


_SKIPPED = {"success": False, "audit_passed": None, "false_success": False, "audit_failures": [], "margin": None,
            "claimed_margin": None, "faces": {}, "time_s": None, "skipped": "not run: reference-infeasible problem"}
"""The record of a longer sampling budget on a problem it is not run on."""


def _record(auditor: Auditor, p: BenchProblem, success: bool, margin, faces, joint_targets, time_s: float,
            mounts=None, extra: dict | None = None) -> dict:
    audit = None
    if success:
        audit = auditor.audit(joint_targets, faces, p.problem, margin, mounts)
    return {"success": bool(success), "audit_passed": None if audit is None else audit.passed,
            "false_success": bool(success and not audit.passed),
            "audit_failures": [] if audit is None else list(audit.failures),
            "margin": audit.margin if success and audit.passed else None,
            "claimed_margin": margin, "faces": dict(faces), "time_s": time_s, **(extra or {})}


def _baseline_record(auditor: Auditor, robot, p: BenchProblem, base) -> dict:
    targets = {} if base.theta is None else joint_targets_of(robot, base.theta)
    return _record(auditor, p, base.success, base.margin, base.faces, targets, base.time_s,
                   extra={"attempts": base.attempts, "collision_failure": collided(base.verification),
                          "self_collision_failure": self_collided(base.verification)})


def best_reference(searched: Reference, rows: dict[str, dict]) -> Reference:
    """The reference of one problem: the best audited margin over every method's record and the
    forced-face search ``searched`` (its ``method`` says which found it)."""
    best = searched if searched.feasible else None
    for method, row in rows.items():
        if row.get("margin") is not None and (best is None or row["margin"] > best.margin):
            best = dataclasses.replace(searched, feasible=True, margin=float(row["margin"]), faces=dict(row["faces"]),
                                       method=method)
    return best or searched


def summarize_setup(robot: str, problems: list[BenchProblem], refs: dict[str, Reference],
                    rows: dict[str, dict[str, dict]], methods: list[str],
                    searched: dict[str, Reference] | None = None, budget_s: float | None = None) -> dict:
    """Per-method statistics of one setup (see :mod:`planner.benchmarks.report` for their meaning).

    ``refs`` are the references (the best of every method and the search), ``searched`` the
    forced-face search's alone (``beyond ref`` counts the successes it did not find), and
    ``budget_s`` the planner's time budget (``over_budget``: plans longer than 110 % of it).
    """
    searched = searched or refs
    feasible = [p.id for p in problems if refs[p.id].feasible]
    out = {"n_problems": len(problems), "n_reference_feasible": len(feasible), "methods": {}}
    for m in methods:
        recs = {pid: rows[pid][m] for pid in rows}
        ok = {pid for pid, r in recs.items() if r["success"] and r["audit_passed"]}
        times = [r["time_s"] for r in recs.values() if r["time_s"] is not None]
        ratios = [recs[pid]["margin"] / refs[pid].margin for pid in feasible if pid in ok]
        out["methods"][m] = {
            "successes_on_feasible": len(ok & set(feasible)),
            "success_rate": len(ok & set(feasible)) / len(feasible) if feasible else None,
            "successes": len(ok),
            "false_successes": sum(r["false_success"] for r in recs.values()),
            "collision_failures": sum(bool(r.get("collision_failure")) for r in recs.values()),
            "self_collision_failures": sum(bool(r.get("self_collision_failure")) for r in recs.values()),
            "beyond_reference": len(ok - {p.id for p in problems if searched[p.id].feasible}),
            "best_found": sum(pid in ok and recs[pid]["margin"] >= refs[pid].margin - 1e-6 for pid in feasible),
            "time_median_s": _quantile(times, 0.5),
            "time_p90_s": _quantile(times, 0.9),
            "time_median_feasible_s": _quantile([recs[pid]["time_s"] for pid in feasible], 0.5),
            "margin_ratio_median": _quantile(ratios, 0.5),
            "margin_ratio_p10": _quantile(ratios, 0.1),
            "margin_ratios": ratios,
        }
    planner = out["methods"]["planner"]
    for m in methods[1:]:
        stats = out["methods"][m]
        both = [pid for pid in rows if rows[pid]["planner"]["margin"] is not None and rows[pid][m]["margin"] is not None
                and rows[pid][m]["margin"] > 0]
        stats["planner_time_ratio"] = (planner["time_median_s"] / stats["time_median_s"]
                                       if stats["time_median_s"] else None)
        stats["planner_margin_ratio_median"] = _quantile(
            [rows[pid]["planner"]["margin"] / rows[pid][m]["margin"] for pid in both], 0.5)
    times = [rows[pid]["planner"]["time_s"] for pid in rows]
    out["reference_methods"] = dict(Counter(refs[pid].method for pid in feasible).most_common())
    out["over_budget"] = (None if budget_s is None else
                          sum(t > BUDGET_SLACK * budget_s for t in times))
    out["budget_s"] = budget_s
    out["max_time_s"] = max(times, default=None)
    drake = out["methods"].get("drake")
    out["targets"] = {
        "success_rate": _meets(planner["success_rate"], TARGETS["success_rate"], ">="),
        "more_than_antipodal": planner["successes_on_feasible"] > out["methods"]["antipodal"]["successes_on_feasible"],
        "margin_ratio_median": _meets(planner["margin_ratio_median"], TARGETS["margin_ratio_median"], ">="),
        "margin_ratio_p10": _meets(planner["margin_ratio_p10"], TARGETS["margin_ratio_p10"], ">="),
        "time_median_s": _meets(planner["time_median_s"], TARGETS["time_median_s"], "<="),
        "time_p90_s": _meets(planner["time_p90_s"], TARGETS["time_p90_s"], "<="),
        "drake_time_ratio": None if drake is None else _meets(drake["planner_time_ratio"],
                                                              TARGETS["drake_time_ratio"], "<="),
        "over_budget": None if out["over_budget"] is None else out["over_budget"] == 0,
        "false_successes": all(out["methods"][m]["false_successes"] == 0 for m in methods),
    }
    out["planner_misses"] = [
        {"problem": pid, "reference_margin": refs[pid].margin, "reference_faces": refs[pid].faces,
         "planner_reason": rows[pid]["planner"]["reason"], "planner_time_s": rows[pid]["planner"]["time_s"]}
        for pid in feasible if not (rows[pid]["planner"]["success"] and rows[pid]["planner"]["audit_passed"])]
    out["planner_below_reference"] = [
        {"problem": pid, "ratio": rows[pid]["planner"]["margin"] / refs[pid].margin,
         "planner_faces": rows[pid]["planner"]["faces"], "reference_faces": refs[pid].faces}
        for pid in feasible if rows[pid]["planner"]["margin"] is not None
        and rows[pid]["planner"]["margin"] < 0.99 * refs[pid].margin]
    solves = [rows[pid]["planner"]["solves"] for pid in rows]
    out["planner_solves"] = {"median": _quantile(solves, 0.5), "p90": _quantile(solves, 0.9),
                             "max": max(solves, default=None)}
    return out


def _meets(value, target, op: str) -> bool | None:
    if value is None:
        return None
    return bool(value >= target) if op == ">=" else bool(value <= target)


def _quantile(values, q: float) -> float | None:
    values = [float(v) for v in values]
    return float(np.quantile(values, q)) if values else None


def _label(factor: float) -> str:
    return f"{factor:g}"


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``palmgrasp bench`` (and ``python -m planner.benchmarks.runner``)."""
    parser.add_argument("--robot", action="append", metavar="NAME_OR_FILE",
                        help="robot setup to benchmark: a built-in name or a setup file (repeatable; default: every "
                             "built-in setup)")
    parser.add_argument("--problems", type=int, metavar="N",
                        help="problems per robot (default: 300 for baxter, 200 for the others; "
                             "--quick: the stored subset problems/bench/)")
    parser.add_argument("--budget", metavar="X[,Y]",
                        help="sampling baseline budgets as multiples of the planner's median time "
                             "(default 10,100; --quick: 10)")
    parser.add_argument("--budget-cap", type=float, metavar="SECONDS",
                        help="largest sampling budget per problem [s] (default: no cap; --quick: 1)")
    parser.add_argument("--quick", action="store_true",
                        help="day-to-day mode: the stored subset, a cheap reference, one budget capped at 1 s "
                             "(about a minute)")
    parser.add_argument("--reference-starts", type=int, metavar="K",
                        help="random starting postures per face assignment of the reference "
                             f"(default {ReferenceParams().starts}; --quick: 0)")
    parser.add_argument("--out", default="bench-out", metavar="DIR",
                        help="output folder: bench.json, bench.md, PNGs, reference caches (default bench-out)")
    parser.add_argument("--figures", metavar="DIR", help="also write the two PNGs into DIR (e.g. examples/images)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="suite seed (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")
    parser.add_argument("--no-drake", action="store_true",
                        help="leave out the Drake InverseKinematics baseline (it runs when PyPI drake is installed)")
    parser.add_argument("--allow-stale-references", action="store_true",
                        help="reuse cached references computed with other planner sources (counted in the report)")


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """A :class:`BenchConfig` from parsed options.

    Raises:
        InputError: An unknown robot, a negative problem count, a bad budget list or a
            negative number of reference starts.
    """
    from ..exceptions import InputError, RobotError
    from ..robot_setup import available_robots, resolve_setup_file

    robots = []
    for name in args.robot or available_robots():
        try:
            file = resolve_setup_file(name)
        except RobotError as e:
            raise InputError("robot", str(e)) from e
        robots.append(name if name in available_robots() else str(file))
    robots = tuple(robots)
    if args.problems is not None and args.problems < 1:
        raise InputError("problems", f"must be an integer >= 1, got {args.problems}")
    if args.budget is None:
        budgets = (10.0,) if args.quick else (10.0, 100.0)
    else:
        try:
            budgets = tuple(float(v) for v in args.budget.split(","))
        except ValueError:
            budgets = ()
        if not budgets or not all(math.isfinite(b) and b > 0 for b in budgets):
            raise InputError("budget", f"expected positive multiples separated by commas (e.g. 10,100), "
                                       f"got {args.budget!r}")
    if args.budget_cap is not None and not (math.isfinite(args.budget_cap) and args.budget_cap > 0):
        raise InputError("budget-cap", f"must be a positive number of seconds, got {args.budget_cap}")
    reference = None
    if args.reference_starts is not None:
        if args.reference_starts < 0:
            raise InputError("reference-starts", f"must be >= 0, got {args.reference_starts}")
        reference = ReferenceParams(starts=args.reference_starts)
    return BenchConfig(robots=robots, problems=args.problems, seed=args.seed, budgets=budgets, quick=args.quick,
                       reference=reference, out=Path(args.out),
                       figures=None if args.figures is None else Path(args.figures),
                       progress=not args.no_progress, allow_stale_references=args.allow_stale_references,
                       drake=not args.no_drake,
                       budget_cap_s=args.budget_cap if args.budget_cap is not None else (1.0 if args.quick else None))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark from the command line; prints the table."""
    from .report import text_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    config = config_from_args(parser.parse_args(argv))
    report = run_bench(config)
    print(text_table(report))
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
