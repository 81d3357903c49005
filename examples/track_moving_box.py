"""Track a box that moves along a path: re-plan each step from the previous plan (warm start) and show it.

Run: ``python examples/track_moving_box.py`` (serves the moving scene in meshcat until Ctrl-C),
``--no-view`` to only print, ``--html FILE`` to also save the last step as a page that opens offline.

A carton slides 12 cm across Baxter's workspace and turns by 0.1 rad on the way, as on a
conveyor or under a changing camera estimate: each step moves it by 1 cm and 0.5 deg.
Every step is planned twice in one process: warm (``GraspPlanner.plan(problem,
warm_start=previous_plan)``: the previous face pair first, from the previous posture) and
cold (the full search from the rest posture); the table shows both times and that the
verified margins agree.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planner import Box, GraspPlanner, GraspProblem
from planner.transforms import make_transform, rot_z

STEPS = 13
"""Poses along the path (12 moves of 1 cm and 0.5 deg)."""


def path(steps: int = STEPS) -> list[GraspProblem]:
    """The box along its path: from y = -6 cm to +6 cm in front of Baxter, turning by 0.5 deg per step."""
    out = []
    for k in range(steps):
        pose = make_transform(rot_z(np.deg2rad(0.5 * k)), (0.75, -0.06 + 0.01 * k, 0.10))  # T_world_box [m]
        out.append(GraspProblem(box=Box((0.30, 0.40, 0.30), pose), mu=0.5, palm_radius=0.06,  # mu [1], a [m]
                                robot="baxter", name=f"step {k}"))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-view", action="store_true", help="print the table only (no meshcat server)")
    parser.add_argument("--html", metavar="FILE", help="also write the last step's scene as a self-contained page")
    parser.add_argument("--delay", type=float, default=0.4, help="seconds between drawn steps (default 0.4)")
    args = parser.parse_args()

    planner = GraspPlanner("baxter")  # built once (its NLPs): every step below reuses it
    problems = path()
    plans, warm_ms, cold_ms = [], [], []
    previous = planner.plan(problems[0])
    print(f"{'step':>4s} {'faces':24s} {'margin [m]':>11s} {'warm [ms]':>9s} {'cold [ms]':>9s} {'|dm| [m]':>9s}")
    for problem in problems:
        t0 = time.perf_counter()
        plan = planner.plan(problem, warm_start=previous)
        t1 = time.perf_counter()
        cold = planner.plan(problem)
        t2 = time.perf_counter()
        warm_ms.append(1e3 * (t1 - t0))
        cold_ms.append(1e3 * (t2 - t1))
        faces = ", ".join(f"{arm} {face}" for arm, face in plan.faces.items())
        margin = "-" if plan.margin is None else f"{plan.margin:.5f}"
        agree = "-" if plan.margin is None or cold.margin is None else f"{abs(plan.margin - cold.margin):.1e}"
        print(f"{problem.name[5:]:>4s} {faces:24s} {margin:>11s} {warm_ms[-1]:9.2f} {cold_ms[-1]:9.2f} {agree:>9s}"
              + ("" if plan.success else f"  NOT VERIFIED: {plan.reason}"))
        plans.append(plan)
        previous = plan if plan.success else previous
    print(f"median warm {statistics.median(warm_ms):.2f} ms, cold {statistics.median(cold_ms):.2f} ms; "
          f"{sum(p.success for p in plans)}/{len(plans)} steps verified")

    if args.html:
        from planner.viz import save_plan_html

        size = save_plan_html(plans[-1], args.html)
        print(f"wrote {args.html} ({size} bytes)")
    if not args.no_view:
        from planner.viz import serve_until_interrupted, show_plan

        def draw(vis) -> None:
            for plan in plans:  # the box moves, the arms follow
                show_plan(plan, vis)
                time.sleep(args.delay)

        return serve_until_interrupted(draw)
    return 0 if all(p.success for p in plans) else 1


if __name__ == "__main__":
    raise SystemExit(main())
