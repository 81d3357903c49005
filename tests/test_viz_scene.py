"""Tests of planner.viz.scene: plan and check scenes, the camera, the CLI's --view/--html helpers.

Scenes are drawn into a recording window (the ``rec`` fixture) or into real, owned
servers, whose processes must be gone (PID) afterwards."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from palm_scenes import LIGHT_BOX, MU, A, cone_colour, facing_palms, light_plan, make_plan, pid_gone

from planner import viz
from planner.exceptions import InputError


def test_set_camera_maps_z_up_to_threejs(rec):
    """The position goes to meshcat's camera node (y-up), the target to the node the page aims at."""
    vis, window = rec
    viz.set_camera(vis, [1.0, 2.0, 3.0], [0.5, -0.5, 0.25])
    cmd = window.commands[-2]
    assert cmd["path"] == "/Cameras/default/rotated/<object>" and cmd["property"] == "position"
    assert cmd["value"] == [1.0, 3.0, -2.0]
    np.testing.assert_array_equal(window.transforms()["/meshcat/palmgrasp/camera_target"][:3, 3], [0.5, -0.5, 0.25])


def projected(position, target, points, fov_deg=viz.scene.FIELD_OF_VIEW_DEG, aspect=1.0):
    """Normalised device coordinates (x, y in [-1, 1] inside the view) of ``points`` for a
    camera at ``position`` looking at ``target`` with world z up, written out independently."""
    f = (target - position) / np.linalg.norm(target - position)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    q = np.asarray(points) - position
    depth = q @ f
    t = np.tan(np.radians(fov_deg) / 2)
    return np.column_stack([(q @ right) / (depth * t * aspect), (q @ up) / (depth * t)]), depth


def test_camera_pose_frames_every_point_and_sprite_tightly():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1.0, 1.0, (40, 3)) * [0.4, 1.0, 0.3] + [0.7, 0.0, 0.4]
    sprite = ([0.7, 0.0, 1.2], 0.25, 0.1)
    position, target = viz.camera_pose(pts, [sprite])
    ndc, depth = projected(position, target, pts)
    assert np.all(depth > 0) and np.all(np.abs(ndc) <= 1.0)
    # Tight: some point (or sprite corner) lies at the margin's edge of the view.
    corners = [np.add(sprite[0], sx * sprite[1] * np.r_[0, 0, 0]) for sx in (-1, 1)]
    assert np.abs(np.vstack([ndc, projected(position, target, corners)[0]])).max() > 0.8 / viz.scene.FRAME_MARGIN
    w = (position - target) / np.linalg.norm(position - target)
    np.testing.assert_allclose(w, np.array(viz.scene.VIEW_DIRECTION) / np.linalg.norm(viz.scene.VIEW_DIRECTION))
    with pytest.raises(InputError, match="points"):
        viz.camera_pose(np.zeros((0, 3)))


def test_show_plan_without_robot(rec):
    """The camera and its target come first (a page that connects later gets them before anything
    visible), then a clean tree; the final framing holds the box, palms and labels."""
    vis, window = rec
    scene = viz.show_plan(light_plan(), vis, meshes="none")
    assert scene.server is None and scene.robot is None and scene.drawing.is_grasp
    assert "/meshcat/palmgrasp/box" in window.objects()
    assert window.commands[0]["path"] == "/Cameras/default/rotated/<object>"
    assert window.commands[1] == {"type": "delete", "path": "/meshcat/palmgrasp"}
    assert window.commands[2]["path"] == "/meshcat/palmgrasp/camera_target"
    for arm in ("left", "right"):
        assert window.objects()[f"/meshcat/palmgrasp/palm_labels/{arm}"]["textures"][0]["text"] == f"{arm} palm"
    scene.stop()  # nothing to stop: it drew into the caller's visualizer


def test_show_plan_failed(rec):
    vis, window = rec
    scene = viz.show_plan(light_plan(success=False, reason="IPOPT: Infeasible_Problem_Detected"), vis,
                          meshes="none")
    assert not scene.drawing.is_grasp
    assert scene.drawing.label == "NOT A GRASP: IPOPT: Infeasible_Problem_Detected"
    assert cone_colour(window, "left") == viz.RED


def test_show_plan_refused_before_any_solve(rec):
    """A plan with no palm poses (e.g. a box too narrow for the friction) still shows the
    box and why it is not a grasp."""
    vis, window = rec
    plan = make_plan(LIGHT_BOX, {}, success=False, reason="no face pair can be grasped: too narrow: 0.1 m < 2a/mu")
    scene = viz.show_plan(plan, vis, meshes="none")
    assert scene.drawing is None
    assert "/meshcat/palmgrasp/not_a_grasp" in window.transforms()
    label = window.objects()["/meshcat/palmgrasp/label"]
    assert label["textures"][0]["text"] == "NOT A GRASP"
    assert window.objects()["/meshcat/palmgrasp/label/detail"]["textures"][0]["text"] == \
        "no face pair can be grasped"  # the plan's status, not a cut of its prose
    assert not any("/palms/" in p or "/cones/" in p for p in window.objects())
    with pytest.raises(InputError, match="successful plan"):
        viz.show_plan(make_plan(LIGHT_BOX, {}), vis, meshes="none")
    with pytest.raises(InputError, match=r"expected a planner\.GraspPlan"):
        viz.show_plan(plan.problem, vis, meshes="none")


def never_recompute(monkeypatch):
    """Make the closure margin's computation fail if the viewer asks for it."""
    def recomputed(*args, **kwargs):
        raise AssertionError("the viewer recomputed the closure margin")

    monkeypatch.setattr("planner.viz.grasp.closure_margin_details", recomputed)


def test_show_plan_draws_the_plans_own_margin_and_critical_point(rec, monkeypatch):
    """The verdict comes from the plan (margin, verification.critical_point, success),
    not from the poses: values that no computation would give show up as they are."""
    never_recompute(monkeypatch)
    vis, window = rec
    plan = light_plan(margin=0.0123, critical_point=[0.1, 0.2, 0.3])
    d = viz.show_plan(plan, vis, meshes="none").drawing
    assert d.margin == 0.0123 and d.fcgc and d.is_grasp and d.label == "FCGC  margin 12.3 mm"
    np.testing.assert_array_equal(d.critical_point, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(window.transforms()["/meshcat/palmgrasp/critical"][:3, 3], [0.1, 0.2, 0.3])
    assert cone_colour(window, "left") == viz.GREEN == cone_colour(window, "right")
    # A positive closure margin means both cones hold the other palm; which palm the point
    # lies on the plan does not record.
    assert d.contains_other == {"left": True, "right": True} and d.critical_palm is None


def test_show_plan_failed_without_closure(rec, monkeypatch):
    """A failed plan whose margin is not positive: red cones, its reason on the label, and
    no claim about which cone fails (the plan records only the closure margin)."""
    never_recompute(monkeypatch)
    vis, window = rec
    plan = light_plan(success=False, reason="margin not positive: -4 mm", margin=-0.004)
    d = viz.show_plan(plan, vis, meshes="none").drawing
    assert not d.fcgc and not d.is_grasp and d.label == "NOT A GRASP: margin not positive: -4 mm"
    assert d.contains_other == {"left": None, "right": None} and d.critical_palm is None
    assert cone_colour(window, "left") == viz.RED == cone_colour(window, "right")
    assert window.objects()["/meshcat/palmgrasp/label/detail"]["textures"][0]["text"] == \
        "no candidate passed verification"


def test_show_plan_of_a_real_plan_reads_its_verification(rec, monkeypatch):
    """A GraspPlan from the planner carries what the viewer draws: its verified margin
    and critical point (bit for bit), drawn without the margin being computed again."""
    from planner.plan import GraspPlanner
    from planner.problem import load_problem

    problem = load_problem("baxter_carton")
    plan = GraspPlanner(problem.robot).plan(problem)
    assert plan.success
    never_recompute(monkeypatch)
    vis, window = rec
    d = viz.show_plan(plan, vis, meshes="none").drawing
    assert d.margin == plan.margin == plan.verification.margin and d.is_grasp
    np.testing.assert_array_equal(d.critical_point, plan.verification.critical_point)
    np.testing.assert_array_equal(window.transforms()["/meshcat/palmgrasp/critical"][:3, 3],
                                  plan.verification.critical_point)
    assert d.label == f"FCGC  margin {1000 * plan.margin:.1f} mm"


def test_show_plan_needs_the_verified_margin(rec):
    vis, window = rec
    for missing in ({"margin": None}, {"verification": None}):
        with pytest.raises(InputError, match="plan: a plan with palm poses must hold its verified margin"):
            viz.show_plan(dataclasses.replace(light_plan(), **missing), vis, meshes="none")
    with pytest.raises(InputError, match="plan: a plan with palm poses must hold its verified margin"):
        viz.show_plan(light_plan(margin=None), vis, meshes="none")
    assert window.commands == []  # refused before anything was drawn


def test_show_check_validates_before_starting_a_server():
    T1, _ = facing_palms()
    with pytest.raises(InputError, match="T2"):
        viz.show_check(T1, np.zeros((4, 4)), A, MU)


def test_show_check_opens_and_stops_its_own_server():
    T1, T2 = facing_palms()
    with viz.show_check(T1, T2, A, MU) as scene:
        pid = scene.server.pid
        assert scene.web_url == scene.server.web_url and scene.drawing.is_grasp
    assert pid_gone(pid)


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


def test_scene_errors(rec):
    vis, _ = rec
    with pytest.raises(InputError, match="position"):
        viz.set_camera(vis, [0, np.inf, 0])
    with pytest.raises(InputError, match="target"):
        viz.set_camera(vis, [0, 0, 1], [0, 0])
    with pytest.raises(InputError, match="meshes"):
        viz.show_plan(light_plan(), vis, meshes="fancy")
    with pytest.raises(InputError, match="plan"):
        viz.show_plan(object(), vis, meshes="none")
