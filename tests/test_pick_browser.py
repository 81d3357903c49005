"""The pick's animation in a real headless Chromium: saved page (offline) and live server.

The page is asked for the scene at the animation's first and last instants
(``window.viewer.animator.seek``): the box must be where the problem has it first and
``lift_m`` higher last (not turned), both palms must have moved by more than the standoff,
and a robot link must have moved; at the start the palms are where the trajectories'
first posture puts them (1 mm). No request may leave the file (saved) or 127.0.0.1 (live).
"""

from __future__ import annotations

import numpy as np
import pytest
from browser import RequestLog, read_scene
from palm_scenes import pid_gone

from planner import GraspPlanner, load_problem
from planner.robot_model import load_robot
from planner.viz.animation import save_pick_html, show_pick

pytestmark = pytest.mark.browser
POS_TOL = 1e-3

BOX = "meshcat/palmgrasp/box"
PALMS = ["meshcat/palmgrasp/palms/left", "meshcat/palmgrasp/palms/right"]


@pytest.fixture(scope="module")
def pick():
    problem = load_problem("baxter_carton")
    return GraspPlanner(problem.robot).plan_pick(problem, hold_s=0.5)


def at(page, t, paths):
    page.evaluate("(t) => { window.viewer.animator.pause(); window.viewer.animator.seek(t); }", t)
    page.wait_for_timeout(200)
    return read_scene(page, paths)


def check_frames(page, pick, links=()):
    page.wait_for_function("() => window.viewer && window.viewer.animator && window.viewer.animator.actions.length > 0",
                           timeout=30000)
    duration = page.evaluate("() => Math.max(...window.viewer.animator.actions.map(a => a._clip.duration))")
    assert pick.duration_s - 1e-6 <= duration <= pick.duration_s + 1.0 / 30 + 1e-6  # keyframes every 1/30 s
    paths = [BOX, *PALMS, *links]
    first = at(page, 0.0, paths)
    last = at(page, duration - 0.01, paths)  # at the duration itself a repeating clip wraps to its start
    box = pick.problem.box.pose
    np.testing.assert_allclose(first[BOX]["T"][:3, 3], box[:3, 3], atol=POS_TOL)
    np.testing.assert_allclose(last[BOX]["T"][:3, 3], box[:3, 3] + [0, 0, pick.parameters.lift_m], atol=POS_TOL)
    np.testing.assert_allclose(last[BOX]["T"][:3, :3], first[BOX]["T"][:3, :3], atol=1e-3)
    robot = load_robot(pick.robot)
    start = robot.palm_poses(pick.stages[0].trajectory.start)
    for path, arm in zip(PALMS, robot.arms, strict=True):
        np.testing.assert_allclose(first[path]["T"][:3, 3], start[arm][:3, 3], atol=POS_TOL)
        assert np.linalg.norm(last[path]["T"][:3, 3] - first[path]["T"][:3, 3]) > pick.parameters.standoff_m
    for link in links:
        assert np.linalg.norm(last[link]["T"][:3, 3] - first[link]["T"][:3, 3]) > 0.02, link


def test_saved_page_plays_offline(page, pick, tmp_path):
    html = tmp_path / "pick.html"
    size = save_pick_html(pick, html, meshes="collision")
    assert size == html.stat().st_size
    log = RequestLog(page)
    page.goto(html.as_uri())
    check_frames(page, pick, links=["meshcat/palmgrasp/robot/visuals/left_wrist_0"])
    assert not log.outside(allowed_hosts=()), log.outside(allowed_hosts=())


def test_live_view_plays_and_its_server_stops(page, pick):
    with show_pick(pick, meshes="none") as scene:
        pid = scene.server.pid
        log = RequestLog(page)
        page.goto(scene.web_url)
        check_frames(page, pick)
        assert not log.outside(), log.outside()
    assert pid_gone(pid)
