"""A palm mounted the wrong way round is caught at once (planner/setup_check.py), and shown:
``palmgrasp robots FILE`` warns, ``--view``/``--html`` draw the setup at rest with its palm
frames, normals (red when they point into their own arm) and reach spheres; ``palmgrasp
plan`` logs the warning before it searches."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from setup_files import ur5_setup, write_setup

from planner import viz
from planner.cli import main
from planner.robot_model import load_robot
from planner.setup_check import FRONT_DEPTH_M, palm_mount_warnings


def turned(tmp_path, rpy, name="turned"):
    """The test UR5 setup with the left palm's mount turned by ``rpy``."""
    setup = copy.deepcopy(ur5_setup())
    setup["arms"]["left"]["palm"]["mount"]["rpy"] = list(rpy)
    return write_setup(tmp_path, setup, name)


@pytest.mark.parametrize("name", ["baxter", "dual_panda", "dual_ur5"])
def test_the_built_in_setups_are_mounted_right(name):
    assert palm_mount_warnings(load_robot(name)) == []


@pytest.mark.parametrize("rpy", [(math.pi / 2, 0.0, 0.0), (0.0, math.pi / 2, 0.0), (math.pi, 0.0, 0.0)],
                         ids=["90-roll", "90-pitch", "flipped"])
def test_a_palm_turned_back_into_its_arm_is_warned_about(tmp_path, rpy):
    robot = load_robot(turned(tmp_path, rpy))
    warnings = palm_mount_warnings(robot)
    assert [w.arm for w in warnings] == ["left"]
    w = warnings[0]
    assert "l_wrist_3_link" in w.links and all(link.startswith("l_") for link in w.links)
    np.testing.assert_allclose(w.normal, robot.palm_poses(robot.rest)["left"][:3, 2], atol=1e-3)
    assert w.message.startswith(f"the left palm's normal {list(w.normal)} points back into its own arm at rest: ")
    assert f"within {FRONT_DEPTH_M:g} m in front of the palm; check arms.left.palm.mount" in w.message


def test_robots_warns_and_plan_logs_it(tmp_path, capsys):
    path = turned(tmp_path, (math.pi / 2, 0.0, 0.0))
    assert main(["robots", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\nwarning: the left palm's normal" in out and "right palm" not in out.split("warning:")[1]
    assert main(["robots", str(path), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["warnings"]) == 1
    problem = tmp_path / "p.toml"
    problem.write_text(f'robot = "{path}"\nmu = 0.5\npalm_radius_m = 0.05\n'
                       '[box]\nsize_m = [0.3, 0.3, 0.3]\nposition_m = [0.6, 0.0, 0.3]\n[expect]\n')
    main(["plan", str(problem), "--faces=+y,-y"])
    err = capsys.readouterr().err
    assert err.startswith("palmgrasp: WARNING: the left palm's normal")
    assert main(["robots", "dual_ur5"]) == 0
    assert "warning" not in capsys.readouterr().out


def test_show_setup_draws_frames_normals_reach_spheres_and_labels(rec, tmp_path):
    vis, window = rec
    scene = viz.show_setup(turned(tmp_path, (math.pi, 0.0, 0.0)), vis, meshes="collision")
    robot = load_robot(turned(tmp_path, (math.pi, 0.0, 0.0)))
    objects, transforms = window.objects(), window.transforms()
    poses = robot.palm_poses(robot.rest)
    for arm in robot.arms:
        np.testing.assert_allclose(transforms[f"/meshcat/palmgrasp/palms/{arm}"], poses[arm], atol=1e-12)
        np.testing.assert_allclose(transforms[f"/meshcat/palmgrasp/normals/{arm}"][:3, 2], poses[arm][:3, 2],
                                   atol=1e-12)
        for axis in "xyz":
            assert f"/meshcat/palmgrasp/frames/{arm}/{axis}/shaft" in objects
        centre, radius = robot.reach_spheres[arm]
        sphere = objects[f"/meshcat/palmgrasp/reach/{arm}"]
        assert sphere["geometries"][0]["radius"] == pytest.approx(radius)
        assert sphere["materials"][0]["wireframe"] is True
        np.testing.assert_allclose(transforms[f"/meshcat/palmgrasp/reach/{arm}"][:3, 3], centre)
        assert objects[f"/meshcat/palmgrasp/palm_labels/{arm}"]["textures"][0]["text"] == f"{arm} palm"
    head = objects["/meshcat/palmgrasp/normals/left/head"]["materials"][0]["color"]
    assert head == viz.RED  # left: flipped into its arm
    assert objects["/meshcat/palmgrasp/normals/right/head"]["materials"][0]["color"] != viz.RED
    assert objects["/meshcat/palmgrasp/title"]["textures"][0]["text"] == "turned at rest"
    assert objects["/meshcat/palmgrasp/title/detail"]["textures"][0]["text"] == \
        "palm normal points into its arm: left"
    assert [w.arm for w in scene.warnings] == ["left"] and scene.robot is not None
    assert any(p.startswith("/meshcat/palmgrasp/robot/") for p in objects)


def test_robots_html(tmp_path, capsys):
    page = tmp_path / "setup.html"
    assert main(["robots", "dual_ur5", "--html", str(page), "--meshes", "none"]) == 0
    assert f"wrote {page}" in capsys.readouterr().out
    text = page.read_text()
    assert "palmgrasp (planner.viz.page)" in text and page.stat().st_size < 1_200_000
    assert main(["robots", "--html", str(page)]) == 2
    assert "--view and --html draw one setup: name it" in capsys.readouterr().err


def test_view_setup_serves_and_stops():
    from palm_scenes import pid_gone

    seen = {}

    def ready(server):
        seen["pid"] = server.pid
        raise KeyboardInterrupt

    assert viz.view_setup("dual_ur5", meshes="none", announce=lambda line: None, ready=ready) == 0
    assert pid_gone(seen["pid"])
    with pytest.raises(Exception, match="meshes"):
        viz.view_setup("dual_ur5", meshes="fancy")
