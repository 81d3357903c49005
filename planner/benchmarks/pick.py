"""Pick benchmark: the full pick on the benchmark suite's problems where the grasp verifies.

Run: ``python -m planner.benchmarks.pick`` (``--robots baxter,dual_ur5,dual_panda``,
``--problems N`` per robot, ``--seed S``, ``--engines auto,straight,trajopt``, ``--json FILE``).

For each robot: the suite's first ``N`` problems (:func:`planner.benchmarks.suite.generate_suite`,
the problems ``palmgrasp bench`` draws), the grasp planned by :class:`planner.GraspPlanner`;
on every problem whose grasp verifies, the pick from the robot's home posture with the
default parameters (standoff 8 cm, squeeze 5 mm, lift 10 cm, hold), timed after the
one-time build (the planner is built and warmed up on the first problem). Reported per
robot: the picks that verify (and which stage failed otherwise), the median and p90 of the
pick's planning time (the grasp included) next to the grasp's own in the same process,
the time by part (grasp, straight stages, reach, timing, verification), and how the reach
was made (the straight segment, or the engine's path). Each failed pick is then asked whether
any pick could exist (:func:`lift_exists`): every pick ends holding the box ``lift_m`` higher,
in a grasp of the lifted box; when neither the reference search (the grasp planner with every
face assignment forced and random starts) nor the Drake baseline (its own kinematics and solver)
verifies a grasp of it, no lifted grasp was found (strong evidence that no pick can lift that
box, not a proof: both searches are local, from finitely many starts), and the rate is also
reported over the verified grasps whose lifted box a search grasps.

With several ``--engines``, each problem whose straight reach collides is also solved by
each engine (the same straight stages, the same verification), for the evidence behind the
default engine: success and median reach-planning time per engine.

Timings depend on the machine's load: they are medians of one run, with the grasp's time
from the same run as the baseline.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .drake_baseline import drake_available
from .suite import BenchProblem, generate_suite

ROBOTS = ("baxter", "dual_ur5", "dual_panda")
TARGET_SUCCESS = 0.95
TARGET_MEDIAN_S = 0.300


@dataclass
class RobotResult:
    """The benchmark's numbers for one robot."""

    robot: str
    problems: int = 0
    grasps: int = 0
    picks: int = 0
    failed: Counter = field(default_factory=Counter)
    pick_s: list[float] = field(default_factory=list)
    grasp_s: list[float] = field(default_factory=list)
    parts_s: dict[str, list[float]] = field(default_factory=dict)
    reach: Counter = field(default_factory=Counter)
    placed: int = 0
    reduced_standoff: int = 0
    engines: dict[str, list[tuple[bool, float]]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    unliftable: list[str] = field(default_factory=list)
    """Failed picks whose box, lifted, neither search grasps (:func:`lift_exists`): no lifted grasp found."""
    drake_ran: bool = False
    """The Drake baseline was one of the lift searches (pydrake installed)."""

    @property
    def liftable(self) -> int:
        """Verified grasps whose box some method also grasps lifted."""
        return self.grasps - len(self.unliftable)

    def to_dict(self) -> dict:
        def q(values, p):
            return float(np.quantile(values, p)) if values else None

        return {"robot": self.robot, "problems": self.problems, "grasps_verified": self.grasps,
                "picks_verified": self.picks, "success_rate": self.picks / self.grasps if self.grasps else None,
                "unliftable": self.unliftable, "lift_search_drake": self.drake_ran,
                "success_rate_liftable": self.picks / self.liftable if self.liftable else None,
                "failed_stages": dict(self.failed), "pick_time_median_s": q(self.pick_s, 0.5),
                "pick_time_p90_s": q(self.pick_s, 0.9), "grasp_time_median_s": q(self.grasp_s, 0.5),
                "parts_median_s": {k: q(v, 0.5) for k, v in self.parts_s.items()},
                "reach": dict(self.reach), "placed": self.placed, "reduced_standoff": self.reduced_standoff,
                "engines": {e: {"solved": sum(ok for ok, _ in r), "tried": len(r),
                                "median_s": q([t for _, t in r], 0.5)} for e, r in self.engines.items()},
                "failures": self.failures}


def lift_exists(bench: BenchProblem, planner, lift_m: float, drake=None) -> str:
    """Which method verifies a grasp of ``bench``'s box raised by ``lift_m`` ("" if none): every pick
    that lifts the box ends in such a grasp, so when neither search finds one the lift is most likely
    out of reach (evidence, not a proof: both searches are local). The methods, both outside
    the pick planner: the reference search (:func:`planner.benchmarks.reference.reference`: the grasp
    planner with every face assignment forced, :data:`LIFT_REFERENCE_STARTS` random starts each) and,
    when pydrake is installed, the Drake baseline with :data:`LIFT_DRAKE_SEEDS` random seeds (its own
    kinematics and SNOPT)."""
    from ..box import Box
    from .reference import ReferenceParams, reference

    pose = bench.problem.box.pose.copy()
    pose[2, 3] += lift_m
    lifted = dataclasses.replace(bench, problem=dataclasses.replace(bench.problem, box=Box(bench.problem.box.size,
                                                                                            pose)))
    if reference(lifted, planner, 0, ReferenceParams(starts=LIFT_REFERENCE_STARTS)).feasible:
        return "reference"
    if drake is not None and drake.solve(lifted.problem).success:
        return "drake"
    return ""


LIFT_REFERENCE_STARTS = 6
"""Random starts per face assignment of the lifted box's reference search."""
LIFT_DRAKE_SEEDS = 10
"""Random seeds of the Drake baseline on the lifted box."""


def run(robot: str, n: int, seed: int, engines: tuple[str, ...], progress: bool = True) -> RobotResult:
    """The benchmark on ``robot``'s first ``n`` suite problems."""
    from ..pick import PickOptions, PickPlanner, ReachOptions, Stage, pick_planner
    from ..plan import GraspPlanner

    result = RobotResult(robot)
    planner = GraspPlanner(robot)
    benches = generate_suite(robot, n, seed)
    drake = None
    if drake_available():
        from .drake_baseline import DrakeBaseline

        drake = DrakeBaseline(planner.robot, planner.collisions, seeds=LIFT_DRAKE_SEEDS)
    result.drake_ran = drake is not None
    picker = pick_planner(planner)
    others = {e: PickPlanner(planner, PickOptions(reach=ReachOptions(engine=e))) for e in engines if e != "auto"}
    warm = True
    for k, bench in enumerate(benches):
        problem = bench.problem
        result.problems += 1
        t0 = time.perf_counter()
        grasp = planner.plan(problem)
        grasp_s = time.perf_counter() - t0
        if not grasp.success:
            continue
        if warm:  # the one-time build (pick planner, toppra's import, OMPL's) out of the timing
            picker.plan(problem, grasp=grasp)
            warm = False
        result.grasps += 1
        t0 = time.perf_counter()
        plan = picker.plan(problem)
        pick_s = time.perf_counter() - t0
        result.grasp_s.append(grasp_s)
        result.pick_s.append(pick_s)
        for part, value in plan.timings_s.items():
            result.parts_s.setdefault(part, []).append(value)
        if plan.success:
            result.picks += 1
            result.reach[plan.stage(Stage.REACH).info.get("engine", "?")] += 1
            approach = plan.stage(Stage.APPROACH).info
            result.placed += "shift_m" in approach
            result.reduced_standoff += approach.get("standoff_m", 0.08) < plan.parameters.standoff_m - 1e-9
        else:
            result.failed[str(plan.failed_stage or plan.status)] += 1
            result.failures.append(f"{problem.name}: {plan.reason[:300]}")
            if not lift_exists(bench, planner, plan.parameters.lift_m, drake):
                result.unliftable.append(problem.name)
        reach = plan.stage(Stage.REACH) if any(s.stage is Stage.REACH for s in plan.stages) else None
        if others and reach is not None and reach.info.get("engine") != "straight":
            for engine, other in others.items():
                t0 = time.perf_counter()
                alt = other.plan(problem, grasp=plan.grasp)
                ok = alt.success
                reach_s = alt.timings_s.get("reach", time.perf_counter() - t0)
                result.engines.setdefault(engine, []).append((ok, reach_s))
            result.engines.setdefault("auto", []).append((plan.success, plan.timings_s.get("reach", 0.0)))
        if progress:
            print(f"\r{robot}: {k + 1}/{len(benches)} problems, {result.picks}/{result.grasps} picks verified",
                  end="", flush=True)
    if progress:
        print()
    return result


def table(results: list[RobotResult]) -> str:
    """A markdown table of the results."""
    lines = ["| robot | grasps verified | picks verified | rate | no lifted grasp found | rate where one is | "
             "pick median [ms] | p90 [ms] | grasp median [ms] | failed stages | reach (straight / planned) | "
             "grasp placed anew | standoff reduced |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        d = r.to_dict()
        rate, liftable = (f"{100 * d[k]:.1f} %" if d[k] is not None else "-"
                          for k in ("success_rate", "success_rate_liftable"))
        ms = [f"{1000 * d[k]:.0f}" if d[k] is not None else "-"
              for k in ("pick_time_median_s", "pick_time_p90_s", "grasp_time_median_s")]
        failed = ", ".join(f"{k} {v}" for k, v in d["failed_stages"].items()) or "none"
        reach = f"{r.reach.get('straight', 0)} / {sum(r.reach.values()) - r.reach.get('straight', 0)}"
        lines.append(f"| {r.robot} | {r.grasps}/{r.problems} | {r.picks} | {rate} | {len(r.unliftable)} | "
                     f"{liftable} | {ms[0]} | {ms[1]} | {ms[2]} | "
                     f"{failed} | {reach} | {r.placed} | {r.reduced_standoff} |")
    parts = ["", "Median time by part [ms]: " + "; ".join(
        f"{r.robot}: " + ", ".join(f"{k} {1000 * statistics.median(v):.1f}" for k, v in r.parts_s.items() if v)
        for r in results)]
    engines = [f"{r.robot}: " + ", ".join(f"{e} {sum(ok for ok, _ in v)}/{len(v)} (median reach "
                                          f"{1000 * statistics.median([t for _, t in v]):.0f} ms)"
                                          for e, v in r.engines.items()) for r in results if r.engines]
    if engines:
        parts.append("Reach engines where the straight segment collides: " + "; ".join(engines))
    return "\n".join(lines + parts)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; prints the table (and writes the JSON report with ``--json``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated robot setups")
    parser.add_argument("--problems", type=int, default=100, help="suite problems per robot (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="suite seed (default 0, the bench's)")
    parser.add_argument("--engines", default="auto", help="reach engines to compare: auto,straight,ompl,trajopt")
    parser.add_argument("--json", metavar="FILE", help="write the report as JSON")
    args = parser.parse_args(argv)
    engines = tuple(e.strip() for e in args.engines.split(",") if e.strip())
    results = [run(r.strip(), args.problems, args.seed, engines) for r in args.robots.split(",") if r.strip()]
    print(table(results))
    ok = all(r.grasps and r.picks / r.grasps >= TARGET_SUCCESS for r in results)
    print(f"target: >= {100 * TARGET_SUCCESS:.0f} % of the verified grasps picked on every robot: "
          f"{'met' if ok else 'NOT met'}")
    lifts = all(r.liftable and r.picks / r.liftable >= TARGET_SUCCESS for r in results)
    print(f"of the verified grasps whose box a search also grasps lifted: {'met' if lifts else 'NOT met'}"
          + "".join(f"; {r.robot}: no lifted grasp found for {', '.join(r.unliftable)}"
                    for r in results if r.unliftable)
          + ("" if all(r.drake_ran for r in results) else " (the lift searches ran without Drake: pydrake is not "
                                                           "installed, pip install 'palmgrasp[bench]')"))
    for r in results:
        if r.robot == "baxter" and r.pick_s:
            median = statistics.median(r.pick_s)
            print(f"target: Baxter's pick median <= {1000 * TARGET_MEDIAN_S:.0f} ms: {1000 * median:.0f} ms, "
                  f"{'met' if median <= TARGET_MEDIAN_S else 'NOT met'}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"seed": args.seed, "problems": args.problems, "results": [r.to_dict() for r in results]}, f,
                      indent=1)
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
