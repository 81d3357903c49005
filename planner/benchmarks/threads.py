"""Threads benchmark: one shared planner, sequential against four threads, for three solver pool sizes.

Run: ``python -m planner.benchmarks.threads`` (``--threads N``, ``--rounds N``, ``--robot NAME``).

For each size of the pools that hand out the NLPs' CasADi functions (:mod:`planner.threads`:
1, a lock; the default, one set per core; one per thread) a fresh
:class:`~planner.plan.GraspPlanner` is built in the main thread and plans the same problems
(the robot's built-in problems and random boxes around its first one, fixed seed).

Each round is one sequential pass over the problems, then one pass per worker thread at
once; a warm-up round (which builds the sets the pool needs) comes first. Printed per pool
size: the warm-up's threaded wall time, the median over rounds of the throughput of the
threads against the sequential pass right before (plans per second, ratio), the median and
p90 latency of one plan in the threads, the cores the threads kept busy (the process's CPU
seconds per wall second: on a machine other work keeps busy, this shows what the threads
could use where the throughput cannot), how many sets the pool built, the memory the
process gained (resident set, ``/proc/self/statm``) by building the planner and by the
threads, and whether every plan was bit for bit the sequential one. Timings depend on the
machine's load; each ratio compares two passes measured one right after the other.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import threading
import time

import numpy as np

from .. import threads
from ..box import Box
from ..plan import GraspPlanner, PlannerOptions
from ..problem import GraspProblem, available_problems, load_problem
from ..transforms import make_transform, rot_z


def problems_for(robot: str, n_random: int, seed: int = 11) -> list[GraspProblem]:
    """The robot's built-in problems, then ``n_random`` boxes around its default problem's box (fixed seed)."""
    builtin = [load_problem(name) for name in available_problems()]
    own = [p for p in builtin if p.robot == robot]
    base = own[0]
    rng = np.random.default_rng(seed)
    out = list(own)
    for k in range(n_random):
        size = np.asarray(base.box.size) * rng.uniform(0.85, 1.15, 3)
        pose = base.box.pose @ make_transform(rot_z(rng.uniform(-0.3, 0.3)), rng.uniform(-0.05, 0.05, 3))
        out.append(dataclasses.replace(base, box=Box(tuple(size), pose), name=f"random_{k}"))
    return out


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 1e6


def _key(plan) -> tuple:
    """What must not differ between threads: verdict, faces, joint targets and margin, bit for bit."""
    return (plan.success, plan.reason, tuple(plan.faces.items()), tuple(plan.joint_targets.items()),
            plan.margin, tuple((c.faces and tuple(c.faces.items()), str(c.outcome), c.margin) for c in plan.candidates))


def run_pool(robot: str, problems: list[GraspProblem], size: int, n_threads: int, rounds: int) -> dict:
    """Build a planner whose pools hold ``size`` sets; per round, plan sequentially, then from ``n_threads`` threads."""
    threads.pool_size = size
    try:
        rss0 = _rss_mb()
        # No time budget: a plan stopped by the clock depends on the load, and every threaded plan
        # must equal the sequential one bit for bit.
        planner = GraspPlanner(robot, PlannerOptions(time_budget_s=None))
        reference = [_key(planner.plan(p)) for p in problems]  # also builds every obstacle layout's NLP
        rss_built = _rss_mb()
        latencies: list[float] = []
        same = [True]
        lock = threading.Lock()
        start = threading.Barrier(n_threads + 1)
        done = threading.Barrier(n_threads + 1)
        orders = [problems[k % len(problems):] + problems[:k % len(problems)] for k in range(n_threads)]

        def work(k: int) -> None:
            for r in range(rounds + 1):  # round 0 warms up: builds the sets this thread needs
                start.wait()
                mine = []
                for p in orders[k]:
                    t = time.perf_counter()
                    plan = planner.plan(p)
                    mine.append(time.perf_counter() - t)
                    if _key(plan) != reference[problems.index(p)]:
                        same[0] = False
                if r:
                    with lock:
                        latencies.extend(mine)
                done.wait()

        workers = [threading.Thread(target=work, args=(k,)) for k in range(n_threads)]
        for w in workers:
            w.start()
        ratios, cores, warmup_s = [], [], 0.0
        for r in range(rounds + 1):
            t0 = time.perf_counter()
            for p in problems:
                planner.plan(p)
            sequential_s = time.perf_counter() - t0
            t0, c0 = time.perf_counter(), time.process_time()
            start.wait()
            done.wait()
            threaded_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
            if r:
                ratios.append(n_threads * sequential_s / threaded_s)  # throughput threads / sequential
                cores.append(cpu_s / threaded_s)  # CPU seconds per wall second: the cores the threads kept busy
            else:
                warmup_s = threaded_s
        for w in workers:
            w.join()
        rss_end = _rss_mb()
        built = max(nlp._functions.built for nlp in planner._nlps.values())
    finally:
        threads.pool_size = None
    return {"size": size, "warmup_s": warmup_s, "throughput_ratio": statistics.median(ratios),
            "cores": statistics.median(cores),
            "latency_median_ms": 1e3 * statistics.median(latencies),
            "latency_p90_ms": 1e3 * float(np.percentile(latencies, 90)), "sets": built,
            "rss_planner_mb": rss_built - rss0, "rss_threads_mb": rss_end - rss_built, "identical": same[0]}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="baxter", help="robot setup (default baxter)")
    parser.add_argument("--threads", type=int, default=4, help="worker threads (default 4)")
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (default 5)")
    parser.add_argument("--random", type=int, default=6, help="random boxes besides the built-in problems (default 6)")
    args = parser.parse_args(argv)
    problems = problems_for(args.robot, args.random)
    sizes = dict.fromkeys((1, threads.default_pool_size(), args.threads))
    print(f"{args.robot}: {len(problems)} problems; per round one sequential pass, then {args.threads} threads "
          f"each one pass; {args.rounds} rounds after a warm-up round")
    print(f"{'pool size':>9s} {'warm-up':>8s} {'throughput':>11s} {'cores':>6s} {'median':>9s} {'p90':>9s} "
          f"{'sets':>5s} {'planner MB':>11s} {'threads MB':>11s} identical")
    for size in sizes:
        r = run_pool(args.robot, problems, size, args.threads, args.rounds)
        print(f"{r['size']:9d} {r['warmup_s']:7.2f}s {r['throughput_ratio']:10.2f}x {r['cores']:6.2f} "
              f"{r['latency_median_ms']:7.1f}ms "
              f"{r['latency_p90_ms']:7.1f}ms {r['sets']:5d} {r['rss_planner_mb']:11.0f} {r['rss_threads_mb']:11.0f} "
              f"{'yes' if r['identical'] else 'NO'}")
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
