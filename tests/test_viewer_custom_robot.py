"""The viewer of a user's own robot, in a real headless Chromium (issue 11): ``palmgrasp plan FILE --html``
and ``--view`` for a problem whose robot is a setup file outside the package (two Kinova arms, copied
next to the problem file), and the screenshot example on a saved plan.

Everything drawn must be rebuilt from where the plan says its robot came from (``plan.robot``, the
setup file's path), never from a name lookup: the robot's collision meshes in the saved page stand
where pinocchio puts them at the plan's posture (within 1 mm).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from browser import RequestLog, read_scene, require_browser
from custom_robots import DUAL_KINOVA
from test_viewer_browser import POS_TOL, assert_rendered, scene_paths, start_cli_view, stop_cli_view

from planner import load_problem, load_robot
from planner.grasp_plan import load_plan

pytestmark = pytest.mark.browser

PROBLEM = """\
description = "A box between the two Kinova arms of my own cell"
robot = "dual_kinova.toml"   # the setup file next to this one
mu = 0.5
palm_radius_m = 0.05

[box]
size_m = [0.3, 0.3, 0.25]
position_m = [0.45, 0.0, 0.3]
"""


@pytest.fixture(scope="module")
def cell(tmp_path_factory) -> Path:
    """A user's folder: the Kinova setup file and a problem naming it by a relative path."""
    folder = tmp_path_factory.mktemp("my_cell")
    shutil.copy(DUAL_KINOVA, folder / "dual_kinova.toml")
    (folder / "box.toml").write_text(PROBLEM)
    return folder


@pytest.fixture(scope="module")
def planned(cell) -> tuple[Path, Path, str]:
    """``palmgrasp plan box.toml --json --html page.html`` run once from another folder: (plan, page, stderr)."""
    html, saved = cell / "page.html", cell / "plan.json"
    out = subprocess.run([sys.executable, "-m", "planner", "plan", str(cell / "box.toml"), "--json", "--html",
                          str(html)], capture_output=True, text=True, timeout=300, cwd="/")
    assert out.returncode == 0, out.stderr
    saved.write_text(out.stdout)
    return saved, html, out.stderr


def test_cli_plan_html_of_a_setup_file_outside_the_package(page, planned, cell):
    """The saved page holds the box, the palms, the cones and the Kinova arms' collision meshes, each where
    pinocchio puts it at the plan's posture; it opens from disk with no request leaving the file."""
    saved, html, _ = planned
    plan = load_plan(saved)
    assert plan.success and plan.robot == str(cell / "dual_kinova.toml")
    robot = load_robot(plan.robot)
    names = [o.name for o in robot.collision_model.geometryObjects]
    mesh_paths = [f"meshcat/palmgrasp/robot/visuals/{n}" for n in names]
    log = RequestLog(page)
    page.goto(html.as_uri())
    found = read_scene(page, [*scene_paths(), *mesh_paths], timeout_s=180.0)
    np.testing.assert_allclose(found["meshcat/palmgrasp/box"]["T"][:3, 3], plan.problem.box.pose[:3, 3], atol=POS_TOL)
    for arm, T in plan.palm_poses.items():
        np.testing.assert_allclose(found[f"meshcat/palmgrasp/palms/{arm}"]["T"][:3, 3], T[:3, 3], atol=POS_TOL)
    data, gdata = robot.model.createData(), pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata,
                                 robot.configuration(robot.joint_vector(plan.q)))
    for i, name in enumerate(names):
        np.testing.assert_allclose(found[f"meshcat/palmgrasp/robot/visuals/{name}"]["T"][:3, 3],
                                   gdata.oMg[i].translation, atol=POS_TOL, err_msg=name)
    assert sum(f["meshes"] for p, f in found.items() if "/robot/" in p) >= len(names)
    assert_rendered(page)
    assert not log.outside(allowed_hosts=()), log.outside(allowed_hosts=())


def test_cli_plan_view_of_a_setup_file_outside_the_package(page, cell):
    """``--view``: the printed server serves the plan of the user's robot (its palms and both arms' links
    arrive in the page), and Ctrl-C stops it."""
    from planner.viz.server import free_port

    port = free_port()
    proc, url, pid = start_cli_view(["plan", str(cell / "box.toml"), "--view", "--port", str(port)],
                                    timeout_s=180.0)
    try:
        alive = proc.poll() is None
        assert url == f"http://127.0.0.1:{port}/static/", url if alive else proc.stderr.read()
        log = RequestLog(page)
        page.goto(url)
        links = [f"meshcat/palmgrasp/robot/visuals/{side}_j2s6s200_link_3_0" for side in ("left", "right")]
        found = read_scene(page, [*scene_paths(), *links], timeout_s=180.0)
        problem = load_problem(cell / "box.toml")
        np.testing.assert_allclose(found["meshcat/palmgrasp/box"]["T"][:3, 3], problem.box.pose[:3, 3], atol=POS_TOL)
        assert all(found[p]["meshes"] >= 1 for p in links)
        assert not log.outside()
        stop_cli_view(proc, pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_screenshot_example_of_a_saved_plan(planned, cell, tmp_path):
    """``examples/screenshot_plan.py --plan PLAN.json`` draws a saved plan of the user's robot without
    planning again (no robot drawn, to keep it fast: the page test above loads the robot). The example
    drives Chromium itself (no ``page`` fixture): skipped without it, as the page tests are, except under CI."""
    require_browser()
    saved = planned[0]
    assert json.loads(saved.read_text())["robot"] == str(cell / "dual_kinova.toml")
    png = tmp_path / "shot.png"
    example = Path(__file__).parents[1] / "examples" / "screenshot_plan.py"
    out = subprocess.run([sys.executable, str(example), str(png), "--plan", str(saved), "--meshes", "none",
                          "--width", "400", "--height", "300"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"plan {saved}: success=True" in out.stdout
