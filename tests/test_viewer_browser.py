"""The viewer in a real headless Chromium: live server, saved page, CLI --view, Baxter meshes.

Each page must load with no request leaving 127.0.0.1 (live) or the file (saved page);
the scene read back from ``window.viewer.scene_tree`` must hold the box, both palms and
both cones at the drawn poses (positions within 1 mm, axes within 1e-3); a screenshot must
differ from one with the palmgrasp nodes hidden in at least 1 % of its pixels (so the
objects were rendered, not just loaded). Servers are gone (PID) after each test.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import urllib.request

import meshcat
import numpy as np
import pytest
from browser import RequestLog, changed_pixels, read_scene, set_visible
from palm_scenes import MU, A, RecordingWindow, light_plan, pid_gone, start_cli_view

from planner import viz

pytestmark = pytest.mark.browser

POS_TOL = 1e-3  # [m]
AXIS_TOL = 1e-3
MIN_CHANGED = 0.01 * 800 * 600


def scene_paths(names=("left", "right")):
    paths = {"meshcat/palmgrasp/box": None}
    for n in names:
        paths[f"meshcat/palmgrasp/palms/{n}"] = n
        paths[f"meshcat/palmgrasp/cones/{n}"] = n
    return paths


def check_scene(found: dict, plan, drawing) -> None:
    """Box, palms and cones where they were drawn, with the cones' real shape."""
    np.testing.assert_allclose(found["meshcat/palmgrasp/box"]["T"][:3, 3], plan.problem.box.pose[:3, 3], atol=POS_TOL)
    for name, T in plan.palm_poses.items():
        palm = found[f"meshcat/palmgrasp/palms/{name}"]
        np.testing.assert_allclose(palm["T"][:3, 3], T[:3, 3], atol=POS_TOL)
        np.testing.assert_allclose(palm["T"][:3, 2], T[:3, 2], atol=AXIS_TOL)
        assert palm["geometry"]["radiusTop"] == pytest.approx(plan.problem.palm_radius)
        cone = found[f"meshcat/palmgrasp/cones/{name}"]
        apex = T[:3, 3] + (plan.problem.palm_radius / plan.problem.mu) * T[:3, 2]  # ERRATA: c + (a / mu) n
        np.testing.assert_allclose(cone["T"][:3, 3], apex, atol=POS_TOL)
        np.testing.assert_allclose(cone["T"][:3, 2], T[:3, 2], atol=AXIS_TOL)
        geo = cone["geometry"]
        assert geo["radiusTop"] == 0
        assert math.atan2(geo["radiusBottom"], geo["height"]) == pytest.approx(math.atan(plan.problem.mu), abs=1e-9)
        assert cone["colour"] == (viz.GREEN if drawing.is_grasp else viz.RED)


def assert_aimed(page, plan, timeout_s: float = 10.0) -> None:
    """The page's camera aims at the mean of the palm and box positions (AIM_SCRIPT)."""
    page.wait_for_function("() => window.palmgrasp_aimed !== undefined", timeout=timeout_s * 1000)
    x, y, z = page.evaluate("() => window.palmgrasp_aimed")  # three.js y-up world
    pts = [plan.problem.box.pose[:3, 3], *(T[:3, 3] for T in plan.palm_poses.values())]
    np.testing.assert_allclose([x, -z, y], np.mean(pts, axis=0), atol=POS_TOL)
    target = page.evaluate("() => window.viewer.controls.target.toArray()")
    np.testing.assert_allclose(target, [x, y, z], atol=1e-9)


def assert_rendered(page) -> None:
    shot = page.screenshot()
    set_visible(page, "meshcat/palmgrasp", False)
    bare = page.screenshot()
    set_visible(page, "meshcat/palmgrasp", True)
    assert changed_pixels(shot, bare) > MIN_CHANGED


def test_live_view(page):
    plan = light_plan()
    with viz.show_plan(plan, meshes="none") as scene:
        pid = scene.server.pid
        log = RequestLog(page)
        page.goto(scene.web_url)
        found = read_scene(page, scene_paths())
        check_scene(found, plan, scene.drawing)
        assert_aimed(page, plan)
        assert_rendered(page)
        assert log.urls and not log.outside(), log.outside()
        port = scene.server.web_url.split(":")[2].split("/")[0]
        assert all(f":{port}/" in u for u in log.urls if not u.startswith(("data:", "blob:")))
    assert pid_gone(pid)


def test_saved_page_opens_offline(page, tmp_path):
    plan = light_plan(success=False, reason="left palm off its face")
    html = tmp_path / "plan.html"
    size = viz.write_html(lambda vis: viz.show_plan(plan, vis, meshes="none"), html)
    assert size == html.stat().st_size < 1_200_000  # the viewer (~850 kB) and a light scene
    log = RequestLog(page)
    page.goto(html.as_uri())
    paths = [*scene_paths(), "meshcat/palmgrasp/not_a_grasp", "meshcat/palmgrasp/label"]
    found = read_scene(page, [p for p in paths if not p.endswith("not_a_grasp")])
    drawing = viz.show_plan(plan, meshcat.Visualizer(window=RecordingWindow()), meshes="none").drawing
    check_scene(found, plan, drawing)
    assert_aimed(page, plan)
    assert page.evaluate("() => !!window.viewer.scene_tree.children.meshcat.children.palmgrasp"
                         ".children.not_a_grasp")
    assert found["meshcat/palmgrasp/label"]["type"] == "Sprite"
    assert_rendered(page)
    assert not log.outside(allowed_hosts=()), log.outside(allowed_hosts=())


def stop_cli_view(proc, pid: int, sig: int = signal.SIGINT) -> None:
    """Ctrl-C (SIGINT) or SIGTERM the CLI; it must exit 0 and take its server with it."""
    proc.send_signal(sig)
    assert proc.wait(15) == 0
    assert pid_gone(pid)


def test_cli_check_view_stops_its_server_on_ctrl_c(page):
    """`palmgrasp check --view` (its built-in example): URL and server PID printed, the
    palms and cones at the example's poses in the page, SIGINT stops the server."""
    from planner.viz.server import free_port

    port = free_port()
    proc, url, pid = start_cli_view(["check", "--view", "--port", str(port)])
    try:
        alive = proc.poll() is None
        assert url == f"http://127.0.0.1:{port}/static/", url if alive else proc.stderr.read()
        assert pid is not None and not pid_gone(pid)
        log = RequestLog(page)
        page.goto(url)
        paths = [f"meshcat/palmgrasp/{kind}/{name}" for kind in ("palms", "cones") for name in ("palm1", "palm2")]
        found = read_scene(page, paths)
        # The example: radius 0.1 m, mu 0.8; palm 1 at (0, -0.2, 1) facing +y, palm 2 at (0.03, 0.2, 1).
        np.testing.assert_allclose(found["meshcat/palmgrasp/palms/palm1"]["T"][:3, 3], [0, -0.2, 1], atol=POS_TOL)
        np.testing.assert_allclose(found["meshcat/palmgrasp/palms/palm2"]["T"][:3, 3], [0.03, 0.2, 1], atol=POS_TOL)
        np.testing.assert_allclose(found["meshcat/palmgrasp/cones/palm1"]["T"][:3, 3], [0, -0.2 + 0.1 / 0.8, 1],
                                   atol=POS_TOL)
        assert_rendered(page)
        assert not log.outside()
        stop_cli_view(proc, pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_cli_check_html(page, tmp_path):
    html = tmp_path / "check.html"
    out = subprocess.run([sys.executable, "-m", "planner", "check", "--html", str(html)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert f"wrote {html}" in out.stdout
    log = RequestLog(page)
    page.goto(html.as_uri())
    found = read_scene(page, ["meshcat/palmgrasp/palms/palm2", "meshcat/palmgrasp/cones/palm2"])
    np.testing.assert_allclose(found["meshcat/palmgrasp/palms/palm2"]["T"][:3, 3], [0.03, 0.2, 1], atol=POS_TOL)
    assert not log.outside(allowed_hosts=())


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_cli_plan_view_stops_its_server(sig):
    """`palmgrasp plan --view`: the page is served by the printed server; Ctrl-C (or
    SIGTERM) stops it. (No page load: the default view carries Baxter's 36 MB of meshes.)"""
    from planner.viz.server import free_port

    port = free_port()
    proc, url, pid = start_cli_view(["plan", "--view", "--port", str(port)])
    try:
        alive = proc.poll() is None
        assert url == f"http://127.0.0.1:{port}/static/", url if alive else proc.stderr.read()
        assert 'src="main.min.js"' in urllib.request.urlopen(url, timeout=10).read().decode()
        stop_cli_view(proc, pid, sig)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_cli_view_port_in_use_is_a_one_line_error():
    """A taken --port: exit status 2 and a message naming the port, no server left behind."""
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        before = set(os.listdir("/proc"))
        proc = subprocess.run([sys.executable, "-m", "planner", "plan", "--view", "--port", str(port)],
                              capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert f"port: port {port} on 127.0.0.1 is in use" in proc.stderr
    assert "Traceback" not in proc.stderr
    new = {int(p) for p in set(os.listdir("/proc")) - before if p.isdigit()}
    assert not [p for p in new if not pid_gone(p) and "meshcat" in _cmdline(p)]


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@pytest.mark.slow
def test_baxter_meshes_at_rest(page):
    """The real Baxter visual meshes (Collada, parsed by the page: 15-35 s here)."""
    robot_model_mod = pytest.importorskip("planner.robot_model")
    try:
        robot = robot_model_mod.load_robot("baxter", visuals=True)
    except Exception as e:  # the setup file may not have landed yet
        pytest.skip(f"baxter setup not loadable yet: {e}")
    theta = robot.rest
    poses = robot.palm_poses(theta)
    from planner.viz.server import ViewerServer

    with ViewerServer() as server:
        pid = server.pid
        vis = server.visualizer
        viz.draw_grasp(vis, poses[robot.arms[0]], poses[robot.arms[1]], A, MU, names=robot.arms)
        viz.draw_robot(vis, robot, theta, meshes="visual")
        log = RequestLog(page)
        page.goto(server.web_url)
        visuals = [o.name for o in robot.visual_model.geometryObjects]
        mesh_paths = [f"meshcat/palmgrasp/robot/visuals/{n}" for n in visuals]
        found = read_scene(page, mesh_paths, timeout_s=120.0)
        # Every link where pinocchio puts it (data.oMg), within 1 mm.
        import pinocchio as pin

        data, gdata = robot.model.createData(), pin.GeometryData(robot.visual_model)
        pin.forwardKinematics(robot.model, data, robot.configuration(theta))
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        for i, name in enumerate(visuals):
            expected = gdata.oMg[i].translation
            np.testing.assert_allclose(found[f"meshcat/palmgrasp/robot/visuals/{name}"]["T"][:3, 3], expected,
                                       atol=POS_TOL, err_msg=name)
        assert sum(f["meshes"] for f in found.values()) >= len(visuals)
        assert_rendered(page)
        assert not log.outside()
    assert pid_gone(pid)
