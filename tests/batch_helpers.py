"""Helpers of the batch and map tests: exact plan records, a worker hook that kills its process, a map made by hand.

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


def synthetic_map(statuses=("verified", "not verified", "no candidate", "verified"), margins=(0.02, None, None, 0.01)):
    """A 2 x 2 map over x, y in [0.5, 0.7] x [-0.1, 0.1] at z 0.2, built by hand (no planning):
    one cell per status, in grid order (ix, iy) = (0, 0), (0, 1), (1, 0), (1, 1)."""
    from planner.box import Box
    from planner.graspability import GraspabilityMap, MapCell, MapGrid
    from planner.problem import GraspProblem

    grid = MapGrid.spans((0.5, 0.7), (-0.1, 0.1), 0.2, 2, 2)
    base = GraspProblem(box=Box((0.3, 0.3, 0.3)), mu=0.5, palm_radius=0.06, robot="baxter", name="synthetic")
    cells = []
    for k, (index, status, margin) in enumerate(zip(grid.indices(), statuses, margins, strict=True)):
        _, _, ix, iy = index
        cells.append(MapCell(index=index, position_m=(grid.x_m[ix], grid.y_m[iy], grid.z_m), yaw_rad=0.0,
                             size_m=base.box.size, status=status, margin_m=margin,
                             required_friction=None if margin is None else 0.3 + 0.01 * k,
                             faces={"left": "+y", "right": "-y"} if margin is not None else {},
                             reason="" if margin is not None else f"{status}: why", time_s=0.01))
    return GraspabilityMap(robot="baxter", base=base, grid=grid, cells=tuple(cells), time_s=0.1, workers="test")


def worker_planner_ids() -> list[tuple[str, int]]:
    """In a worker: the robot and ``id`` of every planner it holds."""
    from planner import batch

    return [(robot, id(planner)) for (robot, _), planner in batch._WORKER_PLANNERS.items()]
