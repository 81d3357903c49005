"""Planning benchmark: plan_grasp on the built-in problems, against the antipodal baseline.

Run: ``python -m planner.benchmarks.planning`` (``--repeats N``, ``--random N``).

Prints, per built-in problem, the median time of :func:`planner.plan_grasp` after the
one-time build, its outcome and margin, and the same for the antipodal baseline
(:func:`planner.baselines.antipodal_grasp`: palms at the face centres by IK, same
verification) measured in the same process, with the time ratio planner / baseline.
Then the one-time build cost (a fresh subprocess: import, ``load_robot``, NLP build,
first plan) and the success rate of both methods on random boxes in front of Baxter
(fixed seed; the boxes of ``tests/test_plan.py``), and the cost of collision avoidance:
each built-in problem planned with and without the clearance rows, with the collisions
(real meshes) of the plan made without them. Last, warm re-plans (issue 12): each verified
built-in problem's box moved ``--moves`` times by up to 2 cm and 3 degrees (fixed seed),
re-planned from the previous plan (``warm_start=``) and cold, interleaved in one process:
the median times and the largest difference of the verified margins; then the same without the
problems' masses (``mass_kg=None``), to show what the load analysis adds to each plan. Last, a tracking
loop: each box, with its mass, moved step by step around a 1 cm circle (each step within 2 cm and 3 degrees of
the one before), each step re-planned from the plan of the step before, back to back, then planned cold.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import subprocess
import sys
import time

import numpy as np

from ..baselines import antipodal_grasp
from ..box import Box
from ..grasp_plan import GraspPlan
from ..nlp import NLPOptions
from ..plan import GraspPlanner, PlannerOptions
from ..problem import GraspProblem, available_problems, load_problem
from ..robot_model import load_robot
from ..transforms import make_transform, rot_z
from ..verification import verify_grasp

_COLD = """
import time, json
t0 = time.perf_counter()
from planner import GraspPlanner, load_problem, load_robot
p = load_problem({name!r})
t1 = time.perf_counter()
robot = load_robot(p.robot)
t2 = time.perf_counter()
planner = GraspPlanner(robot)
t3 = time.perf_counter()
plan = planner.plan(p)
t4 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "load_robot": t2 - t1, "build": t3 - t2, "first_plan": t4 - t3}}))
"""


def random_boxes(n: int, seed: int = 7) -> list[tuple[Box, float, float]]:
    """Random boxes in front of Baxter where both palms can reach the side faces (fixed seed)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        size = rng.uniform([0.22, 0.30, 0.22], [0.34, 0.44, 0.34])
        pos = rng.uniform([0.66, -0.06, 0.02], [0.82, 0.06, 0.2])
        box = Box(tuple(size), make_transform(rot_z(rng.uniform(-0.35, 0.35)), pos))
        out.append((box, float(rng.choice([0.5, 0.8, 1.0])), float(rng.uniform(0.04, 0.06))))  # a <= the palm, 0.06 m
    return out


def cold_start(name: str) -> dict[str, float]:
    """One-time costs [s] in a fresh interpreter."""
    done = subprocess.run([sys.executable, "-c", _COLD.format(name=name)], capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed plans per problem (default 15)")
    parser.add_argument("--random", type=int, default=50, help="random Baxter boxes (default 50)")
    parser.add_argument("--moves", type=int, default=20, help="moved boxes per problem for the warm re-plans "
                                                              "(default 20; 0: skip)")
    args = parser.parse_args(argv)

    print(f"{'problem':22s} {'planner':>10s} {'margin':>8s} {'ok':>3s} | {'antipodal':>10s} {'margin':>8s} "
          f"{'ok':>3s} | {'time ratio':>10s}")
    planners: dict[str, GraspPlanner] = {}
    for name in available_problems():
        p = load_problem(name)
        if p.robot not in planners:
            planners[p.robot] = GraspPlanner(p.robot)
        planner = planners[p.robot]
        plan = planner.plan(p)  # warm-up
        base = antipodal_grasp(planner.robot, p, collisions=planner.collisions)
        t_plan, t_base = [], []
        for _ in range(args.repeats):  # interleaved, so load changes hit both alike
            t0 = time.perf_counter()
            plan = planner.plan(p)
            t_plan.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            base = antipodal_grasp(planner.robot, p, collisions=planner.collisions)
            t_base.append(time.perf_counter() - t0)
        mp, mb = statistics.median(t_plan), statistics.median(t_base)
        fmt = lambda m: "-" if m is None else f"{m:.4f}"  # noqa: E731
        print(f"{name:22s} {1e3 * mp:8.1f}ms {fmt(plan.margin):>8s} {'yes' if plan.success else 'no':>3s} | "
              f"{1e3 * mb:8.1f}ms {fmt(base.margin):>8s} {'yes' if base.success else 'no':>3s} | {mp / mb:10.2f}")

    print("\none-time cost in a fresh process (baxter_carton) [s]:")
    cold = cold_start("baxter_carton")
    print("  " + ", ".join(f"{k} {v:.3f}" for k, v in cold.items()))

    if args.random:
        planner = planners.get("baxter") or GraspPlanner("baxter")
        ok_plan = ok_base = 0
        t_plan, t_base, ratios = [], [], []
        for box, mu, a in random_boxes(args.random):
            problem = GraspProblem(box=box, mu=mu, palm_radius=a)
            t0 = time.perf_counter()
            plan = planner.plan(problem)
            t_plan.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            base = antipodal_grasp(planner.robot, problem, collisions=planner.collisions)
            t_base.append(time.perf_counter() - t0)
            ok_plan += plan.success
            ok_base += base.success
            if plan.success and base.success:
                ratios.append(plan.margin / base.margin)
        n = args.random
        print(f"\n{n} random Baxter boxes (seed 7, all face pairs searched):")
        for label, ok, times in (("planner  ", ok_plan, t_plan), ("antipodal", ok_base, t_base)):
            print(f"  {label} {ok}/{n} verified ({100 * ok / n:.0f} %), median {1e3 * statistics.median(times):.1f} ms")
        if ratios:
            print(f"  margin planner / antipodal where both verified: median {statistics.median(ratios):.4f}, "
                  f"min {min(ratios):.4f}")
    collision_avoidance_cost(args.repeats)
    if args.moves:
        warm_replans(args.moves)
        warm_replans(args.moves, without_mass=True)
        tracking_replans(args.moves)
    return 0


def moved_boxes(problem: GraspProblem, n: int, seed: int = 12, move_m: float = 0.02,
                turn_rad: float = np.deg2rad(3.0)) -> list[GraspProblem]:
    """``problem`` with its box moved ``n`` times by up to ``move_m`` (each axis, then scaled into a
    ball of that radius) and turned by up to ``turn_rad`` about a random axis (fixed seed)."""
    from ..transforms import make_transform

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        shift = rng.uniform(-1.0, 1.0, 3)
        shift *= move_m * rng.uniform() / max(float(np.linalg.norm(shift)), 1e-12)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-turn_rad, turn_rad)
        K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        R = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K
        pose = make_transform(R @ problem.box.pose[:3, :3], problem.box.pose[:3, 3] + shift)
        out.append(dataclasses.replace(problem, box=Box(problem.box.size, pose)))
    return out


def warm_replans(moves: int, *, without_mass: bool = False, problems: list[str] | None = None) -> list[dict]:
    """Warm re-plans vs cold plans of moved boxes, per verified built-in problem (module docstring);
    ``without_mass``: the problems with their mass left out (``mass_kg=None``: no load analysis);
    ``problems``: these built-in problems only. Prints the table and returns its rows."""
    what = "without the mass (no load analysis)" if without_mass else "with each problem's mass"

    def replan(planner: GraspPlanner, problem: GraspProblem, previous: GraspPlan):
        for moved in moved_boxes(problem, moves):  # warm and cold interleaved
            t0 = time.perf_counter()
            warm = planner.plan(moved, warm_start=previous)
            t1 = time.perf_counter()
            cold = planner.plan(moved)
            yield warm, t1 - t0, cold, time.perf_counter() - t1

    return _replan_table(f"warm re-plans, {what}: {moves} moves of <= 2 cm / 3 deg per problem, warm vs cold (same "
                         "process)", "moves", moves, replan, without_mass=without_mass, problems=problems)


def tracking_boxes(problem: GraspProblem, n: int, radius_m: float = 0.01,
                   turn_rad: float = np.deg2rad(3.0)) -> list[GraspProblem]:
    """``problem`` with its box moved along a closed path: ``n`` steps around a circle of ``radius_m`` in the
    world's x-y plane, turning back and forth by up to ``turn_rad`` about the world's z (each step <= 2 cm and 3
    degrees from the one before, and from where it started)."""
    out = []
    for k in range(1, n + 1):
        phase = 2.0 * np.pi * k / n
        shift = radius_m * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
        pose = problem.box.pose.copy()
        pose[:3, :3] = rot_z(turn_rad * np.sin(phase)) @ pose[:3, :3]
        pose[:3, 3] = pose[:3, 3] + shift
        out.append(dataclasses.replace(problem, box=Box(problem.box.size, pose)))
    return out


def tracking_replans(steps: int, *, problems: list[str] | None = None) -> list[dict]:
    """A tracking loop (issue 12's use): per verified built-in problem with its mass, the box moved along
    :func:`tracking_boxes`' path, each step re-planned from the plan of the step before (``warm_start=``), back to
    back, as a loop that follows a box does; then each step planned cold (not timed with the loop) to compare.
    Prints the table and returns its rows."""

    def replan(planner: GraspPlanner, problem: GraspProblem, previous: GraspPlan):
        path, warm = tracking_boxes(problem, steps), []
        for moved in path:  # back to back
            t0 = time.perf_counter()
            plan = planner.plan(moved, warm_start=previous)
            warm.append((plan, time.perf_counter() - t0))
            previous = plan if plan.success else previous
        for moved, (plan, t_warm) in zip(path, warm, strict=True):  # then cold
            t0 = time.perf_counter()
            cold = planner.plan(moved)
            yield plan, t_warm, cold, time.perf_counter() - t0

    return _replan_table(f"tracking loop, with each problem's mass: {steps} steps around a 1 cm circle turning <= 3 "
                         "deg, each re-planned from the step before, back to back; then cold", "steps", steps, replan,
                         problems=problems)


def _replan_table(title: str, unit: str, count: int, replan, *, without_mass: bool = False,
                  problems: list[str] | None = None) -> list[dict]:
    """The table of :func:`warm_replans` and :func:`tracking_replans`: per verified built-in problem (``problems``,
    default all; ``without_mass``: their masses left out), ``replan(planner, problem, previous plan)`` yields
    ``count`` tuples ``(warm plan, its time, cold plan, its time)``; per problem the median times, how many warm
    plans have the cold one's verdict and faces, and the largest margin difference. Prints it and returns its rows
    (``unit``: what ``count`` counts)."""
    print(f"\n{title}")
    print(f"{'problem':26s} {'warm':>9s} {'cold':>9s} {'same':>9s} {'max |dm| [m]':>13s}")
    planners: dict[str, GraspPlanner] = {}
    all_warm, all_cold, worst, rows = [], [], 0.0, []
    for name in problems or available_problems():
        p = load_problem(name)
        if without_mass:
            p = dataclasses.replace(p, mass_kg=None)
        if p.robot not in planners:
            planners[p.robot] = GraspPlanner(p.robot)
        planner = planners[p.robot]
        previous = planner.plan(p)
        if not previous.success:
            continue
        t_warm, t_cold, same, diff = [], [], 0, 0.0
        for warm, time_warm, cold, time_cold in replan(planner, p, previous):
            t_warm.append(time_warm)
            t_cold.append(time_cold)
            if warm.success == cold.success and (not warm.success or warm.faces == cold.faces):
                same += 1
            if warm.success and cold.success:
                diff = max(diff, abs(warm.margin - cold.margin))
        all_warm += t_warm
        all_cold += t_cold
        worst = max(worst, diff)
        rows.append({"problem": name, "warm_s": statistics.median(t_warm), "cold_s": statistics.median(t_cold),
                     "same": same, unit: count, "max_margin_diff_m": diff})
        print(f"{name:26s} {1e3 * rows[-1]['warm_s']:7.2f}ms {1e3 * rows[-1]['cold_s']:7.2f}ms "
              f"{same:>4d}/{count:<4d} {diff:13.2e}")
    if all_warm:
        print(f"median over all {unit}: warm {1e3 * statistics.median(all_warm):.2f} ms, "
              f"cold {1e3 * statistics.median(all_cold):.2f} ms; largest margin difference {worst:.2e} m")
    return rows


def collision_avoidance_cost(repeats: int) -> None:
    """The planner with and without its clearance rows, same process, on every built-in problem.

    Per problem: median time of each, whether each is verified, and the collision checks that
    fail (on the real meshes) for the plan of the grasp NLP alone.
    """
    off = PlannerOptions(nlp=NLPOptions(clearance=None))
    print(f"\ncollision avoidance: planner with / without the clearance rows (medians of {repeats})")
    print(f"{'problem':26s} {'with':>9s} {'ok':>3s} {'without':>9s} {'ok':>3s}  collisions of the plan without")
    times_with, times_without = [], []
    planners: dict[tuple[str, bool], GraspPlanner] = {}
    for name in available_problems():
        p = load_problem(name)
        robot = load_robot(p.robot)
        rows = {}
        for label, options in (("with", None), ("without", off)):
            # The grasp NLP alone cannot take obstacles: plan without them, check the plan against them.
            problem = p if options is None else dataclasses.replace(p, obstacles=None)
            key = (p.robot, options is None)
            if key not in planners:
                planners[key] = GraspPlanner(robot, options)
            planner = planners[key]
            planner.plan(problem)
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                plan = planner.plan(problem)
                times.append(time.perf_counter() - t0)
            rows[label] = (statistics.median(times), plan)
        (tw, pw), (to, po) = rows["with"], rows["without"]
        times_with.append(tw)
        times_without.append(to)
        collided = "-"
        if po.q:
            report = verify_grasp(robot, p, po.faces, robot.joint_vector(po.q), "n/a", True,
                                  planners[(p.robot, True)].collisions)
            collided = ", ".join(report.collisions) or "none"
        ok_without = po.success and collided == "none"  # verified, and clear of the obstacles it ignored
        print(f"{name:26s} {1e3 * tw:7.1f}ms {'yes' if pw.success else 'no':>3s} {1e3 * to:7.1f}ms "
              f"{'yes' if ok_without else 'no':>3s}  {collided}")
    print(f"median over the problems: with {1e3 * statistics.median(times_with):.1f} ms, "
          f"without {1e3 * statistics.median(times_without):.1f} ms")


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
