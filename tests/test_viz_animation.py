"""planner.viz.animation without a browser: the animation command a pick sends, frame by frame."""

from __future__ import annotations

import numpy as np
import pytest

from planner import GraspPlanner, InputError, load_problem
from planner.pick import Stage
from planner.viz.animation import FPS, animate_pick, pick_timeline
from planner.viz.paths import BOX_PATH


@pytest.fixture(scope="module")
def pick():
    problem = load_problem("dual_panda_box")
    return GraspPlanner(problem.robot).plan_pick(problem, hold_s=0.5)


def test_timeline_covers_the_pick(pick):
    times, thetas, carried = pick_timeline(pick)
    assert times[0] == 0.0 and times[-1] == pytest.approx(pick.duration_s)
    assert np.all(np.diff(times) > 0) and np.max(np.diff(times)) <= 1.0 / FPS + 1e-9
    np.testing.assert_allclose(times[:-1], np.arange(len(times) - 1) / FPS)  # keyframe k at k / fps
    np.testing.assert_allclose(thetas[0], pick.stage(Stage.REACH).trajectory.start)
    np.testing.assert_allclose(thetas[-1], pick.stage(Stage.HOLD).trajectory.end)
    assert carried[-1] and not carried[0]


def test_animation_moves_the_box_with_the_palms(pick, rec):
    vis, window = rec
    drawn = animate_pick(pick, vis, meshes="collision")
    commands = [c for c in window.commands if c["type"] == "set_animation"]
    assert len(commands) == 1
    clips = {a["path"]: a["clip"] for a in commands[0]["animations"]}
    box = next(clip for path, clip in clips.items() if path.endswith(BOX_PATH))
    tracks = {t["name"]: t for t in box["tracks"]}
    z = [k["value"][2] for k in tracks[".position"]["keys"]]
    box_z = pick.problem.box.pose[2, 3]
    assert z[0] == pytest.approx(box_z, abs=1e-9) and z[-1] == pytest.approx(box_z + pick.parameters.lift_m, abs=1e-6)
    assert len(z) == drawn.frames
    # first and last frames: the box up by the lift, the palms moved, a robot link moved; the box never turned
    first, last = drawn.first, drawn.last
    np.testing.assert_allclose(last[BOX_PATH][:3, 3] - first[BOX_PATH][:3, 3], [0, 0, pick.parameters.lift_m],
                               atol=1e-6)
    np.testing.assert_allclose(last[BOX_PATH][:3, :3], first[BOX_PATH][:3, :3], atol=1e-9)
    for arm in ("left", "right"):
        path = drawn.paths[f"palm {arm}"]
        assert np.linalg.norm(last[path][:3, 3] - first[path][:3, 3]) > 0.05
    links = [p for p in drawn.paths.values() if "/robot/" in p]
    assert links and max(np.linalg.norm(last[p][:3, 3] - first[p][:3, 3]) for p in links) > 0.05


def test_animate_refuses_what_is_not_a_pick(rec):
    vis, _ = rec
    with pytest.raises(InputError, match="PickPlan"):
        animate_pick(object(), vis)
