"""Load benchmark: payload per robot, the statics' solver, and a payload map.

Run: ``python -m planner.benchmarks.load`` (options below). Prints:

- per robot, over the stored benchmark subset (``problems/bench``) and the built-in
  problems (``--suite N`` adds N problems per robot of the generated suite), the payload
  of every verified plan (:func:`planner.load.analyze_load`, no mass given: the largest
  mass its posture holds within the URDF effort limits, the centre of mass at the box
  centre): median, p10, and the joints that limit it;
- ``--solvers``: the least-squeeze problem of ``baxter_carton`` solved by clarabel (the
  exact-cone SOCP the package uses) and by scipy's HiGHS (the same problem with 16-facet
  inscribed pyramids, an LP), median time over ``--repeats`` and the squeeze each finds, and
  the median times of the carton plan's :func:`~planner.load.analyze_load` (the verdict) and of
  the whole analysis (with its :class:`~planner.load.LoadBounds` read);
- ``--plot FILE``: payload against box position for each built-in robot (the robot's
  built-in box moved over a grid in x (forward) and z (height) at y = 0), a figure
  (matplotlib, the ``plots`` extra).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections import Counter

import numpy as np

from ..extras import require
from ..plan import GraspPlanner
from ..problem import GraspProblem, load_problem
from ..transforms import make_transform

ROBOT_PROBLEMS = {"baxter": "baxter_carton", "dual_ur5": "dual_ur5_box", "dual_panda": "dual_panda_box"}
"""The built-in problem whose box each robot's payload map moves."""


def payload(planner: GraspPlanner, problem: GraspProblem):
    """The plan of ``problem`` without a mass, and its load analysis (None if it is not verified)."""
    from ..load import analyze_load

    plan = planner.plan(dataclasses.replace(problem, mass_kg=None))
    if not plan.success:
        return plan, None
    return plan, analyze_load(planner.robot, plan.problem, planner.robot.joint_vector(plan.q))


def _problems(suite_per_robot: int) -> dict[str, list[GraspProblem]]:
    from ..data import data_dir
    from ..problem import available_problems

    out: dict[str, list[GraspProblem]] = {}
    files = [load_problem(n) for n in available_problems()]
    files += [load_problem(p) for p in sorted((data_dir("problems") / "bench").glob("*.toml"))]
    for p in files:
        out.setdefault(p.robot, []).append(p)
    if suite_per_robot:
        from .suite import generate_suite

        for robot in list(out):
            out[robot] += [bench.problem for bench in generate_suite(robot, suite_per_robot)]
    return out


def payload_table(suite_per_robot: int = 0) -> list[dict]:
    """Per robot: how many verified plans, their payload median and p10 [kg], the limiting joints."""
    rows = []
    for robot, problems in _problems(suite_per_robot).items():
        planner = GraspPlanner(robot)
        loads = [load for _, load in (payload(planner, p) for p in problems) if load is not None]
        values = np.array([load.payload_kg for load in loads])
        joints = Counter(load.payload_limiting_joint for load in loads).most_common(3)
        rows.append({"robot": robot, "problems": len(problems), "verified": len(loads),
                     "median_kg": float(np.median(values)) if values.size else float("nan"),
                     "p10_kg": float(np.percentile(values, 10)) if values.size else float("nan"),
                     "limiting": ", ".join(f"{j} ({n})" for j, n in joints)})
    return rows


def solver_comparison(repeats: int = 20) -> dict:
    """clarabel (exact cones) against HiGHS (16-facet pyramids) on the least squeeze of baxter_carton."""
    from scipy.optimize import linprog

    from ..load import analyze_load
    from ..load.contact import ContactModel, palm_contacts
    from ..load.statics import _equilibrium, hold, load_wrench

    problem = load_problem("baxter_carton")
    planner = GraspPlanner(problem.robot)
    plan = planner.plan(problem)
    theta = planner.robot.joint_vector(plan.q)
    times, whole = [], []
    for _ in range(repeats):  # what a verification with a mass runs (one SOCP), then what a report reads too
        t = time.perf_counter()
        load = analyze_load(planner.robot, plan.problem, theta)
        times.append(time.perf_counter() - t)
        load.payload_kg  # noqa: B018 (the deferred bounds: the free squeeze and the payload, one or two SOCPs)
        whole.append(time.perf_counter() - t)
    analysis_s, whole_s = statistics.median(times), statistics.median(whole)
    problem = dataclasses.replace(plan.problem, com_box_m=(0.05, 0.0, 0.05))
    model = ContactModel()
    palms = {arm: palm_contacts(plan.palm_poses[arm], problem.palm_radius, problem.mu, model) for arm in plan.faces}
    load = load_wrench(2.0, np.array([0.0, 0.0, -9.81]), None, 1.0)
    times, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = hold(palms, problem.com_world, load)
        times.append(time.perf_counter() - t)
    clarabel_s, clarabel_n = statistics.median(times), max(result.squeeze_n.values())
    # The LP: the same variables, each cone replaced by P facets f_t . e_j <= (mu / margin) cos(pi/P) f_n.
    P = 16
    psi = 2.0 * np.pi * (np.arange(P) + 0.5) / P
    A_eq = _equilibrium(palms, problem.com_world)
    n = A_eq.shape[1]
    rows, offset = [], 0
    for p in palms.values():
        for k in range(p.cone_rows.shape[0]):
            mu_fn, t1, t2 = p.cone_rows[k]
            for j in range(P):
                row = np.zeros(n + 1)
                row[offset:offset + p.n] = np.cos(psi[j]) * t1 + np.sin(psi[j]) * t2 - np.cos(np.pi / P) * mu_fn
                rows.append(row)
            row = np.zeros(n + 1)
            row[offset:offset + p.n] = -mu_fn
            rows.append(row)
        row = np.zeros(n + 1)
        row[offset:offset + p.n], row[-1] = p.squeeze_row(), -1.0
        rows.append(row)
        offset += p.n
    c = np.zeros(n + 1)
    c[-1] = 1.0
    A_eq1 = np.hstack([A_eq, np.zeros((6, 1))])
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        lp = linprog(c, A_ub=np.array(rows), b_ub=np.zeros(len(rows)), A_eq=A_eq1, b_eq=-load,
                     bounds=[(None, None)] * n + [(0.0, None)], method="highs")
        times.append(time.perf_counter() - t)
    return {"analyze_load_ms": 1e3 * analysis_s, "with_bounds_ms": 1e3 * whole_s, "clarabel_ms": 1e3 * clarabel_s,
            "clarabel_squeeze_n": clarabel_n,
            "highs_ms": 1e3 * statistics.median(times), "highs_squeeze_n": float(lp.x[-1]), "variables": n}


def payload_map(robot: str, steps: int = 7, span_m: float = 0.2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Payload [kg] (NaN where no verified grasp) of the robot's built-in box moved over an x-z grid."""
    base = load_problem(ROBOT_PROBLEMS[robot])
    planner = GraspPlanner(robot)
    x0, y0, z0 = base.box.pose[:3, 3]
    xs = x0 + np.linspace(-span_m, span_m, steps)
    zs = z0 + np.linspace(-span_m, span_m, steps)
    out = np.full((steps, steps), np.nan)
    for i, z in enumerate(zs):
        for j, x in enumerate(xs):
            box = dataclasses.replace(base.box, pose=make_transform(base.box.pose[:3, :3], (x, y0, z)))
            _, load = payload(planner, dataclasses.replace(base, box=box))
            if load is not None:
                out[i, j] = load.payload_kg
    return xs, zs, out


def plot_payload_maps(path: str, steps: int = 7) -> None:
    """Write the figure of :func:`payload_map` for each built-in robot to ``path``."""
    require("matplotlib", "the payload map figure (--plot)").use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(ROBOT_PROBLEMS), figsize=(4.2 * len(ROBOT_PROBLEMS), 3.8), constrained_layout=True)
    for ax, robot in zip(axes, ROBOT_PROBLEMS, strict=True):
        xs, zs, grid = payload_map(robot, steps)
        image = ax.pcolormesh(xs, zs, np.ma.masked_invalid(grid), shading="nearest", cmap="viridis")
        for i, z in enumerate(zs):
            for j, x in enumerate(xs):
                if np.isfinite(grid[i, j]):
                    ax.text(x, z, f"{grid[i, j]:.1f}", ha="center", va="center", fontsize=6, color="white")
        ax.set_title(f"{robot}: {ROBOT_PROBLEMS[robot]} moved")
        ax.set_xlabel("box x (forward) [m]")
        ax.set_ylabel("box z (height) [m]")
        fig.colorbar(image, ax=ax, label="payload [kg]")
    fig.suptitle("Largest mass held within the URDF effort limits (blank: no verified grasp)")
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", type=int, default=0, help="add N generated suite problems per robot")
    parser.add_argument("--solvers", action="store_true", help="compare clarabel and HiGHS on the statics")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--plot", metavar="FILE", help="write the payload map figure")
    parser.add_argument("--steps", type=int, default=7, help="grid steps of the payload map per axis")
    args = parser.parse_args()
    if args.plot:  # before the table, not after it
        require("matplotlib", "the payload map figure (--plot)")
    print("| robot | problems | verified | payload median [kg] | payload p10 [kg] | limiting joints (plans) |")
    print("|---|---|---|---|---|---|")
    for row in payload_table(args.suite):
        print(f"| {row['robot']} | {row['problems']} | {row['verified']} | {row['median_kg']:.2f} | "
              f"{row['p10_kg']:.2f} | {row['limiting']} |")
    if args.solvers:
        s = solver_comparison(args.repeats)
        print(f"\nleast squeeze of baxter_carton (2 kg, centre of mass off the axis; {s['variables']} contact "
              "variables): "
              f"clarabel SOCP {s['clarabel_ms']:.2f} ms -> {s['clarabel_squeeze_n']:.3f} N; "
              f"HiGHS LP (16-facet pyramids) {s['highs_ms']:.2f} ms -> {s['highs_squeeze_n']:.3f} N; "
              f"the load analysis of its plan: the verdict (analyze_load) {s['analyze_load_ms']:.2f} ms, with the "
              f"free squeeze and the payload (LoadBounds, read) {s['with_bounds_ms']:.2f} ms")
    if args.plot:
        plot_payload_maps(args.plot, args.steps)
        print(f"\nwrote {args.plot}")


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
