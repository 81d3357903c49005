"""Memory benchmark: a planner fed problems with 0, 1, 2, ... obstacle boxes.

Run: ``python -m planner.benchmarks.memory`` (``--max-boxes N``, ``--step K``).

One :class:`~planner.plan.GraspPlanner` plans the default carton with ``n`` obstacle boxes
for ``n = 0, K, 2K, ... N`` (small boxes far behind the robot, so every plan verifies and the
cost measured is that of the NLPs), in a fresh interpreter per mode:

- ``slots``: the NLPs as built now, one per obstacle slot count of
  :data:`planner.nlp.OBSTACLE_SLOTS` (unused slots parked far away);
- ``exact``: one NLP per distinct box count, the last 8 kept, as before (``OBSTACLE_SLOTS`` set
  to every count).

Printed per ``n``: the resident set of the process (``/proc/self/statm``) after the plan, the
NLPs the planner holds, and the wall time of the plan (which includes building a new NLP).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

_CHILD = """
import json, sys, time
from planner import nlp, plan as plan_module
from planner.box import Box
from planner.obstacles import MAX_BOXES, Obstacles
from planner.problem import load_problem
from planner.transforms import make_transform
import dataclasses
mode, counts = sys.argv[1], [int(v) for v in sys.argv[2].split(",")]
if mode == "exact":
    nlp.OBSTACLE_SLOTS = tuple(range(MAX_BOXES + 1))
planner = plan_module.GraspPlanner("baxter")
base = load_problem("baxter_carton")
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 1e6
for n in counts:
    boxes = tuple(Box((0.05, 0.05, 0.05), make_transform(None, (-2.0, -1.6 + 0.1 * k, 0.5))) for k in range(n))
    problem = dataclasses.replace(base, obstacles=Obstacles(boxes=boxes))
    t0 = time.perf_counter()
    ok = planner.plan(problem).success
    print(json.dumps({"n": n, "rss_mb": rss(), "nlps": len(planner._nlps), "time_s": time.perf_counter() - t0,
                      "success": ok}), flush=True)
"""


def run(mode: str, counts: list[int]) -> list[dict]:
    """Plan with each box count in a fresh interpreter; one record per count."""
    done = subprocess.run([sys.executable, "-c", _CHILD, mode, ",".join(map(str, counts))], capture_output=True,
                          text=True, check=True)
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def main(argv: list[str] | None = None) -> int:
    """Run both modes and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-boxes", type=int, default=32, help="largest box count (default 32, the limit)")
    parser.add_argument("--step", type=int, default=1, help="box count step (default 1)")
    args = parser.parse_args(argv)
    counts = list(range(0, args.max_boxes + 1, args.step))
    results = {mode: run(mode, counts) for mode in ("slots", "exact")}
    print(f"{'boxes':>5s} | {'slots: RSS':>11s} {'NLPs':>5s} {'plan':>8s} | {'exact: RSS':>11s} {'NLPs':>5s} "
          f"{'plan':>8s}")
    for a, b in zip(results["slots"], results["exact"], strict=True):
        print(f"{a['n']:5d} | {a['rss_mb']:8.0f} MB {a['nlps']:5d} {a['time_s']:7.2f}s | {b['rss_mb']:8.0f} MB "
              f"{b['nlps']:5d} {b['time_s']:7.2f}s" + ("" if a["success"] and b["success"] else "  (not verified)"))
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
