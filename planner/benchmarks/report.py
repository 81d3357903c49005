"""The benchmark's table and plots, from the report dict of :func:`planner.benchmarks.runner.run_bench`.

Columns, per setup and method:

- ``success``: verified and audited successes on the reference-feasible problems, and
  their fraction;
- ``false``: claimed successes that failed the independent audit (must be 0);
- ``collisions``: problems where the method's final posture failed a collision check of
  the verification (real meshes), over all the setup's problems, and in brackets those
  where an arm hit itself or the robot's fixed body (``"7 (2 self)"``);
- ``best``: reference-feasible problems where the method's audited margin is the reference
  (the best any method or the forced-face search verified, to 1e-6 m);
- ``beyond search``: audited successes on problems where the forced-face search
  (:mod:`planner.benchmarks.reference`) found none;
- ``t median`` / ``t p90``: wall time per problem over all the setup's problems [ms];
- ``t median (ref-feasible)``: the median over the reference-feasible problems only;
- ``margin/ref median`` / ``p10``: the audited margin as a fraction of the reference
  margin (the best over every method in the run and the forced-face search), over the
  method's successes on reference-feasible problems;
- ``planner/this time``: the planner's median time over this method's;
- ``planner/this margin``: the median per-problem ratio of the planner's margin to this
  method's, where both succeeded.
"""

from __future__ import annotations

from pathlib import Path

PLOTS = ("bench_success_time.png", "bench_margin.png")
"""File names of the two plots."""


def _rows(report: dict) -> list[list[str]]:
    rows = []
    for robot, setup in report["setups"].items():
        for m in report["methods"]:
            s = setup["methods"][m]
            rate = "-" if s["success_rate"] is None else f"{100 * s['success_rate']:.1f} %"
            rows.append([
                robot, m,
                f"{s['successes_on_feasible']}/{setup['n_reference_feasible']} ({rate})",
                str(s["false_successes"]), _collisions(s), str(s.get("best_found", "-")),
                str(s["beyond_reference"]),
                _ms(s["time_median_s"]), _ms(s["time_p90_s"]), _ms(s["time_median_feasible_s"]),
                _num(s["margin_ratio_median"]), _num(s["margin_ratio_p10"]),
                _num(s.get("planner_time_ratio"), "{:.2f}"), _num(s.get("planner_margin_ratio_median"), "{:.3f}"),
            ])
    return rows


HEADER = ["setup", "method", "success (ref-feasible)", "false", "collisions", "best", "beyond search", "t median",
          "t p90",
          "t median (ref-feasible)", "margin/ref median", "margin/ref p10", "planner/this time", "planner/this margin"]


def markdown_table(report: dict) -> str:
    """The table as GitHub markdown, followed by the targets and the run's parameters."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    lines += ["| " + " | ".join(r) + " |" for r in _rows(report)]
    lines += ["", *_footer(report)]
    return "\n".join(lines) + "\n"


def text_table(report: dict) -> str:
    """The table as aligned plain text, followed by the targets and the run's parameters."""
    rows = [HEADER, *_rows(report)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(HEADER))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join([*lines, "", *_footer(report)]) + "\n"


def _collisions(stats: dict) -> str:
    """``"7 (2 self)"``: collision failures, of which self-collisions (older reports: the first only)."""
    if "collision_failures" not in stats:
        return "-"
    if "self_collision_failures" not in stats:
        return str(stats["collision_failures"])
    return f"{stats['collision_failures']} ({stats['self_collision_failures']} self)"


def _footer(report: dict) -> list[str]:
    cfg = report["config"]
    lines = []
    for robot, setup in report["setups"].items():
        t = setup["targets"]
        marks = ", ".join(f"{k} {'met' if v else ('n/a' if v is None else 'MISSED')}" for k, v in t.items())
        budgets = ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in setup["sampling_budgets_s"].items())
        budgets += (" (multiples of the planner's median on the reference-feasible problems, "
                    f"{_ms(setup['budget_base_s'])})")
        lines.append(f"- {robot}: {setup['n_problems']} problems, {setup['n_reference_feasible']} reference-feasible;"
                     f" targets: {marks}; sampling budgets {budgets}; one-time build {setup['build_s']:.2f} s;"
                     f" planner solves per problem median {setup['planner_solves']['median']:g},"
                     f" p90 {setup['planner_solves']['p90']:g}"
                     + (f"; planner budget {1e3 * setup['budget_s']:.0f} ms, longest plan {_ms(setup['max_time_s'])}, "
                        f"{setup['over_budget']} over 110 % of it" if setup.get("budget_s") else "")
                     + "; references from: " + ", ".join(f"{k} {v}" for k, v in setup.get("reference_methods",
                                                                                           {}).items())
                     + (f"; {setup['stale_references']} references from other planner sources"
                        if setup.get("stale_references") else ""))
    if cfg.get("budget_cap_s") is not None:
        lines.append(f"- sampling budgets capped at {cfg['budget_cap_s']:g} s per problem")
    if len(cfg["budgets"]) > 1:
        lines.append("- the longer sampling budgets run on the reference-feasible problems only (their times too)")
    ref = cfg["reference"]
    lines.append(f"- suite seed {cfg['seed']} (params {cfg['suite_key']}), reference: the best audited margin of "
                 f"every method and of the search (plan_grasp per forced face assignment, defaults + {ref['starts']} "
                 f"random starts); total run {report['total_time_s']:.0f} s")
    if cfg.get("drake_requested") and not cfg.get("drake"):
        lines.append("- the Drake baseline did not run: pydrake is not installed (pip install 'palmgrasp[bench]')")
    return lines


def write_plots(report: dict, folder: Path) -> list[Path]:
    """Write the two PNGs into ``folder``; returns their paths.

    ``bench_success_time.png``: success rate on the reference-feasible problems and
    median time (p90 whisker, log scale) per method and setup. ``bench_margin.png``:
    per setup and method, the share of the reference-feasible problems on which the
    method's verified margin is at least ``x`` times the reference margin, against ``x``.
    """
    from ..extras import require

    require("matplotlib", "drawing the benchmark's figures").use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    robots, methods = list(report["setups"]), report["methods"]
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(robots))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    for k, m in enumerate(methods):
        stats = [report["setups"][r]["methods"][m] for r in robots]
        rates = [100 * (s["success_rate"] or 0.0) for s in stats]
        med = np.array([1e3 * (s["time_median_s"] or 0.0) for s in stats])
        p90 = np.array([1e3 * (s["time_p90_s"] or 0.0) for s in stats])
        ax1.bar(x + (k - (len(methods) - 1) / 2) * width, rates, width, label=m)
        ax2.bar(x + (k - (len(methods) - 1) / 2) * width, med, width, label=m,
                yerr=np.vstack([np.zeros_like(med), p90 - med]), capsize=3)
    for ax in (ax1, ax2):
        ax.set_xticks(x, robots)
    ax1.set_ylabel("success on reference-feasible problems [%]")
    ax1.set_ylim(0, 105)
    ax1.axhline(99, color="k", lw=0.8, ls="--")
    handles, labels = ax1.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(methods), fontsize=9)
    ax2.set_yscale("log")
    ax2.set_ylabel("time per problem [ms] (median, whisker to p90)")
    ax2.axhline(20, color="k", lw=0.8, ls="--")
    fig.suptitle("palmgrasp benchmark: success and time per method")
    fig.tight_layout(rect=(0.0, 0.06, 1.0, 1.0))
    paths = [folder / PLOTS[0], folder / PLOTS[1]]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(robots), figsize=(4.2 * max(len(robots), 1), 4), squeeze=False)
    grid = np.linspace(0.0, 1.05, 422)
    styles = ["-", "--", "-.", ":"]
    for ax, r in zip(axes[0], robots, strict=True):
        n = report["setups"][r]["n_reference_feasible"]
        for k, m in enumerate(methods):
            ratios = np.asarray(report["setups"][r]["methods"][m]["margin_ratios"])
            share = [(ratios >= x - 1e-12).sum() / n if n else 0.0 for x in grid]
            ax.plot(grid, share, color=f"C{k}", ls=styles[k % len(styles)], lw=1.6, label=m)
        ax.axvline(0.99, color="k", lw=0.8, ls="--")
        ax.set_title(f"{r} ({n} reference-feasible)")
        ax.set_xlabel("x = margin / reference margin")
        ax.set_xlim(0, 1.05)
        ax.set_ylim(0, 1.02)
        ax.legend(fontsize=7, loc="lower left")
    axes[0][0].set_ylabel("share of problems with margin >= x * reference")
    fig.suptitle("margin against the reference (at x = 0: the success rate; higher is better)")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


def _ms(value) -> str:
    return "-" if value is None else f"{1e3 * value:.1f} ms"


def _num(value, fmt: str = "{:.3f}") -> str:
    return "-" if value is None else fmt.format(value)
