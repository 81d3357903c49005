"""Helpers of the batch tests: exact plan records, and a worker hook that kills its process.

A worker of a spawned pool imports this module by name (the pool's initializer and the
tasks are pickled by reference; the tests folder is on the workers' ``sys.path``, which
a spawned process copies from its parent).
"""

from __future__ import annotations

import os


def exact(value):
    """``value`` with every float as ``float.hex`` (so -0.0 != 0.0 and equality is bit for bit)."""
    if isinstance(value, float):
        return value.hex()
    if isinstance(value, dict):
        return {k: exact(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [exact(v) for v in value]
    return value


def record(plan) -> dict:
    """Everything a plan says (``to_dict()``), bit for bit, but the times it took."""
    d = plan.to_dict()
    d.pop("time_s")
    if d["solver"] is not None:
        d["solver"].pop("time_s")
    return exact(d)


def die_on(name: str) -> None:
    """Pool initializer: the worker's process exits at once (as a crash would) when it
    reaches the problem called ``name``; other problems are planned as usual."""
    from planner import batch

    plan_one = batch._plan_one

    def dying(robot_key, options_blob, problem_blob):
        if batch.loads(problem_blob).name == name:
            os._exit(70)
        return plan_one(robot_key, options_blob, problem_blob)

    batch._plan_one = dying
