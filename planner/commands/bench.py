"""``palmgrasp bench``: the benchmark suite, every method side by side (see :mod:`planner.benchmarks.runner`).

Prints the table (also written as ``bench.md``), writes ``bench.json`` and two PNGs to
``--out``. Exit status 0 when the run completed (whether or not the targets were met:
the table says), 2 for bad options or without matplotlib (``pip install 'palmgrasp[plots]'``:
said in one line before anything runs).
"""

from __future__ import annotations

import argparse

HELP = "benchmark the planner against the antipodal and sampling baselines on a generated suite"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp bench``."""
    from ..benchmarks.runner import add_arguments as bench_arguments

    bench_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its table; returns 0."""
    from ..benchmarks.report import text_table
    from ..benchmarks.runner import config_from_args, run_bench
    from ..extras import require

    config = config_from_args(args)
    require("matplotlib", "palmgrasp bench (its figures)")  # before the run, not after it
    report = run_bench(config)
    print(text_table(report))
    print(f"wrote {config.out / 'bench.json'}, {config.out / 'bench.md'} and the plots in {config.out}")
    return 0
