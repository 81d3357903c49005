"""Tests of planner.visualization and planner.viewer_server (no browser: see test_viewer_browser.py).

Most drawing tests use a recording window (every meshcat command lowered to plain data),
so the geometry that would reach the browser is checked numerically without a server:
the cone's vertices (apex, base centre, base radius) are recomputed here from the lowered
three.js parameters and node matrices and compared with the ERRATA formulas (apex
c + (a/mu) n, axis n, half-angle atan(mu)); tolerance 1e-9 m unless stated.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field

import meshcat
import numpy as np
import pytest
import zmq
from palm_scenes import MU, A, facing_palms, rim

from planner import visualization as viz
from planner.box import Box
from planner.exceptions import InputError, RobotError
from planner.transforms import make_transform, pose_from_xyz_rpy
from planner.viewer_server import ViewerError, ViewerServer, check_port, free_port, serve_until_interrupted


class RecordingWindow:
    """Stands in for meshcat's ViewerWindow: keeps the lowered commands by path."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())

    def objects(self) -> dict[str, dict]:
        return {c["path"]: c["object"] for c in self.commands if c["type"] == "set_object"}

    def transforms(self) -> dict[str, np.ndarray]:
        return {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in self.commands
                if c["type"] == "set_transform"}


@pytest.fixture
def rec():
    window = RecordingWindow()
    return meshcat.Visualizer(window=window), window


def my_point_margin(p, apex, axis, mu):
    """ERRATA's signed point margin, written out here independently of planner.geometry.margin."""
    d = np.asarray(p) - apex
    dn = d @ axis
    return (mu * dn - np.linalg.norm(d - dn * axis)) / math.sqrt(1 + mu * mu)


def mesh_matrix(obj: dict) -> np.ndarray:
    return np.array(obj["object"]["matrix"]).reshape(4, 4).T


def geometry(obj: dict) -> dict:
    return obj["geometries"][0]


# --- cones as drawn ------------------------------------------------------------------------
def test_drawn_cone_vertices_match_the_cone(rec):
    """The three.js cylinder (radiusTop 0) transformed by its node and intrinsic matrices
    has its tip at the apex and its base circle at apex + L n with radius L tan(theta)."""
    vis, window = rec
    T1, T2 = facing_palms(offset=0.03, tilt=0.2)
    drawing = viz.draw_grasp(vis, T1, T2, A, MU, names=("left", "right"))
    objects, transforms = window.objects(), window.transforms()
    for name, T_palm in (("left", T1), ("right", T2)):
        path = f"/meshcat/palmgrasp/cones/{name}"
        geo = geometry(objects[path])
        assert geo["type"] == "CylinderGeometry" and geo["radiusTop"] == 0.0
        M = transforms[path] @ mesh_matrix(objects[path])
        L = geo["height"]
        tip = M @ [0.0, L / 2, 0.0, 1.0]
        base_centre = M @ [0.0, -L / 2, 0.0, 1.0]
        base_edge = M @ [geo["radiusBottom"], -L / 2, 0.0, 1.0]
        apex = T_palm[:3, 3] + (A / MU) * T_palm[:3, 2]
        np.testing.assert_allclose(tip[:3], apex, atol=1e-9)
        np.testing.assert_allclose(base_centre[:3], apex + L * T_palm[:3, 2], atol=1e-9)
        half_angle = math.atan2(np.linalg.norm(base_edge[:3] - base_centre[:3]), L)
        assert half_angle == pytest.approx(math.atan(MU), abs=1e-12)
        assert drawing.cones[name].length == pytest.approx(L)
        # The node's own frame: origin at the apex, z along the palm normal.
        np.testing.assert_allclose(transforms[path][:3, 3], apex, atol=1e-12)
        np.testing.assert_allclose(transforms[path][:3, 2], T_palm[:3, 2], atol=1e-12)
        assert f"{path}/apex" in objects and f"{path}/apex" not in transforms  # a sphere at the node origin


def test_drawn_palm_is_a_disk_behind_the_contact_plane(rec):
    vis, window = rec
    T = pose_from_xyz_rpy([0.3, -0.1, 0.7], [0.4, -0.2, 1.0])
    path = viz.draw_palm(vis, "left", T, A)
    assert path == "palmgrasp/palms/left"
    obj = window.objects()["/meshcat/palmgrasp/palms/left"]
    geo = geometry(obj)
    assert geo["radiusTop"] == geo["radiusBottom"] == A
    M = window.transforms()["/meshcat/palmgrasp/palms/left"] @ mesh_matrix(obj)
    front = M @ [0.0, geo["height"] / 2, 0.0, 1.0]
    back = M @ [0.0, -geo["height"] / 2, 0.0, 1.0]
    # One face on the contact plane at the palm centre, the other behind it (-z).
    faces = sorted([front[:3], back[:3]], key=lambda p: (p - T[:3, 3]) @ T[:3, 2])
    np.testing.assert_allclose(faces[1], T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(faces[0], T[:3, 3] - viz.PALM_THICKNESS * T[:3, 2], atol=1e-12)


def test_draw_box_size_and_pose(rec):
    vis, window = rec
    pose = pose_from_xyz_rpy([0.7, 0.0, 0.1], [0.0, 0.0, 0.3])
    assert viz.draw_box(vis, Box(size=(0.3, 0.4, 0.2), pose=pose)) == viz.BOX_PATH
    obj = window.objects()["/meshcat/palmgrasp/box"]
    g = geometry(obj)
    assert (g["width"], g["height"], g["depth"]) == (0.3, 0.4, 0.2)
    assert obj["materials"][0]["transparent"] and 0 < obj["materials"][0]["opacity"] < 1
    np.testing.assert_allclose(window.transforms()["/meshcat/palmgrasp/box"], pose)


# --- verdict colours, critical point, label --------------------------------------------------
def cone_colour(window, name):
    return window.objects()[f"/meshcat/palmgrasp/cones/{name}"]["materials"][0]["color"]


def test_fcgc_is_green_with_the_critical_rim_point(rec):
    vis, window = rec
    T1, T2 = facing_palms(offset=0.02)
    d = viz.draw_grasp(vis, T1, T2, A, MU)
    assert d.fcgc and d.is_grasp and d.margin > 0
    assert cone_colour(window, "palm1") == viz.GREEN == cone_colour(window, "palm2")
    assert d.label.startswith("FCGC") and f"{1000 * d.margin:.1f} mm" in d.label
    assert "/meshcat/palmgrasp/not_a_grasp" not in window.transforms()
    # The marked point is on the rim of the critical palm, and its margin in the other
    # palm's cone (independent formula) is the closure margin; no rim point does better.
    p = window.transforms()["/meshcat/palmgrasp/critical"][:3, 3]
    np.testing.assert_allclose(p, d.critical_point)
    own = d.palm_poses[d.critical_palm]
    other = d.palm_poses["palm1" if d.critical_palm == "palm2" else "palm2"]
    assert np.linalg.norm(p - own[:3, 3]) == pytest.approx(A, abs=1e-12)
    assert abs((p - own[:3, 3]) @ own[:3, 2]) < 1e-12
    apex, axis = other[:3, 3] + (A / MU) * other[:3, 2], other[:3, 2]
    assert my_point_margin(p, apex, axis, MU) == pytest.approx(d.margin, abs=1e-9)
    assert min(my_point_margin(q, apex, axis, MU) for q in rim(own, A)) >= d.margin - 1e-6


def test_palm_leaving_a_cone_turns_that_cone_red(rec):
    """Palm 2 tilted by more than the half-angle: cone 2 swings away from palm 1 (red),
    while palm 2's rim stays inside cone 1 (green). Both facts are checked with the
    independent point margin on 3600 rim points."""
    vis, window = rec
    T1, T2 = facing_palms(gap=0.5, tilt=0.9)
    d = viz.draw_grasp(vis, T1, T2, A, MU)
    apex1, apex2 = T1[:3, 3] + (A / MU) * T1[:3, 2], T2[:3, 3] + (A / MU) * T2[:3, 2]
    in1 = min(my_point_margin(q, apex1, T1[:3, 2], MU) for q in rim(T2, A))
    in2 = min(my_point_margin(q, apex2, T2[:3, 2], MU) for q in rim(T1, A))
    assert in1 > 0 > in2
    assert d.contains_other == {"palm1": True, "palm2": False}
    assert cone_colour(window, "palm1") == viz.GREEN and cone_colour(window, "palm2") == viz.RED
    assert not d.fcgc and not d.is_grasp and d.label.startswith("NOT A GRASP")
    assert "/meshcat/palmgrasp/not_a_grasp" in window.transforms()
    assert d.critical_palm == "palm1"  # palm 1's rim point leaves cone 2


def test_failed_plan_is_red_and_marked(rec):
    vis, window = rec
    T1, T2 = facing_palms()
    d = viz.draw_grasp(vis, T1, T2, A, MU, failed="collision between left arm and box")
    assert d.fcgc and not d.is_grasp
    assert cone_colour(window, "palm1") == viz.RED == cone_colour(window, "palm2")
    assert d.label == "NOT A GRASP: collision between left arm and box"
    assert "/meshcat/palmgrasp/not_a_grasp" in window.transforms()
    label = window.objects()["/meshcat/palmgrasp/label"]
    assert label["object"]["type"] == "Sprite"
    assert label["textures"][0]["type"] == "_text" and label["textures"][0]["text"] == "NOT A GRASP"
    detail = window.objects()["/meshcat/palmgrasp/label/detail"]
    assert detail["textures"][0]["text"] == "collision between left arm and box"
    assert window.objects()["/meshcat/palmgrasp/label/background"]["materials"][0]["color"] == viz.RED


def test_scene_paths(rec):
    vis, window = rec
    T1, T2 = facing_palms()
    d = viz.draw_grasp(vis, T1, T2, A, MU, names=("left", "right"))
    expected = {"palm:left": "palmgrasp/palms/left", "palm:right": "palmgrasp/palms/right",
                "cone:left": "palmgrasp/cones/left", "cone:right": "palmgrasp/cones/right",
                "critical": "palmgrasp/critical", "label": "palmgrasp/label"}
    assert d.paths == expected
    drawn = set(window.objects())
    assert {f"/meshcat/{p}" for p in expected.values()} <= drawn
    assert {"/meshcat/palmgrasp/cones/left/apex", "/meshcat/palmgrasp/cones/right/apex"} <= drawn


def test_set_camera_maps_z_up_to_threejs(rec):
    vis, window = rec
    viz.set_camera(vis, [1.0, 2.0, 3.0])
    cmd = window.commands[-1]
    assert cmd["path"] == "/Cameras/default/rotated/<object>" and cmd["property"] == "position"
    assert cmd["value"] == [1.0, 3.0, -2.0]


# --- plans -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FakePlan:
    """The GraspPlan fields show_plan reads (the real class lives in planner.plan)."""

    box: Box
    palm_poses: dict
    success: bool = True
    reason: str = ""
    robot: str = "baxter"
    mu: float = MU
    palm_radius: float = A
    q: dict = field(default_factory=dict)
    faces: dict = field(default_factory=lambda: {"left": "-y", "right": "+y"})


def light_plan(success=True, reason=""):
    T1, T2 = facing_palms()
    box = Box(size=(0.2, 0.4, 0.2), pose=make_transform(None, [0.0, 0.0, 0.5]))
    return FakePlan(box=box, palm_poses={"left": T1, "right": T2}, success=success, reason=reason)


def test_show_plan_without_robot(rec):
    vis, window = rec
    scene = viz.show_plan(light_plan(), vis, meshes="none")
    assert scene.server is None and scene.robot is None and scene.drawing.is_grasp
    assert "/meshcat/palmgrasp/box" in window.objects()
    assert window.commands[0] == {"type": "delete", "path": "/meshcat/palmgrasp"}
    scene.stop()  # nothing to stop: it drew into the caller's visualizer


def test_show_plan_failed(rec):
    vis, window = rec
    scene = viz.show_plan(light_plan(success=False, reason="IPOPT: Infeasible_Problem_Detected"), vis,
                          meshes="none")
    assert not scene.drawing.is_grasp
    assert scene.drawing.label == "NOT A GRASP: IPOPT: Infeasible_Problem_Detected"
    assert cone_colour(window, "left") == viz.RED


class FakeRobot:
    arms = ("left", "right")
    visual_model = None
    collision_model = None
    model = None

    def configuration(self, theta):
        return np.asarray(theta)


def test_draw_robot_errors(rec):
    vis, _ = rec
    with pytest.raises(InputError, match="meshes"):
        viz.draw_robot(vis, FakeRobot(), np.zeros(2), meshes="pretty")
    with pytest.raises(RobotError, match="no visual geometry"):
        viz.draw_robot(vis, FakeRobot(), np.zeros(2))
    assert viz.draw_robot(vis, FakeRobot(), np.zeros(2), meshes="none") is None


# --- errors ------------------------------------------------------------------------------------
def test_drawing_errors(rec):
    vis, _ = rec
    T1, T2 = facing_palms()
    with pytest.raises(InputError, match="vis"):
        viz.draw_palm(object(), "left", T1, A)
    with pytest.raises(InputError, match="name"):
        viz.draw_palm(vis, "a/b", T1, A)
    with pytest.raises(InputError, match="palm_radius"):
        viz.draw_palm(vis, "left", T1, 0.0)
    with pytest.raises(InputError, match="T_world_palm"):
        viz.draw_palm(vis, "left", np.eye(3), A)
    with pytest.raises(InputError, match="box"):
        viz.draw_box(vis, "box")
    with pytest.raises(InputError, match="apex"):
        viz.draw_cone(vis, "c", [0, 0, np.nan], [0, 0, 1], 0.4, 1.0, viz.GREEN)
    with pytest.raises(InputError, match="axis"):
        viz.draw_cone(vis, "c", [0, 0, 0], [0, 0, 0], 0.4, 1.0, viz.GREEN)
    with pytest.raises(InputError, match="half_angle"):
        viz.draw_cone(vis, "c", [0, 0, 0], [0, 0, 1], math.pi / 2, 1.0, viz.GREEN)
    with pytest.raises(InputError, match="length"):
        viz.draw_cone(vis, "c", [0, 0, 0], [0, 0, 1], 0.4, -1.0, viz.GREEN)
    with pytest.raises(InputError, match="grasp"):
        viz.draw_grasp(vis, T1, T2, A, MU, grasp="sideways")
    with pytest.raises(InputError, match="mu"):
        viz.draw_grasp(vis, T1, T2, A, -1.0)
    with pytest.raises(InputError, match="names"):
        viz.draw_grasp(vis, T1, T2, A, MU, names=("left", "left"))
    with pytest.raises(InputError, match="names"):
        viz.draw_grasp(vis, T1, T2, A, MU, names=("left",))
    with pytest.raises(InputError, match="text"):
        viz.draw_label(vis, "  ", [0, 0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="position"):
        viz.draw_label(vis, "x", [0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="width_m"):
        viz.draw_label(vis, "x", [0, 0, 0], colour=viz.RED, width_m=0)
    with pytest.raises(InputError, match="position"):
        viz.set_camera(vis, [0, np.inf, 0])
    with pytest.raises(InputError, match="meshes"):
        viz.show_plan(light_plan(), vis, meshes="fancy")
    with pytest.raises(InputError, match="plan"):
        viz.show_plan(object(), vis, meshes="none")


def test_save_html_errors(rec, tmp_path):
    vis, _ = rec
    with pytest.raises(InputError, match="path"):
        viz.save_html(vis, tmp_path / "missing" / "x.html")
    with pytest.raises(InputError, match="path"):
        viz.write_html(lambda v: None, tmp_path / "missing" / "x.html")


def test_show_check_validates_before_starting_a_server():
    T1, _ = facing_palms()
    with pytest.raises(InputError, match="T2"):
        viz.show_check(T1, np.zeros((4, 4)), A, MU)


# --- the server process ----------------------------------------------------------------------
def pid_gone(pid: int) -> bool:
    """No process, or only a zombie we are not the parent of (reaped by init later)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_server_serves_the_viewer_itself_and_stops(tmp_path):
    with ViewerServer() as server:
        pid = server.pid
        assert server.running and server.web_url.startswith("http://127.0.0.1:")
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        page = urllib.request.urlopen(server.web_url, timeout=5).read().decode()
        assert 'src="main.min.js"' in page and "palmgrasp: once the scene has loaded" in page
        js = urllib.request.urlopen(server.web_url + "main.min.js", timeout=5).read()
        assert len(js) > 500_000 and b"MeshCat" in js  # the whole viewer, from the server
        T1, T2 = facing_palms()
        viz.draw_grasp(server.visualizer, T1, T2, A, MU)
        size = viz.save_html(server.visualizer, tmp_path / "page.html")
        text = (tmp_path / "page.html").read_text()
        assert size == len(text.encode()) and "new MeshCat.Viewer" in text and "viewer.connect" not in text
        assert "<script src=" not in text.replace(" ", "")  # everything inline
        assert text.count("palmgrasp: once the scene has loaded") == 1
    assert not server.running
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # gone and reaped (a zombie child would still accept signal 0)
    server.stop()  # idempotent
    with pytest.raises(ViewerError, match="not running"):
        _ = server.visualizer


def test_server_chosen_port_and_port_errors():
    port = free_port()
    with ViewerServer(port) as server:
        assert server.web_url == f"http://127.0.0.1:{port}/static/"
        with pytest.raises(InputError, match="in use"):
            ViewerServer(port)
        with pytest.raises(ViewerError, match="already running"):
            server.start()
    for bad in (0, 70000, "80", 1.5, True):
        with pytest.raises(InputError, match="port"):
            check_port(bad)
    assert check_port(None) is None and check_port(8080) == 8080


def test_server_dies_with_its_parent():
    """Even when the owning process is SIGKILLed (no cleanup runs), the server exits."""
    code = ("import os, sys\nfrom planner.viewer_server import ViewerServer\n"
            "s = ViewerServer(); print(s.pid, flush=True); sys.stdin.readline(); os._exit(9)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        pid = int(parent.stdout.readline())
        assert not pid_gone(pid)
        parent.kill()
        parent.wait(5)
        deadline = time.monotonic() + 5.0
        while not pid_gone(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert pid_gone(pid)
    finally:
        parent.kill()
        parent.wait(5)


def test_serve_until_interrupted_stops_the_server_on_ctrl_c_and_on_errors():
    seen = {}

    def ready(server):
        seen["pid"] = server.pid
        raise KeyboardInterrupt  # what Ctrl-C does while serving

    lines = []
    T1, T2 = facing_palms()
    status = serve_until_interrupted(lambda vis: viz.draw_grasp(vis, T1, T2, A, MU), announce=lines.append,
                                     ready=ready)
    assert status == 0 and pid_gone(seen["pid"])
    assert lines[0].startswith("meshcat viewer: http://127.0.0.1:")
    assert lines[1] == f"meshcat server pid: {seen['pid']}"

    def bad_draw(vis):
        seen["vis"] = vis
        raise InputError("mu", "boom")

    with pytest.raises(InputError, match="boom"):
        serve_until_interrupted(bad_draw, announce=lines.append)
    with pytest.raises(zmq.ZMQError):  # its socket was closed with the server
        seen["vis"].window.zmq_socket.send(b"url")


def test_show_check_opens_and_stops_its_own_server():
    T1, T2 = facing_palms()
    with viz.show_check(T1, T2, A, MU) as scene:
        pid = scene.server.pid
        assert scene.web_url == scene.server.web_url and scene.drawing.is_grasp
    assert pid_gone(pid)


def test_show_plan_refused_before_any_solve(rec):
    """A plan with no palm poses (e.g. a box too narrow for the friction) still shows the
    box and why it is not a grasp."""
    vis, window = rec
    plan = FakePlan(box=light_plan().box, palm_poses={}, success=False, reason="too narrow: 0.1 m < 2a/mu")
    scene = viz.show_plan(plan, vis, meshes="none")
    assert scene.drawing is None
    assert "/meshcat/palmgrasp/not_a_grasp" in window.transforms()
    label = window.objects()["/meshcat/palmgrasp/label"]
    assert label["textures"][0]["text"] == "NOT A GRASP"
    assert window.objects()["/meshcat/palmgrasp/label/detail"]["textures"][0]["text"] == "too narrow"
    assert not any("/palms/" in p or "/cones/" in p for p in window.objects())
    with pytest.raises(InputError, match="successful plan"):
        viz.show_plan(FakePlan(box=plan.box, palm_poses={}), vis, meshes="none")


def test_screenshot_html_errors(tmp_path):
    with pytest.raises(InputError, match="html_path"):
        viz.screenshot_html(tmp_path / "none.html", tmp_path / "x.png")
    (tmp_path / "a.html").write_text("<html></html>")
    with pytest.raises(InputError, match="png_path"):
        viz.screenshot_html(tmp_path / "a.html", tmp_path / "missing" / "x.png")
    with pytest.raises(ViewerError, match="Chromium not found"):
        viz.screenshot_html(tmp_path / "a.html", tmp_path / "x.png", chromium=str(tmp_path / "no-chromium"))


def test_cli_helpers_validate_before_starting_and_stop_after(tmp_path):
    T1, T2 = facing_palms()
    with pytest.raises(InputError, match="mu"):
        viz.view_check(T1, T2, A, 0.0)
    with pytest.raises(InputError, match="T1"):
        viz.save_check_html(np.eye(3), T2, A, MU, tmp_path / "c.html")
    seen = {}

    def ready(server):
        seen["pid"] = server.pid
        raise KeyboardInterrupt

    assert viz.view_check(T1, T2, A, MU, announce=lambda line: None, ready=ready) == 0
    assert pid_gone(seen["pid"])
    assert viz.view_plan(light_plan(), meshes="none", announce=lambda line: None, ready=ready) == 0
    assert pid_gone(seen["pid"])
    n = viz.save_check_html(T1, T2, A, MU, tmp_path / "c.html")
    m = viz.save_plan_html(light_plan(), tmp_path / "p.html", meshes="none")
    assert n == (tmp_path / "c.html").stat().st_size and m == (tmp_path / "p.html").stat().st_size
    assert 800_000 < n < m < 1_200_000  # the viewer's JavaScript (~850 kB) and a light scene
    assert viz.HTML_MESHES == "collision" and viz.VIEW_MESHES == "visual"


def test_short_reason():
    assert viz.short_reason("no candidate passed verification: left on +y: IPOPT ...") == \
        "no candidate passed verification"
    assert viz.short_reason("a; b") == "a"
    long = viz.short_reason("x" * 100, limit=20)
    assert long == "x" * 17 + "..." and len(long) == 20


def test_cli_check_view_and_html_errors(tmp_path, capsys):
    from planner.cli import main

    assert main(["check", "--view", "--port", "0"]) == 2
    assert "port: expected an integer in 1..65535, got 0" in capsys.readouterr().err
    assert main(["check", "--html", str(tmp_path / "missing" / "c.html")]) == 2
    assert "path: folder" in capsys.readouterr().err
    assert main(["check", "--html", str(tmp_path / "c.html")]) == 0
    assert f"wrote {tmp_path / 'c.html'}" in capsys.readouterr().out


def test_obstacles_and_table_are_drawn(rec):
    from planner.obstacles import Obstacles

    vis, window = rec
    wall = Box(size=(0.1, 0.2, 0.3), pose=pose_from_xyz_rpy([0.5, 0.4, 0.3]))
    paths = viz.draw_obstacles(vis, Obstacles(table_height_m=-0.1, boxes=(wall,)))
    assert paths == [f"{viz.OBSTACLES_PATH}/0", f"{viz.OBSTACLES_PATH}/table"]
    objects, transforms = window.objects(), window.transforms()
    g = geometry(objects["/meshcat/palmgrasp/obstacles/0"])
    assert (g["width"], g["height"], g["depth"]) == (0.1, 0.2, 0.3)
    np.testing.assert_allclose(transforms["/meshcat/palmgrasp/obstacles/0"], wall.pose)
    table = transforms["/meshcat/palmgrasp/obstacles/table"]
    assert table[2, 3] + 0.005 == pytest.approx(-0.1)  # the slab's top face is the table plane
