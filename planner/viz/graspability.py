"""A graspability map in meshcat: one tile per cell at the box positions, in the robot's workspace.

Each cell of a :class:`planner.graspability.GraspabilityMap` is a thin square tile
centred on the cell's box position (the tile is :data:`TILE_FILL` of the cell pitch wide,
:data:`TILE_THICKNESS_M` thick), coloured by its verdict: green for a verified grasp
(darker the larger the margin, relative to the map's largest), red where the planner
solved and nothing verified, grey where every face pair was refused before any solve.
The robot stands at its rest posture, and the base box is drawn (translucent) at the
middle cell of the first layer, for scale. Scene paths::

    palmgrasp/map/<layer>/<ix>_<iy>   a cell's tile at (x, y, z) of its box centre
    palmgrasp/box                     the base box at the middle cell
    palmgrasp/robot/...               the robot at rest
    palmgrasp/label                   "<verified>/<cells> cells verified"

A layer is one size and yaw, named ``s<size>_y<yaw>`` (``s0_y0`` for a map of one
position grid); only the first is visible when the page opens (the others can be shown
from meshcat's scene tree controls).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..box import Box
from ..exceptions import InputError
from ..transforms import make_transform, rot_z
from .export import write_html
from .label import draw_label
from .paths import ROOT
from .primitives import GREEN, RED, draw_box, draw_robot
from .scene import HTML_MESHES, LABEL_WIDTH_M, Framing, Scene, begin_scene, open_visualizer
from .server import serve_until_interrupted

if TYPE_CHECKING:
    from ..graspability import GraspabilityMap, MapCell

MAP_PATH = f"{ROOT}/map"
"""Scene node of the map's tiles (one child per layer)."""

NO_CANDIDATE_COLOUR = 0x9E9E9E
"""A cell whose face pairs were all refused before any solve (grey)."""
NOT_VERIFIED_COLOUR = RED
"""A cell where the planner solved and no posture verified."""
TILE_FILL = 0.9
"""Tile width as a fraction of the cell pitch."""
TILE_THICKNESS_M = 0.004
TILE_OPACITY = 0.85

_PALE_GREEN = np.array([0xC7, 0xE9, 0xC0], dtype=float)
_DARK_GREEN = np.array([0x00, 0x6D, 0x2C], dtype=float)


def layer_name(size_index: int, yaw_index: int) -> str:
    """The scene name of the layer of one size and yaw."""
    return f"s{size_index}_y{yaw_index}"


def tile_path(cell: MapCell) -> str:
    """Where a cell's tile is drawn."""
    k, j, ix, iy = cell.index
    return f"{MAP_PATH}/{layer_name(k, j)}/{ix}_{iy}"


def cell_colour(cell: MapCell, best_margin_m: float) -> int:
    """The tile colour of ``cell`` (0xRRGGBB): green shaded by ``margin / best_margin_m``, red or grey."""
    if cell.verified:
        t = min(max(cell.margin_m / best_margin_m, 0.0), 1.0) if best_margin_m > 0 else 1.0
        r, g, b = np.rint(_PALE_GREEN + t * (_DARK_GREEN - _PALE_GREEN)).astype(int)
        return int(r) << 16 | int(g) << 8 | int(b)
    from ..grasp_plan import PlanStatus

    return NOT_VERIFIED_COLOUR if cell.status is PlanStatus.NOT_VERIFIED else NO_CANDIDATE_COLOUR


def draw_map(vis: Any, grasp_map: GraspabilityMap) -> list[str]:
    """Draw every cell's tile (:func:`tile_path`, :func:`cell_colour`); layers after the first hidden.

    Returns:
        The tile paths, in the map's cell order.
    """
    from ..graspability import GraspabilityMap

    if not isinstance(grasp_map, GraspabilityMap):
        raise InputError("grasp_map", f"expected a planner.graspability.GraspabilityMap, got "
                                      f"{type(grasp_map).__name__}")
    px, py = grasp_map.grid.pitch_m
    tile = (TILE_FILL * px, TILE_FILL * py, TILE_THICKNESS_M)
    margins = [c.margin_m for c in grasp_map.cells if c.verified]
    best = max(margins) if margins else 0.0
    paths = []
    for cell in grasp_map.cells:
        path = tile_path(cell)
        draw_box(vis, Box(tile, make_transform(None, cell.position_m)), colour=cell_colour(cell, best),
                 opacity=TILE_OPACITY, path=path)
        paths.append(path)
    n_sizes, n_yaws = grasp_map.grid.shape[:2]
    for k in range(n_sizes):
        for j in range(n_yaws):
            if (k, j) != (0, 0):
                vis[f"{MAP_PATH}/{layer_name(k, j)}"].set_property("visible", False)
    return paths


def show_map(grasp_map: GraspabilityMap, vis: Any = None, *, meshes: str = HTML_MESHES, robot_model: Any = None,
             port: int | None = None) -> Scene:
    """Show the map's tiles, the robot at rest and the base box (see the module docstring).

    Args:
        grasp_map: The map.
        vis: A ``meshcat.Visualizer`` to draw into; None starts an owned server.
        meshes: Robot geometry: ``"visual"``, ``"collision"`` (default: a light page) or ``"none"``.
        robot_model: The map's robot loaded with its meshes (default: ``load_robot(grasp_map.robot,
            visuals=True)`` when ``meshes`` is not ``"none"``).
        port: Web port of a new server (None: a free one).

    Returns:
        :class:`planner.viz.scene.Scene` (no grasp drawing; ``scene.robot`` is the robot's visualizer).
    """
    if meshes != "none" and robot_model is None:
        from ..robot_model import load_robot

        robot_model = load_robot(grasp_map.robot, visuals=True)
    grid = grasp_map.grid
    middle = grasp_map.cell((0, 0, len(grid.x_m) // 2, len(grid.y_m) // 2))
    base = grasp_map.base.box
    R = rot_z(grid.yaws_rad[0]) @ base.pose[:3, :3]
    box = Box(middle.size_m, make_transform(R, middle.position_m))
    corners = np.array([[grid.x_m[i], grid.y_m[j], grid.z_m] for i in (0, -1) for j in (0, -1)])
    top = corners.mean(axis=0) + np.array([0.0, 0.0, 0.5 * max(middle.size_m) + 0.25])
    framing = Framing()
    framing.add(corners, np.zeros(3))  # the grid and the robot's base
    framing.add_box(box)
    framing.add_label(top, LABEL_WIDTH_M, detail=True)
    if meshes != "none":
        framing.add_arms(robot_model, robot_model.rest)
    vis, server = open_visualizer(vis, port)
    try:
        begin_scene(vis, framing)
        draw_map(vis, grasp_map)
        draw_box(vis, box)
        robot = None
        if meshes != "none":
            robot = draw_robot(vis, robot_model, robot_model.rest, meshes=meshes)
        draw_label(vis, f"graspability: {grasp_map.verified}/{len(grasp_map.cells)} cells verified", top,
                   colour=GREEN, detail=f"{grasp_map.robot}, box centres at z = {grid.z_m:.3f} m")
        framing.apply(vis)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return Scene(visualizer=vis, drawing=None, server=server, robot=robot)


def save_map_html(grasp_map: GraspabilityMap, path: str | Path, *, meshes: str = HTML_MESHES,
                  robot_model: Any = None) -> int:
    """Write the map's self-contained page (opens from disk, offline); returns its size [bytes]."""
    return write_html(lambda vis: show_map(grasp_map, vis, meshes=meshes, robot_model=robot_model), path)


def view_map(grasp_map: GraspabilityMap, *, port: int | None = None, meshes: str = HTML_MESHES,
             announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """Serve the map's scene until Ctrl-C, then stop the server (as ``palmgrasp plan --view``)."""
    return serve_until_interrupted(lambda vis: show_map(grasp_map, vis, meshes=meshes), port=port,
                                   announce=announce, **kwargs)
