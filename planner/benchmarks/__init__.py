"""Benchmarks, runnable as ``python -m planner.benchmarks.<name>``.

Each prints medians and ratios against a baseline measured in the same process.
"""
