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
from palm_scenes import MU, A, RecordingWindow, light_plan, pid_gone, read_url_and_pid, start_cli_view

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
    """The page's camera aims at the scene's target node (the page script applies it), and
    the palms and the box are inside the view."""
    page.wait_for_function("() => window.palmgrasp_aimed !== undefined", timeout=timeout_s * 1000)
    aimed = page.evaluate("() => window.palmgrasp_aimed")  # three.js y-up world
    target = read_scene(page, ["meshcat/palmgrasp/camera_target"], ready=None, objects=False)
    np.testing.assert_allclose(np.array(aimed)[[0, 2, 1]] * [1, -1, 1], target["meshcat/palmgrasp/camera_target"]
                               ["T"][:3, 3], atol=POS_TOL)
    np.testing.assert_allclose(page.evaluate("() => window.viewer.controls.target.toArray()"), aimed, atol=1e-9)
    assert_inside_view(page, scene_points(plan), ["meshcat/palmgrasp/label/background"])


def scene_points(plan) -> list:
    """The box corners and the palm centres and rims of a plan (z-up world)."""
    box = plan.problem.box
    corners = [box.pose[:3, :3] @ (box.half_size * (2 * np.array(i) - 1)) + box.pose[:3, 3]
               for i in np.ndindex(2, 2, 2)]
    a = plan.problem.palm_radius
    rims = [T[:3, 3] + a * (math.cos(t) * T[:3, 0] + math.sin(t) * T[:3, 1])
            for T in plan.palm_poses.values() for t in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    return [p.tolist() for p in (*corners, *(T[:3, 3] for T in plan.palm_poses.values()), *rims)]


# Normalised device coordinates of z-up world points and of the corners of camera-facing
# sprites (their world scale is their size), through the page's own camera.
PROJECT_JS = """([points, sprites]) => {
  const v = window.viewer, T = MeshCat.THREE, out = [];
  v.scene.updateMatrixWorld(true);
  v.camera.updateMatrixWorld(true);
  v.camera.updateProjectionMatrix();
  const proj = (p) => { const q = p.clone().project(v.camera); out.push([q.x, q.y, q.z]); };
  for (const p of points) proj(new T.Vector3(p[0], p[2], -p[1]));
  const right = new T.Vector3().setFromMatrixColumn(v.camera.matrixWorld, 0).normalize();
  const up = new T.Vector3().setFromMatrixColumn(v.camera.matrixWorld, 1).normalize();
  for (const path of sprites) {
    let n = v.scene_tree;
    for (const k of path.split('/')) n = n && n.children[k];
    const o = n.children['<object>'].object;
    const c = new T.Vector3().setFromMatrixPosition(o.matrixWorld);
    const s = new T.Vector3().setFromMatrixScale(o.matrixWorld);
    for (const a of [-0.5, 0.5]) for (const b of [-0.5, 0.5])
      proj(c.clone().addScaledVector(right, a * s.x).addScaledVector(up, b * s.y));
  }
  return out;
}"""


def assert_inside_view(page, points, sprites=()) -> np.ndarray:
    """Every point and sprite corner projects inside the viewport, in front of the camera."""
    ndc = np.array(page.evaluate(PROJECT_JS, [list(points), list(sprites)]))
    assert np.all(np.abs(ndc[:, :2]) <= 1.0), ndc[np.abs(ndc[:, :2]).max(axis=1) > 1.0]
    assert np.all((ndc[:, 2] > -1.0) & (ndc[:, 2] < 1.0))
    return ndc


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


# --- issue 17: visual meshes, framing from the first frame, the legend -----------------------------------------------
def start_cli_json_view(args: list[str], timeout_s: float = 90.0):
    """Run ``python -m planner plan ARGS --json --view``: the plan as JSON on stdout, then the
    URL and server-PID lines on stderr. Returns (process, plan dict, url, pid)."""
    import json

    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen([sys.executable, "-m", "planner", "plan", *args, "--json", "--view"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines = []
    while not lines or lines[-1] != "}\n":
        line = proc.stdout.readline()
        assert line, proc.stderr.read()
        lines.append(line)
    return (proc, json.loads("".join(lines)), *read_url_and_pid(proc.stderr, timeout_s))


def plan_points(plan: dict) -> list:
    """Box corners, palm centres and rims of a plan's JSON (z-up world)."""
    box = plan["problem"]["box"]
    from planner.transforms import pose_from_xyz_rpy

    T_box = pose_from_xyz_rpy(box["position_m"], box.get("rpy_rad", [0.0, 0.0, 0.0]))
    half = 0.5 * np.array(box["size_m"])
    points = [T_box[:3, :3] @ (half * (2 * np.array(i) - 1)) + T_box[:3, 3] for i in np.ndindex(2, 2, 2)]
    a = plan["problem"]["palm_radius_m"]
    for T in map(np.array, plan["palm_poses"].values()):
        points += [T[:3, 3] + a * (math.cos(t) * T[:3, 0] + math.sin(t) * T[:3, 1])
                   for t in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    return [p.tolist() for p in points]


CAMERA_JS = "() => [window.viewer.camera.position.toArray(), window.viewer.controls.target.toArray()]"
FIRST_JS = """() => { const v = window.viewer, r = v && v.scene_tree.children.meshcat &&
  v.scene_tree.children.meshcat.children.palmgrasp;
  return !!(r && r.children.box && r.children.palms &&
            Object.keys(r.children.palms.children).length === 2); }"""


def test_live_view_is_framed_from_the_first_frame_with_visual_meshes(page):
    """`palmgrasp plan dual_ur5_crossed --view` (its visual meshes, Collada, parsed by the page
    for several seconds): the moment the palms and the box are there, the camera already looks
    at them, everything (palms, box, the verdict label, the palm labels) inside the viewport in
    the first screenshot; it never re-aims as the meshes arrive, and the meshes end up where
    pinocchio puts them."""
    import pinocchio as pin

    from planner.robot_model import load_robot
    from planner.viz.server import free_port

    proc, plan, url, pid = start_cli_json_view(["dual_ur5_crossed", "--port", str(free_port())])
    try:
        assert plan["success"] and url is not None and pid is not None, proc.stderr.read()
        log = RequestLog(page)
        page.goto(url)
        page.wait_for_function(FIRST_JS, timeout=60_000)
        first_camera = page.evaluate(CAMERA_JS)
        labels = ["meshcat/palmgrasp/label/background",
                  *(f"meshcat/palmgrasp/palm_labels/{arm}/background" for arm in ("left", "right"))]
        page.wait_for_function("(paths) => paths.every((p) => p.split('/').reduce((n, k) => n && n.children[k], "
                               "window.viewer.scene_tree))", arg=labels, timeout=30_000)
        first = page.screenshot()
        assert_inside_view(page, plan_points(plan), labels)
        # Then the meshes: wait until every visual geometry of the robot has loaded.
        robot = load_robot("dual_ur5", visuals=True)
        visuals = [o.name for o in robot.visual_model.geometryObjects]
        found = read_scene(page, [f"meshcat/palmgrasp/robot/visuals/{n}" for n in visuals], timeout_s=180.0)
        np.testing.assert_allclose(page.evaluate(CAMERA_JS), first_camera, atol=1e-12)  # never re-aimed
        theta = robot.joint_vector({arm: np.array(q) for arm, q in plan["q"].items()})
        data, gdata = robot.model.createData(), pin.GeometryData(robot.visual_model)
        pin.forwardKinematics(robot.model, data, robot.configuration(theta))
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        for i, name in enumerate(visuals):
            np.testing.assert_allclose(found[f"meshcat/palmgrasp/robot/visuals/{name}"]["T"][:3, 3],
                                       gdata.oMg[i].translation, atol=POS_TOL, err_msg=name)
        meshes = [f for n, f in found.items() if not n.endswith("_palm")]
        assert all(f["meshes"] >= 1 for f in meshes)  # Collada meshes, not primitives
        assert changed_pixels(first, page.screenshot()) > MIN_CHANGED  # the robot arrived after the first frame
        assert log.urls and not log.outside(), log.outside()
        stop_cli_view(proc, pid)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_saved_page_keeps_the_label_inside_the_view(page, tmp_path):
    """`dual_ur5_crossed` on -z/+z, the palms one above the other: the verdict label above the
    top palm used to be cut off at the top of the view."""
    html = tmp_path / "crossed.html"
    done = subprocess.run([sys.executable, "-m", "planner", "plan", "dual_ur5_crossed", "--faces=-z,+z", "--json",
                           "--html", str(html)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    import json

    plan = json.loads(done.stdout)
    page.goto(html.as_uri())
    page.wait_for_function(FIRST_JS, timeout=30_000)
    ndc = assert_inside_view(page, plan_points(plan), ["meshcat/palmgrasp/label/background"])
    assert ndc[:, 1].max() > 0.5  # the label is high in the view: inside it, not cut off


LEGEND_JS = """() => { const box = document.getElementById('palmgrasp-legend');
  if (!box) return null; const r = box.getBoundingClientRect();
  return {lines: window.palmgrasp_legend, shown: getComputedStyle(box).display !== 'none',
          rect: [r.left, r.top, r.right, r.bottom], text: box.innerText}; }"""


def test_legend_says_what_the_scene_shows(page, tmp_path):
    """A plan's page: palms, cones (green/red), the critical point, the box, the label; a
    setup's page: palms, frames, normals, reach spheres, its title. Drawn inside the view."""
    from planner.viz.page import LEGEND

    text = {path: line for path, _, line in LEGEND}
    html = tmp_path / "plan.html"
    viz.write_html(lambda vis: viz.show_plan(light_plan(), vis, meshes="none"), html)
    page.goto(html.as_uri())
    page.wait_for_function("() => window.palmgrasp_legend !== undefined", timeout=30_000)
    legend = page.evaluate(LEGEND_JS)
    assert legend["lines"] == [text[p] for p in ("palms", "cones", "critical", "box", "label")]
    assert legend["shown"] and "green, the other palm lies inside it; red, it does not" in legend["text"]
    left, top, right, bottom = legend["rect"]
    assert 0 <= left < right <= 800 and 0 <= top < bottom <= 600
    shot = page.screenshot()
    page.evaluate("() => { document.getElementById('palmgrasp-legend').style.visibility = 'hidden'; }")
    assert changed_pixels(shot, page.screenshot()) > 0.3 * (right - left) * (bottom - top)  # it is drawn
    setup = tmp_path / "setup.html"
    viz.save_setup_html("dual_ur5", setup, meshes="none")
    page.goto(setup.as_uri())
    page.wait_for_function("() => window.palmgrasp_legend !== undefined", timeout=30_000)
    assert page.evaluate(LEGEND_JS)["lines"] == [text[p] for p in ("palms", "frames", "normals", "reach", "title")]
