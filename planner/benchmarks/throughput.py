"""Throughput benchmark: plans per second against the number of workers, process pool and Dask, in one run.

Run: ``python -m planner.benchmarks.throughput`` (``--workers 1,2``, ``--problems 48``,
``--repeats 3``, ``--robot baxter``, ``--modes sequential,pool,dask``, ``--json FILE``);
``--scheduler tcp://host:8786`` adds the Dask cluster at that address (all its workers).

The problems are the first ``--problems`` of the benchmark suite of the robot
(:func:`planner.benchmarks.suite.generate_suite`, seed 0: boxes in and beyond the
workspace, so verified grasps and failures in their real mix). Every configuration is
set up and warmed first (every worker has built its planner), then timed ``--repeats``
times, the configurations interleaved within each repeat so that a change of the
machine's load hits them alike:

- ``sequential``: one :class:`~planner.plan.GraspPlanner` in this process, a plain loop
  (no pickling, no processes): the baseline;
- ``pool``: :func:`planner.batch.plan_many` on :func:`planner.batch.process_pool` with
  N processes;
- ``dask``: :func:`planner.batch.plan_many` on a ``dask.distributed.LocalCluster`` of N
  worker processes with one thread each (or on the cluster of ``--scheduler``).

Reported per configuration: the median plans per second over the repeats (and the
slowest and fastest), the speed-up over the same mode with one worker and over the
sequential loop, how busy the workers were (the plans' own times over workers x wall
time: what the batching loses to pickling, scheduling and the tail of the last plans,
whatever the machine's load), and whether every run gave the same plans as the
sequential loop; then the load average before and after and the target: 2 workers >=
1.7x one worker.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..extras import require

TARGET_SPEEDUP = 1.7
"""Two workers must plan at least this many times as fast as one (the issue's target)."""


@dataclass
class Config:
    """One timed configuration: a mode, its worker count and the runs measured."""

    mode: str
    workers: int
    plan: Callable[[list], list]
    close: Callable[[], None] = lambda: None
    seconds: list[float] = field(default_factory=list)
    busy: list[float] = field(default_factory=list)
    same_plans: bool = True

    @property
    def label(self) -> str:
        return f"{self.mode} x{self.workers}"


def _fingerprint(plan: Any) -> tuple:
    """What must not depend on where a plan was made (times aside)."""
    return (plan.status, tuple(sorted(plan.faces.items())), plan.margin,
            tuple(float(v) for q in plan.q.values() for v in q))


def _pid(_: object) -> int:
    return os.getpid()


def _configs(robot: str, modes: list[str], workers: list[int], scheduler: str | None) -> list[Config]:
    from ..batch import plan_many, process_pool, warm_worker
    from ..plan import GraspPlanner

    out = []
    if "sequential" in modes:
        planner = GraspPlanner(robot)
        out.append(Config("sequential", 1, lambda problems: [planner.plan(p) for p in problems]))
    for n in workers:
        if "pool" in modes:
            pool = process_pool(n, robot)
            list(pool.map(_pid, range(4 * n)))  # start every worker (each builds its planner at start)
            out.append(Config("pool", n, lambda problems, pool=pool: list(
                plan_many(problems, robot, pool, progress=False)), close=pool.shutdown))
    if "dask" in modes or scheduler:
        distributed = require("dask.distributed", "the Dask modes of the throughput benchmark")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster

        clusters = [(n, LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"))
                    for n in (workers if "dask" in modes else [])]
        for n, where in [*clusters, *([(None, scheduler)] if scheduler else [])]:
            client = Client(where)
            client.run(warm_worker, robot)  # every worker builds its planner now
            size = n if n is not None else sum(client.nthreads().values())

            def close(client=client, cluster=where if n is not None else None):
                client.close()
                if cluster is not None:
                    cluster.close()

            out.append(Config("dask" if n is not None else f"dask {scheduler}", size, lambda problems, c=client: list(
                plan_many(problems, robot, c, progress=False)), close=close))
    return out


def run(robot: str, n_problems: int, workers: list[int], repeats: int, modes: list[str],
        scheduler: str | None = None, out=sys.stdout) -> dict:
    """Measure every configuration; print the table to ``out``; return the report (plain JSON types)."""
    from ..benchmarks.suite import generate_suite
    from ..plan import GraspPlanner

    problems = [b.problem for b in generate_suite(robot, n_problems)]
    load_before = os.getloadavg()
    reference = [_fingerprint(p) for p in map(GraspPlanner(robot).plan, problems)]
    configs = _configs(robot, modes, workers, scheduler)
    try:
        for c in configs:  # warm-up: the first problems once (first solves of each NLP)
            c.plan(problems[: max(4, 2 * c.workers)])
        for _ in range(repeats):
            for c in configs:
                t0 = time.perf_counter()
                plans = c.plan(problems)
                c.seconds.append(time.perf_counter() - t0)
                c.busy.append(sum(p.time_s for p in plans) / (c.workers * c.seconds[-1]))
                c.same_plans &= [_fingerprint(p) for p in plans] == reference
    finally:
        for c in configs:
            c.close()
    load_after = os.getloadavg()
    rows = []
    for c in configs:
        rates = sorted(len(problems) / s for s in c.seconds)
        one = next((d for d in configs if d.mode == c.mode and d.workers == 1), None)
        seq = next((d for d in configs if d.mode == "sequential"), None)
        median = statistics.median(rates)
        rows.append({"mode": c.mode, "workers": c.workers, "plans_per_s_median": median,
                     "plans_per_s_min": rates[0], "plans_per_s_max": rates[-1], "seconds": c.seconds,
                     "busy_median": statistics.median(c.busy),
                     "speedup_vs_1_worker": None if one is None else median / _median_rate(one, len(problems)),
                     "speedup_vs_sequential": None if seq is None else median / _median_rate(seq, len(problems)),
                     "same_plans_as_sequential": c.same_plans})
    report = {"robot": robot, "problems": len(problems), "repeats": repeats, "cpus": os.cpu_count(),
              "load_before": list(load_before), "load_after": list(load_after), "rows": rows,
              "target": _target(rows)}
    print(table(report), file=out)
    return report


def _median_rate(c: Config, n: int) -> float:
    return statistics.median(n / s for s in c.seconds)


def _target(rows: list[dict]) -> dict:
    """2 workers against 1, per mode that has both."""
    out = {}
    for mode in dict.fromkeys(r["mode"] for r in rows):
        two = next((r for r in rows if r["mode"] == mode and r["workers"] == 2), None)
        if two is not None and two["speedup_vs_1_worker"] is not None:
            out[mode] = {"speedup": two["speedup_vs_1_worker"], "met": two["speedup_vs_1_worker"] >= TARGET_SPEEDUP}
    return out


def table(report: dict) -> str:
    """The report as aligned text."""
    lines = [f"{report['robot']}: {report['problems']} suite problems, {report['repeats']} timed runs per "
             f"configuration, {report['cpus']} CPUs",
             f"{'configuration':22s} {'plans/s':>8s} {'(min..max)':>15s} {'vs 1 worker':>12s} {'vs sequential':>14s} "
             f"{'busy':>5s} {'same plans':>10s}"]
    for r in report["rows"]:
        ratio = lambda v: "-" if v is None else f"{v:.2f}x"  # noqa: E731
        lines.append(f"{r['mode'] + ' x' + str(r['workers']):22s} {r['plans_per_s_median']:8.2f} "
                     f"{r['plans_per_s_min']:6.2f}..{r['plans_per_s_max']:<7.2f} "
                     f"{ratio(r['speedup_vs_1_worker']):>12s} {ratio(r['speedup_vs_sequential']):>14s} "
                     f"{100 * r['busy_median']:4.0f}% {'yes' if r['same_plans_as_sequential'] else 'NO':>10s}")
    lines.append("load average (1, 5, 15 min) before: " + ", ".join(f"{v:.2f}" for v in report["load_before"])
                 + "; after: " + ", ".join(f"{v:.2f}" for v in report["load_after"]))
    for mode, t in report["target"].items():
        lines.append(f"target {mode}: 2 workers >= {TARGET_SPEEDUP}x one worker: {t['speedup']:.2f}x, "
                     f"{'met' if t['met'] else 'missed'}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table; returns 0."""
    from ..validation import parse_number

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="baxter", help="built-in robot setup (default baxter)")
    parser.add_argument("--problems", default="48", help="suite problems per run (default 48)")
    parser.add_argument("--workers", default="1,2", help="worker counts, comma-separated (default 1,2)")
    parser.add_argument("--repeats", default="3", help="timed runs per configuration (default 3)")
    parser.add_argument("--modes", default="sequential,pool,dask", help="of sequential, pool, dask (default all)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="also time the Dask cluster at this address")
    parser.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    args = parser.parse_args(argv)
    whole = lambda text, name: int(parse_number(text, name, positive=True))  # noqa: E731
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    unknown = [m for m in modes if m not in ("sequential", "pool", "dask")]
    if unknown:
        parser.error(f"--modes: unknown {unknown}; choose from sequential, pool, dask")
    report = run(args.robot, whole(args.problems, "--problems"), [whole(w, "--workers") for w in
                 args.workers.split(",")], whole(args.repeats, "--repeats"), modes, args.scheduler)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
