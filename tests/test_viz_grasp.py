"""Tests of planner.viz.grasp: a palm pair as drawn (no browser: see test_viewer_browser.py).

A recording window (the ``rec`` fixture) keeps every meshcat command as plain data, so the
geometry that would reach the browser is checked numerically without a server: the cone's
vertices (apex, base centre, base radius) are recomputed here from the lowered three.js
parameters and node matrices and compared with the ERRATA formulas (apex c + (a/mu) n,
axis n, half-angle atan(mu)); the verdict colours against an independent point margin on
3600 rim points. Tolerance 1e-9 m unless stated."""

from __future__ import annotations

import math

import meshcat
import numpy as np
import pytest
from palm_scenes import MU, A, RecordingWindow, cone_colour, facing_palms, geometry, mesh_matrix, my_point_margin, rim

from planner import viz
from planner.exceptions import InputError
from planner.geometry.margin import closure_margin_details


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


def test_draw_grasp_errors(rec):
    vis, _ = rec
    T1, T2 = facing_palms()
    with pytest.raises(InputError, match="grasp"):
        viz.draw_grasp(vis, T1, T2, A, MU, grasp="sideways")
    with pytest.raises(InputError, match="mu"):
        viz.draw_grasp(vis, T1, T2, A, -1.0)
    with pytest.raises(InputError, match="names"):
        viz.draw_grasp(vis, T1, T2, A, MU, names=("left", "left"))
    with pytest.raises(InputError, match="names"):
        viz.draw_grasp(vis, T1, T2, A, MU, names=("left",))


def test_a_verdict_of_the_poses_draws_what_draw_grasp_computes():
    """Passing Verdict.of_details(closure_margin_details(...)) sends exactly the commands
    draw_grasp sends when it computes the verdict itself (uuids aside)."""
    T1, T2 = facing_palms(gap=0.5, tilt=0.9)
    names = ("left", "right")
    verdict = viz.Verdict.of_details(closure_margin_details(T1, T2, A, MU), names)
    assert verdict.contains_other == {"left": True, "right": False} and verdict.critical_palm == "left"
    sent = []
    for given in (None, verdict):
        window = RecordingWindow()
        viz.draw_grasp(meshcat.Visualizer(window=window), T1, T2, A, MU, names=names, verdict=given)
        sent.append(window.normalised())
    assert sent[0] == sent[1]


def test_recorded_verdict():
    """A recorded margin > 0 means both cones hold the other palm; otherwise not recorded."""
    ok = viz.Verdict.recorded(0.01, [0.0, 0.1, 0.2], ("a", "b"))
    assert ok.contains_other == {"a": True, "b": True} and ok.critical_palm is None
    np.testing.assert_array_equal(ok.critical_point, [0.0, 0.1, 0.2])
    bad = viz.Verdict.recorded(0.0, [0.0, 0.1, 0.2], ("a", "b"))
    assert bad.contains_other == {"a": None, "b": None}
    with pytest.raises(InputError, match="margin"):
        viz.Verdict.recorded(float("nan"), [0.0, 0.0, 0.0], ("a", "b"))
    with pytest.raises(InputError, match="critical_point"):
        viz.Verdict.recorded(0.01, [0.0, 0.0], ("a", "b"))


def test_verdict_and_short_reason_given_by_the_caller(rec):
    vis, window = rec
    T1, T2 = facing_palms()
    verdict = viz.Verdict.recorded(0.02, T1[:3, 3] + [A, 0.0, 0.0], ("left", "right"))
    d = viz.draw_grasp(vis, T1, T2, A, MU, names=("left", "right"), failed="collision: left arm / box",
                       failed_short="in collision", verdict=verdict)
    assert d.label == "NOT A GRASP: collision: left arm / box" and d.margin == 0.02
    assert window.objects()["/meshcat/palmgrasp/label/detail"]["textures"][0]["text"] == "in collision"
    with pytest.raises(InputError, match="verdict"):
        viz.draw_grasp(vis, T1, T2, A, MU, verdict=verdict)  # about left/right, drawn as palm1/palm2
