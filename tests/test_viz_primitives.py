"""Tests of planner.viz.primitives: each meshcat object as lowered for the browser.

A recording window (the ``rec`` fixture) keeps every command as plain data, so the drawn
geometry is checked numerically without a server; tolerance 1e-12 m unless stated."""

from __future__ import annotations

import math

import numpy as np
import pytest
from palm_scenes import A, facing_palms, geometry, mesh_matrix

from planner import viz
from planner.box import Box
from planner.exceptions import InputError, RobotError
from planner.transforms import pose_from_xyz_rpy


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


def test_primitive_errors(rec):
    vis, _ = rec
    T1, _ = facing_palms()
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


def test_draw_point_is_a_sphere_at_the_point(rec):
    vis, window = rec
    assert viz.draw_point(vis, viz.CRITICAL_PATH, [0.1, -0.2, 0.3], 0.01, 0xFFD700) == "palmgrasp/critical"
    obj = window.objects()["/meshcat/palmgrasp/critical"]
    assert geometry(obj)["type"] == "SphereGeometry" and geometry(obj)["radius"] == 0.01
    assert obj["materials"][0]["color"] == 0xFFD700 and not obj["materials"][0]["transparent"]
    T = window.transforms()["/meshcat/palmgrasp/critical"]
    np.testing.assert_array_equal(T, pose_from_xyz_rpy([0.1, -0.2, 0.3]))
