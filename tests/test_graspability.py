"""Graspability maps: `palmgrasp map` on Baxter over a 10 x 10 grid (2 worker processes) writes the
JSON, the CSV, the PNG and the meshcat page, and its cells agree with single plan_grasp calls; the
grid's cell problems; the files' contents; the page in a real headless Chromium; bad input.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import sys

import numpy as np
import pytest
from batch_helpers import synthetic_map

from planner import InputError, PlannerError, graspability_map, load_problem, plan_grasp
from planner.box import Box
from planner.cli import main
from planner.graspability import CSV_COLUMNS, MISSING_MATPLOTLIB, MapGrid
from planner.transforms import make_transform, rot_x, rot_z

GRID = ["--grid", "10", "--x", "0.25", "0.8", "--y", "-0.35", "0.35"]
"""In front of Baxter: cells inside its torso (refused before any solve), verified ones, a few
that IPOPT cannot solve (each costs seconds; the default half width of 0.5 m has many)."""


@pytest.fixture(scope="module")
def baxter_map(tmp_path_factory):
    out = tmp_path_factory.mktemp("baxter-map")
    code = main(["map", "baxter", *GRID, "--workers", "2", "--out", str(out), "--quiet"])
    return code, out, json.loads((out / "map.json").read_text())


def test_baxter_map_writes_json_csv_png_and_page(baxter_map, capsys):
    code, out, data = baxter_map
    assert code == 0
    assert data["robot"] == "baxter" and data["cells_total"] == 100 == len(data["cells"])
    assert data["grid"]["shape"] == [1, 1, 10, 10]
    assert data["grid"]["x_m"][0] == 0.25 and data["grid"]["x_m"][-1] == 0.8
    statuses = {c["status"] for c in data["cells"]}
    assert {"verified", "no candidate"} <= statuses  # the map shows where a grasp is and where none is
    assert data["cells_verified"] == sum(c["verified"] for c in data["cells"])
    rows = list(csv.DictReader(io.StringIO((out / "map.csv").read_text())))
    assert list(rows[0]) == list(CSV_COLUMNS) and len(rows) == 100
    for row, cell in zip(rows, data["cells"], strict=True):
        assert [int(row[k]) for k in ("size_index", "yaw_index", "ix", "iy")] == cell["index"]
        assert [float(row[k]) for k in ("x_m", "y_m", "z_m")] == cell["position_m"]
        assert row["status"] == cell["status"]
        assert (float(row["margin_m"]) if row["margin_m"] else None) == cell["margin_m"]
    from PIL import Image

    with Image.open(out / "map.png") as png:
        assert png.format == "PNG" and png.width > 500 and png.height > 300
    assert (out / "map.html").stat().st_size > 500_000


def test_map_cells_agree_with_single_plan_grasp_calls(baxter_map):
    """A sample of cells (fixed seed, at least one of each verdict), each planned again by
    plan_grasp from a box built here: the same verdict, faces, margin and required friction."""
    _, _, data = baxter_map
    base = data["base_problem"]
    rng = np.random.default_rng(16)
    by_status: dict[str, list[dict]] = {}
    for cell in data["cells"]:
        by_status.setdefault(cell["status"], []).append(cell)
    wanted = {"verified": 4, "no candidate": 2, "not verified": 1}  # a failed solve costs seconds
    sample = [c for status, cells in by_status.items()
              for c in rng.choice(cells, size=min(wanted[status], len(cells)), replace=False)]
    assert len(sample) >= 6
    for cell in sample:
        box = Box(tuple(cell["size_m"]), make_transform(rot_z(cell["yaw_rad"]), cell["position_m"]))
        plan = plan_grasp(box, "baxter", mu=base["mu"], palm_radius=base["palm_radius_m"])
        assert str(plan.status) == cell["status"], cell["index"]
        if plan.success:
            assert (plan.margin, plan.required_friction, plan.faces) == (
                cell["margin_m"], cell["required_friction"], cell["faces"])
        else:
            assert cell["margin_m"] is None and cell["reason"] == plan.reason


@pytest.mark.browser
def test_map_page_in_chromium(baxter_map, page):
    """The saved page opens from disk with nothing fetched; every tile is at its cell's box
    position (1 mm) in its verdict's colour, the robot and the label are there and drawn."""
    from browser import RequestLog, changed_pixels, read_scene, set_visible

    from planner.viz.graspability import NO_CANDIDATE_COLOUR, NOT_VERIFIED_COLOUR

    _, out, data = baxter_map
    log = RequestLog(page)
    page.goto((out / "map.html").as_uri())
    tiles = {f"meshcat/palmgrasp/map/s0_y0/{c['index'][2]}_{c['index'][3]}": c for c in data["cells"]}
    found = read_scene(page, [*tiles, "meshcat/palmgrasp/label", "meshcat/palmgrasp/box"], timeout_s=60.0)
    for path, cell in tiles.items():
        np.testing.assert_allclose(found[path]["T"][:3, 3], cell["position_m"], atol=1e-3, err_msg=path)
        colour = found[path]["colour"]
        r, g, b = colour >> 16, (colour >> 8) & 0xFF, colour & 0xFF
        if cell["verified"]:
            assert g > r and g > b, (path, hex(colour))
        else:
            assert colour == (NOT_VERIFIED_COLOUR if cell["status"] == "not verified" else NO_CANDIDATE_COLOUR)
    assert found["meshcat/palmgrasp/label"]["type"] == "Sprite"
    assert page.evaluate("() => Object.keys(window.viewer.scene_tree.children.meshcat.children.palmgrasp"
                         ".children.robot.children).length") > 0
    shot = page.screenshot()
    set_visible(page, "meshcat/palmgrasp/map", False)
    bare = page.screenshot()
    assert changed_pixels(shot, bare) > 0.01 * 800 * 600
    assert not log.outside(allowed_hosts=()), log.outside(allowed_hosts=())


def test_cell_problem_moves_turns_and_resizes_the_base_box():
    base = load_problem("baxter_elbow_obstacle")
    base_R = make_transform(rot_x(0.3))[:3, :3]
    base = dataclasses.replace(base, box=Box(base.box.size, make_transform(base_R, (0.7, 0.0, 0.1))))
    grid = MapGrid.spans((0.5, 0.9), (-0.2, 0.2), 0.25, 3, 5, yaws_rad=(0.0, 0.5), sizes_m=[(0.2, 0.3, 0.4)])
    assert grid.shape == (1, 2, 3, 5) and grid.x_m == (0.5, 0.7, 0.9) and grid.pitch_m == pytest.approx((0.2, 0.1))
    problem = grid.problem(base, (0, 1, 2, 4))
    np.testing.assert_array_equal(problem.box.pose[:3, 3], [0.9, 0.2, 0.25])
    np.testing.assert_allclose(problem.box.pose[:3, :3], rot_z(0.5) @ base_R, atol=1e-15)
    assert problem.box.size == (0.2, 0.3, 0.4)
    assert problem.name == "baxter_elbow_obstacle[0,1,2,4]" and not problem.expect
    assert (problem.obstacles, problem.mu, problem.robot) == (base.obstacles, base.mu, base.robot)
    assert len(list(grid.problems(base))) == 30
    one = MapGrid.spans((0.5, 0.9), (-0.2, 0.2), 0.25, 1, 1)
    assert (one.x_m, one.y_m, one.pitch_m) == ((0.7,), (0.0,), (0.1, 0.1))
    square = MapGrid.square((0.7, 0.0, 0.2), 0.1, 3)
    assert square.x_m == pytest.approx((0.6, 0.7, 0.8)) and square.yaws_rad == (0.0,) and square.sizes_m == ()


@pytest.mark.parametrize(("make", "field"), [
    (lambda: MapGrid((), (0.0,), 0.2), "x_m"),
    (lambda: MapGrid((0.1, 0.1), (0.0,), 0.2), "x_m"),
    (lambda: MapGrid((0.1,), "ab", 0.2), "y_m"),
    (lambda: MapGrid((0.1,), (0.0,), math.nan), "z_m"),
    (lambda: MapGrid((0.1,), (0.0,), 0.2, yaws_rad=(math.inf,)), "yaws_rad[0]"),
    (lambda: MapGrid((0.1,), (0.0,), 0.2, sizes_m=[(0.1, 0.2)]), "size"),
    (lambda: MapGrid((0.1,), (0.0,), 0.2, sizes_m="0.3x0.3x0.3"), "sizes_m"),
    (lambda: MapGrid.spans((0.5, 0.5), (0.0, 1.0), 0.2, 2, 2), "x_range_m"),
    (lambda: MapGrid.spans((0.5, 0.6), (0.0, 0.5, 1.0), 0.2, 2, 2), "y_range_m"),
    (lambda: MapGrid.spans((0.5, 0.6), (0.0, 1.0), 0.2, 0, 2), "grid"),
    (lambda: MapGrid.square((0.5, 0.0, 0.2), 0.0, 2), "half_width_m"),
    (lambda: synthetic_map().values("margin"), "what"),
    (lambda: dataclasses.replace(synthetic_map().cells[0], status="great"), "status"),
    (lambda: dataclasses.replace(synthetic_map().cells[0], margin_m=None), "margin_m"),
    (lambda: dataclasses.replace(synthetic_map().cells[1], margin_m=0.01), "margin_m"),
    (lambda: graspability_map("baxter_carton", MapGrid((0.7,), (0.0,), 0.2)), "base"),
    (lambda: graspability_map(load_problem("baxter_carton"), (0.7, 0.0, 0.2)), "grid"),
    (lambda: graspability_map(type(synthetic_map().base)(box=Box((0.3, 0.3, 0.3)), mu=0.5, palm_radius=0.06),
                              MapGrid((0.7,), (0.0,), 0.2)), "robot"),
])
def test_bad_map_input_is_refused(make, field):
    with pytest.raises(InputError) as info:
        make()
    assert info.value.field == field


def test_map_files_of_a_map(tmp_path):
    m = synthetic_map()
    assert m.verified == 2 and m.cell((0, 0, 1, 0)).status == "no candidate"
    margins = m.values("margin_m")
    assert margins.shape == (1, 1, 2, 2) and margins[0, 0, 0, 0] == 0.02 and math.isnan(margins[0, 0, 0, 1])
    written = m.write(tmp_path / "out")
    assert sorted(written) == ["csv", "json", "png"]
    data = json.loads(written["json"].read_text())
    assert [c["status"] for c in data["cells"]] == ["verified", "not verified", "no candidate", "verified"]
    assert data["cells"][1]["margin_m"] is None and data["cells"][0]["faces"] == {"left": "+y", "right": "-y"}
    rows = list(csv.reader(io.StringIO(written["csv"].read_text())))
    assert rows[2][CSV_COLUMNS.index("margin_m")] == "" and rows[1][CSV_COLUMNS.index("faces")] == "left:+y right:-y"
    with pytest.raises(InputError, match="does not exist"):
        m.save_png(tmp_path / "missing" / "map.png")


def test_missing_matplotlib_is_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(PlannerError) as info:
        synthetic_map().save_png(tmp_path / "map.png")
    assert str(info.value) == MISSING_MATPLOTLIB and "palmgrasp[batch]" in MISSING_MATPLOTLIB
    code = main(["map", "baxter_out_of_reach", "--grid", "1", "--workers", "1", "--out", str(tmp_path), "--no-html",
                 "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and err == [f"palmgrasp map: map.png not written: {MISSING_MATPLOTLIB}"]
    assert (tmp_path / "map.json").is_file() and not (tmp_path / "map.png").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["baxter", "--grid", "0"], "--grid: expected a whole number >= 1, got '0'"),
    (["baxter", "--grid", "3x4x5"], "--grid: expected N or NXxNY"),
    (["baxter", "--workers", "two"], "--workers: expected a whole number >= 1, got 'two'"),
    (["baxter", "--sizes", "0.3x0.4"], "--sizes: expected a size SXxSYxSZ"),
    (["baxter", "--size", "0.3x0.4x-1"], "--size: must be > 0"),
    (["baxter", "--x", "0.8", "0.2"], "--x: expected MIN MAX with MIN < MAX, got 0.8 0.2"),
    (["baxter", "--y", "0.1", "a"], "--y: expected a number"),
    (["baxter", "--yaws", "0,a"], "--yaws: expected a number"),
    (["baxter", "--mu", "0"], "--mu: must be > 0"),
    (["nothing_like_it"], "'nothing_like_it' is neither a built-in robot"),
    (["baxter_carton", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"),
])
def test_map_command_bad_input_is_a_one_line_error(args, message, tmp_path, capsys, monkeypatch):
    from planner.commands import map as map_command

    monkeypatch.setattr(map_command, "SCHEDULER_TIMEOUT", "1s")
    assert main(["map", *args, "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("palmgrasp map: error: ") and message in err and "\n" not in err, err
    assert not (tmp_path / "out").exists()


def test_map_command_problem_without_robot_and_missing_dask(tmp_path, capsys, monkeypatch):
    problem = tmp_path / "p.toml"
    problem.write_text(load_problem("baxter_carton").to_toml().replace('robot = "baxter"\n', ""))
    assert main(["map", str(problem), "--quiet"]) == 2
    assert "robot: missing: name the robot setup" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    assert main(["map", "baxter", "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    assert "--scheduler needs dask, which is not installed: pip install 'palmgrasp[batch]'" in capsys.readouterr().err


def test_map_command_workers_and_scheduler_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as info:
        main(["map", "baxter", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"])
    assert info.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_map_command_ctrl_c_writes_nothing(tmp_path, capsys, monkeypatch):
    import planner.graspability

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(planner.graspability, "graspability_map", interrupted)
    assert main(["map", "baxter_carton", "--out", str(tmp_path / "out"), "--quiet"]) == 130
    assert capsys.readouterr().err == "palmgrasp map: interrupted, nothing written\n"
    assert not (tmp_path / "out").exists()


def test_map_target_is_a_robot_setup_file_or_a_problem_file(tmp_path):
    """A file with ``arms`` is a robot setup (a 30 cm cube at its workspace centre), any other a problem."""
    import argparse

    from planner.commands import map as map_command
    from planner.data import data_dir

    setup = tmp_path / "my_cell.toml"
    setup.write_text((data_dir("robots") / "baxter.toml").read_text())
    problem = tmp_path / "carton.toml"
    problem.write_text(load_problem("baxter_carton").to_toml().replace('robot = "baxter"', f'robot = "{setup}"'))
    parser = argparse.ArgumentParser()
    map_command.add_arguments(parser)
    base = map_command._base_problem(parser.parse_args([str(setup), "--mu", "0.8"]))
    assert base.robot == str(setup.resolve()) and base.box.size == (0.3, 0.3, 0.3) and base.mu == 0.8
    np.testing.assert_allclose(base.box.pose[:3, 3], [0.7, 0.0, 0.199], atol=1e-3)  # Baxter's palms at rest
    base = map_command._base_problem(parser.parse_args([str(problem), "--size", "0.2x0.3x0.2"]))
    assert base.robot == str(setup) and base.box.size == (0.2, 0.3, 0.2) and base.mu == 0.5
