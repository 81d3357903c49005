"""Graspability maps: where a robot can hold a box, over a grid of box positions (and yaws and sizes).

A map takes a *base* problem (the box's size and orientation, mu, the palm radius, the
obstacles, forced faces) and moves its box over a grid (:class:`MapGrid`): cell centres
``x_m`` x ``y_m`` at the height ``z_m``, for each of ``yaws_rad`` (a turn about the world z
axis on top of the base orientation) and each of ``sizes_m`` (the base size when none is
given). Every cell is one :class:`~planner.problem.GraspProblem` (:meth:`MapGrid.problem`),
planned with :func:`planner.batch.plan_many` on every core or a Dask cluster; each
:class:`MapCell` records the verdict, the verified margin [m] and the required friction.

The map is written as JSON (:meth:`GraspabilityMap.to_dict`), as CSV (one row per cell),
as a PNG heat map (:meth:`GraspabilityMap.save_png`, needs matplotlib: the ``batch``
extra) and as a meshcat page of the cells in the robot's workspace
(:func:`planner.viz.graspability.save_map_html`). ``palmgrasp map`` does all of it.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import math
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .box import Box
from .exceptions import InputError, PlannerError
from .grasp_plan import PlanStatus
from .jsonable import plain_json
from .problem import GraspProblem
from .transforms import make_transform, rot_z
from .validation import as_finite, as_integer, as_positive

if TYPE_CHECKING:
    from .grasp_plan import GraspPlan
    from .plan import PlannerOptions

MISSING_MATPLOTLIB = "the PNG heat map needs matplotlib: pip install 'palmgrasp[batch]'"
"""What a map says when matplotlib is missing (one line, naming the extra)."""


@dataclass(frozen=True)
class MapGrid:
    """The box placements of a map: positions on a horizontal grid, yaws and sizes.

    Attributes:
        x_m: Cell centres along the world x axis [m] (strictly increasing).
        y_m: Cell centres along the world y axis [m] (strictly increasing).
        z_m: Height of the box centre [m].
        yaws_rad: Turns about the world z axis [rad], applied on top of the base
            problem's orientation (``R = Rz(yaw) R_base``).
        sizes_m: Box sizes ``(sx, sy, sz)`` [m]; empty: the base problem's size.

    Raises:
        InputError: An empty or unsorted axis, a non-finite value, a bad size.
    """

    x_m: tuple[float, ...]
    y_m: tuple[float, ...]
    z_m: float
    yaws_rad: tuple[float, ...] = (0.0,)
    sizes_m: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaws_rad"):
            values = getattr(self, name)
            if isinstance(values, str) or not isinstance(values, Sequence | np.ndarray) or len(values) == 0:
                raise InputError(name, f"expected a non-empty sequence of numbers, got {values!r}")
            values = tuple(as_finite(v, f"{name}[{i}]") for i, v in enumerate(values))
            if name != "yaws_rad" and any(b <= a for a, b in itertools.pairwise(values)):
                raise InputError(name, f"cell centres must be strictly increasing, got {list(values)}")
            object.__setattr__(self, name, values)
        object.__setattr__(self, "z_m", as_finite(self.z_m, "z_m"))
        if isinstance(self.sizes_m, str) or not isinstance(self.sizes_m, Sequence):
            raise InputError("sizes_m", f"expected a sequence of (sx, sy, sz) sizes, got {self.sizes_m!r}")
        object.__setattr__(self, "sizes_m", tuple(Box(s).size for s in self.sizes_m))

    @classmethod
    def square(cls, centre_m: Sequence[float], half_width_m: float, n: int, *, yaws_rad: Sequence[float] = (0.0,),
               sizes_m: Sequence[Sequence[float]] = ()) -> MapGrid:
        """``n`` x ``n`` cells over the square of half width ``half_width_m`` [m] about ``centre_m`` (x, y, z)."""
        n = as_integer(n, "grid", minimum=1)
        h = as_positive(half_width_m, "half_width_m", unit="m")
        cx, cy, cz = (as_finite(v, f"centre_m[{i}]") for i, v in enumerate(centre_m))
        return cls.spans((cx - h, cx + h), (cy - h, cy + h), cz, n, n, yaws_rad=yaws_rad, sizes_m=sizes_m)

    @classmethod
    def spans(cls, x_range_m: Sequence[float], y_range_m: Sequence[float], z_m: float, nx: int, ny: int, *,
              yaws_rad: Sequence[float] = (0.0,), sizes_m: Sequence[Sequence[float]] = ()) -> MapGrid:
        """``nx`` x ``ny`` cell centres spaced evenly from the first to the last value of each range
        (a single cell sits at the middle of its range)."""
        axes = []
        for name, span, n in (("x_range_m", x_range_m, nx), ("y_range_m", y_range_m, ny)):
            n = as_integer(n, "grid", minimum=1)
            if isinstance(span, str) or not isinstance(span, Sequence | np.ndarray) or len(span) != 2:
                raise InputError(name, f"expected (min, max) [m], got {span!r}")
            lo, hi = (as_finite(v, f"{name}[{i}]") for i, v in enumerate(span))
            if not lo < hi:
                raise InputError(name, f"expected (min, max) with min < max, got {list(span)}")
            axes.append(tuple(np.linspace(lo, hi, n).tolist()) if n > 1 else (0.5 * (lo + hi),))
        return cls(axes[0], axes[1], z_m, tuple(yaws_rad), tuple(tuple(s) for s in sizes_m))

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """``(sizes, yaws, nx, ny)``; a grid without sizes counts one (the base size)."""
        return max(len(self.sizes_m), 1), len(self.yaws_rad), len(self.x_m), len(self.y_m)

    @property
    def pitch_m(self) -> tuple[float, float]:
        """Spacing of the cells along x and y [m] (their smallest gap; 0.1 m for a single cell)."""
        return tuple(float(np.min(np.diff(v))) if len(v) > 1 else 0.1 for v in (self.x_m, self.y_m))

    def indices(self) -> Iterator[tuple[int, int, int, int]]:
        """Every cell's ``(size, yaw, ix, iy)`` index, in the map's order (the last varies fastest)."""
        return iter(np.ndindex(*self.shape))

    def problem(self, base: GraspProblem, index: tuple[int, int, int, int]) -> GraspProblem:
        """The problem of one cell: ``base`` with its box moved, turned and resized; named after the cell."""
        k, j, ix, iy = index
        size = self.sizes_m[k] if self.sizes_m else base.box.size
        R = rot_z(self.yaws_rad[j]) @ base.box.pose[:3, :3]
        box = Box(size, make_transform(R, (self.x_m[ix], self.y_m[iy], self.z_m)))
        return dataclasses.replace(base, box=box, name=f"{base.name or 'map'}[{k},{j},{ix},{iy}]", expect={})

    def problems(self, base: GraspProblem) -> Iterator[GraspProblem]:
        """Every cell's problem, in the map's order."""
        return (self.problem(base, index) for index in self.indices())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"x_m": list(self.x_m), "y_m": list(self.y_m), "z_m": self.z_m, "yaws_rad": list(self.yaws_rad),
                "sizes_m": [list(s) for s in self.sizes_m], "shape": list(self.shape)}


@dataclass(frozen=True)
class MapCell:
    """One cell of a map: where the box was and what the planner made of it.

    Attributes:
        index: ``(size, yaw, ix, iy)`` in the grid.
        position_m: Box centre ``(x, y, z)`` [m].
        yaw_rad: The cell's yaw on top of the base orientation [rad].
        size_m: Box size [m].
        status: The plan's verdict (:class:`~planner.grasp_plan.PlanStatus`; a string naming
            one is taken).
        margin_m: Exact closure margin of the verified grasp [m]; None unless verified.
        required_friction: Smallest mu for which the verified palm poses hold; None unless verified.
        faces: Face of each arm of the verified grasp (empty unless verified).
        reason: Why there is no verified grasp ("" when verified).
        time_s: Planning time of the cell [s].
    """

    index: tuple[int, int, int, int]
    position_m: tuple[float, float, float]
    yaw_rad: float
    size_m: tuple[float, float, float]
    status: PlanStatus
    margin_m: float | None
    required_friction: float | None
    faces: dict[str, str]
    reason: str
    time_s: float

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "status", PlanStatus(self.status))
        except ValueError as e:
            raise InputError("status", f"expected one of {[str(s) for s in PlanStatus]}, got {self.status!r}") from e
        if (self.margin_m is not None) != self.verified:
            raise InputError("margin_m", f"a {self.status} cell has {'no' if self.verified else 'a'} margin")

    @property
    def verified(self) -> bool:
        """Whether the planner verified a grasp here."""
        return self.status is PlanStatus.VERIFIED

    @classmethod
    def from_plan(cls, index: tuple[int, int, int, int], yaw_rad: float, plan: GraspPlan) -> MapCell:
        """The cell of ``plan`` (made from the cell's problem)."""
        ok = plan.success
        return cls(index=tuple(int(i) for i in index), position_m=tuple(float(v) for v in plan.problem.box.pose[:3, 3]),
                   yaw_rad=float(yaw_rad), size_m=plan.problem.box.size, status=plan.status,
                   margin_m=float(plan.margin) if ok else None,
                   required_friction=plain_json(plan.required_friction) if ok else None,
                   faces=dict(plan.faces) if ok else {}, reason=plan.reason, time_s=float(plan.time_s))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types."""
        return {"index": list(self.index), "position_m": list(self.position_m), "yaw_rad": self.yaw_rad,
                "size_m": list(self.size_m), "status": str(self.status), "verified": self.verified,
                "margin_m": self.margin_m, "required_friction": self.required_friction, "faces": dict(self.faces),
                "reason": self.reason, "time_s": self.time_s}


CSV_COLUMNS = ("size_index", "yaw_index", "ix", "iy", "x_m", "y_m", "z_m", "yaw_rad", "size_x_m", "size_y_m",
               "size_z_m", "status", "verified", "margin_m", "required_friction", "faces", "reason", "time_s")
"""The columns of :meth:`GraspabilityMap.to_csv`, one row per cell."""


@dataclass(frozen=True)
class GraspabilityMap:
    """A computed map: the base problem, the grid, and one :class:`MapCell` per cell in grid order.

    Attributes:
        robot: Where the robot came from (a built-in setup name or a setup file path).
        base: The base problem (its box is moved over the grid).
        grid: The grid.
        cells: The cells, in the order of :meth:`MapGrid.indices`.
        time_s: Wall time of the whole map [s].
        workers: What planned it (``"4 processes"``, ``"dask tcp://..."``), for the record.
    """

    robot: str
    base: GraspProblem
    grid: MapGrid
    cells: tuple[MapCell, ...]
    time_s: float
    workers: str = ""

    @property
    def verified(self) -> int:
        """How many cells hold a verified grasp."""
        return sum(c.verified for c in self.cells)

    def cell(self, index: tuple[int, int, int, int]) -> MapCell:
        """The cell at ``(size, yaw, ix, iy)``."""
        return self.cells[int(np.ravel_multi_index(tuple(index), self.grid.shape))]

    def values(self, what: str) -> np.ndarray:
        """``"margin_m"``, ``"required_friction"`` or ``"verified"`` of every cell, shaped as the grid
        (``(sizes, yaws, nx, ny)``); NaN where a cell has none."""
        if what not in ("margin_m", "required_friction", "verified"):
            raise InputError("what", f"must be 'margin_m', 'required_friction' or 'verified', got {what!r}")
        flat = [float(getattr(c, what)) if getattr(c, what) is not None else math.nan for c in self.cells]
        return np.array(flat).reshape(self.grid.shape)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types: the robot, the base problem, the grid, the counts and every cell."""
        return {"robot": self.robot, "base_problem": self.base.to_dict(), "grid": self.grid.to_dict(),
                "cells_total": len(self.cells), "cells_verified": self.verified, "time_s": self.time_s,
                "workers": self.workers, "cells": [c.to_dict() for c in self.cells]}

    def to_json(self) -> str:
        """The map as a JSON document (:meth:`to_dict`); floats exactly (shortest round-trip form)."""
        return json.dumps(self.to_dict(), indent=1) + "\n"

    def to_csv(self) -> str:
        """One row per cell (:data:`CSV_COLUMNS`); floats exactly, missing values empty."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for c in self.cells:
            faces = " ".join(f"{arm}:{face}" for arm, face in c.faces.items())
            writer.writerow([*c.index, *map(repr, c.position_m), repr(c.yaw_rad), *map(repr, c.size_m), str(c.status),
                             int(c.verified), _csv_number(c.margin_m), _csv_number(c.required_friction), faces,
                             c.reason, repr(c.time_s)])
        return out.getvalue()

    def save_png(self, path: str | os.PathLike) -> None:
        """Draw the heat maps (per size and yaw: the margin and the required friction of the
        verified cells; grey: no grasp, a cross where the planner solved and nothing verified)
        and write them as a PNG.

        Raises:
            InputError: The folder of ``path`` does not exist.
            PlannerError: matplotlib is missing (:data:`MISSING_MATPLOTLIB`).
        """
        path = _writable(path)
        try:
            from matplotlib import colormaps
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as e:
            raise PlannerError(MISSING_MATPLOTLIB) from e
        n_sizes, n_yaws = self.grid.shape[:2]
        layers = [(k, j) for k in range(n_sizes) for j in range(n_yaws)]
        fig = Figure(figsize=(10, 4.3 * len(layers)), layout="constrained")
        FigureCanvasAgg(fig)
        margin, friction = self.values("margin_m"), self.values("required_friction")
        # Fixed scales: 0 to the largest margin of the map, 0 to the friction the problem has.
        top_margin_mm = 1e3 * float(np.nanmax(margin)) if self.verified else 1.0
        unsolved = np.array([c.status is PlanStatus.NOT_VERIFIED for c in self.cells]).reshape(self.grid.shape)
        px, py = self.grid.pitch_m
        extent = (self.grid.x_m[0] - px / 2, self.grid.x_m[-1] + px / 2, self.grid.y_m[0] - py / 2,
                  self.grid.y_m[-1] + py / 2)
        axes = fig.subplots(len(layers), 2, squeeze=False)
        for row, (k, j) in enumerate(layers):
            size = self.grid.sizes_m[k] if self.grid.sizes_m else self.base.box.size
            where = f"box {' x '.join(f'{s:.2f}' for s in size)} m, yaw {self.grid.yaws_rad[j]:+.2f} rad"
            panels = ((axes[row][0], 1e3 * margin[k, j], "closure margin [mm]", "viridis", top_margin_mm),
                      (axes[row][1], friction[k, j], f"required friction [1] (mu = {self.base.mu:g})", "magma_r",
                       self.base.mu))
            for ax, values, title, cmap, vmax in panels:
                image = ax.imshow(np.ma.masked_invalid(values.T), origin="lower", extent=extent,
                                  cmap=colormaps[cmap].with_extremes(bad="#d9d9d9"), interpolation="nearest",
                                  vmin=0.0, vmax=vmax)
                failed = np.argwhere(unsolved[k, j])
                if len(failed):
                    ax.plot(np.asarray(self.grid.x_m)[failed[:, 0]], np.asarray(self.grid.y_m)[failed[:, 1]], "x",
                            color="#7f7f7f", markersize=4)
                ax.set_title(f"{title}\n{where}", fontsize=9)
                ax.set_xlabel("box x [m]")
                ax.set_ylabel("box y [m]")
                ax.set_aspect("equal")
                fig.colorbar(image, ax=ax, shrink=0.85)
        fig.suptitle(f"graspability of {self.robot} at z = {self.grid.z_m:.3f} m: {self.verified}/{len(self.cells)} "
                     "cells verified (grey: none; x: solved, not verified)", fontsize=10)
        fig.savefig(path, dpi=90)

    def write(self, folder: str | os.PathLike, *, png: bool = True) -> dict[str, Path]:
        """Write ``map.json`` and ``map.csv`` (and ``map.png`` with ``png``) into ``folder`` (created).

        Returns:
            The paths written, by kind (``"json"``, ``"csv"``, ``"png"``).

        Raises:
            PlannerError: matplotlib is missing (after the JSON and CSV are written).
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        out = {"json": folder / "map.json", "csv": folder / "map.csv"}
        out["json"].write_text(self.to_json())
        out["csv"].write_text(self.to_csv())
        if png:
            self.save_png(folder / "map.png")
            out["png"] = folder / "map.png"
        return out


def _csv_number(value: float | None) -> str:
    return "" if value is None else repr(float(value))


def _writable(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("path", f"folder {str(path.parent)!r} does not exist")
    return path


def graspability_map(base: GraspProblem, grid: MapGrid, robot: Any = None, *, executor: Any = None,
                     workers: int | None = None, options: PlannerOptions | None = None,
                     progress: bool = True) -> GraspabilityMap:
    """Plan every cell of ``grid`` for the ``base`` problem (see the module docstring).

    Args:
        base: The base problem.
        grid: The grid.
        robot: A built-in setup name, a setup file path or a loaded model; None: ``base.robot``.
        executor: As for :func:`planner.batch.plan_many` (None: a process pool of ``workers``).
        workers: Processes of the default pool (default: every CPU).
        options: Planner options.
        progress: Draw a progress bar on stderr.

    Raises:
        InputError: ``base`` is not a problem, or names no robot and ``robot`` is None.
        RobotError: Unknown robot.
        BatchError: Planning a cell raised.
    """
    from .batch import plan_many, robot_source

    if not isinstance(base, GraspProblem):
        raise InputError("base", f"expected a planner.GraspProblem, got {type(base).__name__}")
    if not isinstance(grid, MapGrid):
        raise InputError("grid", f"expected a planner.graspability.MapGrid, got {type(grid).__name__}")
    robot = robot if robot is not None else base.robot
    if robot is None:
        raise InputError("robot", "missing: give a robot or a base problem that names one")
    source = robot_source(robot)
    t0 = time.perf_counter()
    indices = list(grid.indices())
    plans = plan_many(list(grid.problems(base)), source, executor, options=options, workers=workers, progress=progress)
    cells = tuple(MapCell.from_plan(index, grid.yaws_rad[index[1]], plan)
                  for index, plan in zip(indices, plans, strict=True))
    return GraspabilityMap(robot=source, base=base, grid=grid, cells=cells, time_s=time.perf_counter() - t0,
                           workers=_describe_executor(executor, workers))


def _describe_executor(executor: Any, workers: int | None) -> str:
    if executor is None:
        from .batch import default_workers

        return f"{workers or default_workers()} processes"
    address = getattr(getattr(executor, "scheduler", None), "address", None)
    return f"dask {address}" if address else type(executor).__name__
