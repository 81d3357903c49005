"""Tests of planner.viz.graspability: a map's tiles (where, how big, which colour), its hidden
layers, the whole scene, and the saved page, drawn into a recording window (the ``rec``
fixture) or a real owned server (its process gone afterwards). The page in a real Chromium is
tested with the Baxter map in tests/test_graspability.py."""

from __future__ import annotations

import pytest
from batch_helpers import synthetic_map
from palm_scenes import geometry, mesh_matrix, pid_gone

from planner.exceptions import InputError
from planner.graspability import MapGrid
from planner.viz import RED
from planner.viz.graspability import (
    MAP_PATH,
    NO_CANDIDATE_COLOUR,
    TILE_FILL,
    cell_colour,
    draw_map,
    save_map_html,
    show_map,
)

DARK_GREEN, PALE_GREEN = 0x006D2C, 0xC7E9C0


def test_tiles_sit_on_their_cells_in_their_verdicts_colour(rec):
    vis, window = rec
    m = synthetic_map()
    paths = draw_map(vis, m)
    assert paths == [f"{MAP_PATH}/s0_y0/{ix}_{iy}" for ix in (0, 1) for iy in (0, 1)]
    objects, transforms = window.objects(), window.transforms()
    for path, cell in zip(paths, m.cells, strict=True):
        T = transforms[f"/meshcat/{path}"]
        assert T[:3, 3].tolist() == list(cell.position_m)
        obj = objects[f"/meshcat/{path}"]
        assert geometry(obj)["width"] == pytest.approx(TILE_FILL * 0.2)  # the pitch is 0.2 m both ways
        assert obj["materials"][0]["color"] == cell_colour(cell, 0.02)
        assert mesh_matrix(obj)[:3, :3].tolist() == [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    colours = [objects[f"/meshcat/{p}"]["materials"][0]["color"] for p in paths]
    assert colours[:3] == [DARK_GREEN, RED, NO_CANDIDATE_COLOUR]  # margin 0.02 is the map's best
    assert colours[3] == 0x64AB76  # margin 0.01: half-way from pale (C7E9C0) to dark (006D2C) green
    assert cell_colour(m.cells[0], 0.0) == DARK_GREEN
    assert cell_colour(type(m.cells[0])(**{**m.cells[0].__dict__, "margin_m": 0.0}), 0.02) == PALE_GREEN


def test_layers_after_the_first_are_hidden(rec):
    vis, window = rec
    m = synthetic_map()
    grid = MapGrid(m.grid.x_m, m.grid.y_m, m.grid.z_m, yaws_rad=(0.0, 0.5))
    cells = m.cells + tuple(type(c)(**{**c.__dict__, "index": (0, 1, *c.index[2:])}) for c in m.cells)
    draw_map(vis, type(m)(**{**m.__dict__, "grid": grid, "cells": cells}))
    hidden = [c["path"] for c in window.commands if c["type"] == "set_property" and c["property"] == "visible"]
    assert hidden == [f"/meshcat/{MAP_PATH}/s0_y1"]


def test_show_map_scene_without_robot(rec):
    vis, window = rec
    scene = show_map(synthetic_map(), vis, meshes="none")
    assert scene.server is None and scene.robot is None and scene.drawing is None
    assert window.commands[0]["path"] == "/Cameras/default/rotated/<object>"  # framed before anything is drawn
    assert window.commands[1] == {"type": "delete", "path": "/meshcat/palmgrasp"}
    box = window.transforms()["/meshcat/palmgrasp/box"]
    assert box[:3, 3].tolist() == [0.7, 0.1, 0.2]  # the middle cell of a 2 x 2 grid: (1, 1)
    label = window.objects()["/meshcat/palmgrasp/label"]
    assert label["textures"][0]["text"] == "graspability: 2/4 cells verified"
    with pytest.raises(InputError, match="GraspabilityMap"):
        draw_map(vis, synthetic_map().cells)


def test_save_map_html_stops_its_server(tmp_path, monkeypatch):
    from planner.viz import export

    started = []
    real = export.ViewerServer

    class Recorded(real):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            started.append(self.pid)

    monkeypatch.setattr(export, "ViewerServer", Recorded)
    size = save_map_html(synthetic_map(), tmp_path / "map.html", meshes="none")
    assert size == (tmp_path / "map.html").stat().st_size > 500_000
    assert "palmgrasp" in (tmp_path / "map.html").read_text()
    assert len(started) == 1 and pid_gone(started[0])
