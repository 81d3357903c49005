"""A pick in meshcat as an animation: the robot, its palms and the box along the stages' trajectories.

:func:`animate_pick` draws the pick's scene (the box, the obstacles, the robot, both palms,
a verdict label) and sends one meshcat animation (``meshcat.animation.Animation``, played by
the page's own animator) with a keyframe every ``1 / fps`` s of the whole pick: each robot
link, each palm and the box at the poses the trajectories give. The box stands where the
problem has it until the lift, then moves with the first palm (its palm-to-box pose at the
lift's start, as the verification has it), and after a place stays where it was set down.
The same scene is served live (:func:`show_pick`, :func:`view_pick`: ``palmgrasp pick
--view``) or saved as a page that plays from disk (:func:`save_pick_html`: ``--html``).

In the page, ``window.viewer.animator`` holds it: ``seek(t)`` shows the pick at ``t`` s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InputError
from .export import write_html
from .label import draw_label
from .paths import BOX_PATH, LABEL_PATH, ROOT
from .primitives import GREEN, MESHES, RED, draw_box, draw_obstacles, draw_palm, draw_robot
from .scene import HTML_MESHES, LABEL_WIDTH_M, VIEW_MESHES, Framing, Scene, begin_scene, open_visualizer
from .server import serve_until_interrupted

if TYPE_CHECKING:
    from ..pick.pick_plan import PickPlan

FPS = 30
"""Keyframes per second of the animation."""
PALM_ANIMATION_PATH = f"{ROOT}/palms"


@dataclass(frozen=True)
class PickAnimation:
    """What :func:`animate_pick` drew and sent.

    Attributes:
        duration_s: Length of the animation [s] (the pick's).
        frames: Number of keyframes.
        paths: Role -> scene path of the animated nodes (``"box"``, ``"palm <arm>"``, the robot's links).
        first, last: Path -> 4x4 pose at the first and the last keyframe (what the page shows there).
    """

    duration_s: float
    frames: int
    paths: dict[str, str]
    first: dict[str, np.ndarray]
    last: dict[str, np.ndarray]


def pick_timeline(plan: PickPlan, fps: int = FPS) -> tuple[np.ndarray, np.ndarray, list[bool]]:
    """The pick at the keyframes ``k / fps`` s (the last one at the pick's end): times [s], joint vectors
    (both arms), and whether the palms carry the box at each."""
    stages = [s for s in plan.stages if s.trajectory is not None]
    ends = np.cumsum([s.trajectory.duration_s for s in stages])
    total = float(ends[-1])
    times = np.minimum(np.arange(int(np.ceil(total * fps - 1e-9)) + 1) / fps, total)
    thetas, carried = [], []
    for t in times:
        k = min(int(np.searchsorted(ends, t, side="left")), len(stages) - 1)
        start = ends[k] - stages[k].trajectory.duration_s
        q, _ = stages[k].trajectory.sample(t - start)
        thetas.append(q[0])
        carried.append(stages[k].stage.carries_box)
    return times, np.array(thetas), carried


def animate_pick(plan: PickPlan, vis: Any, *, robot_model: Any = None, meshes: str = "visual",
                 fps: int = FPS, repetitions: int = 1000) -> PickAnimation:
    """Draw ``plan``'s scene into ``vis`` and send its animation (see the module docstring).

    Args:
        plan: The pick plan (a failed one too: the stages it has).
        vis: A ``meshcat.Visualizer``.
        robot_model: The plan's robot loaded with the requested meshes (default:
            ``load_robot(plan.robot, visuals=True)``).
        meshes: Robot geometry: ``"visual"``, ``"collision"`` or ``"none"``.
        fps: Keyframes per second.
        repetitions: How many times the page plays it.

    Raises:
        InputError: Not a pick plan, no trajectory to animate, unknown ``meshes``.
    """
    import meshcat.animation
    import pinocchio as pin

    from ..pick.pick_plan import PickPlan
    from ..pick.stages import Stage
    from ..robot_model import load_robot

    if not isinstance(plan, PickPlan):
        raise InputError("plan", f"expected a planner.pick.PickPlan, got {type(plan).__name__}")
    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    if not any(s.trajectory is not None for s in plan.stages):
        raise InputError("plan", "the pick has no trajectory to animate (it failed before its first stage)")
    kinematic = load_robot(plan.robot)
    if robot_model is None and meshes != "none":
        robot_model = load_robot(plan.robot, visuals=True)
    problem = plan.problem
    times, thetas, carried = pick_timeline(plan, fps)
    arms = kinematic.arms
    lift = next((s for s in plan.stages if s.stage is Stage.LIFT and s.trajectory is not None), None)
    T_palm_box = None
    if lift is not None:
        T_palm_box = np.linalg.inv(kinematic.palm_poses(lift.trajectory.start)[arms[0]]) @ problem.box.pose

    top = problem.box.pose[:3, 3] + [0.0, 0.0, 0.5 * max(problem.box.size) + 0.25]
    framing = Framing()  # the whole pick in view: the box, the palms and the arms at the first and last frames
    framing.add_box(problem.box)
    framing.add_label(top, LABEL_WIDTH_M, detail=True)
    for theta in (thetas[0], thetas[-1]):
        for T in kinematic.palm_poses(theta).values():
            framing.add_palm(T, problem.palm_radius)
        framing.add_arms(kinematic, theta)
    begin_scene(vis, framing)
    draw_box(vis, problem.box)
    draw_obstacles(vis, problem.obstacles)
    palm_paths = {arm: draw_palm(vis, arm, kinematic.palm_poses(thetas[0])[arm], problem.palm_radius)
                  for arm in arms}
    viewer = draw_robot(vis, robot_model, thetas[0], meshes=meshes) if meshes != "none" else None
    if plan.success:
        detail = f"{plan.duration_s:.1f} s, lift {100 * plan.parameters.lift_m:.0f} cm"
        draw_label(vis, "PICK VERIFIED", top, detail=detail, colour=GREEN)
    else:
        draw_label(vis, "PICK NOT VERIFIED", top, detail=f"{plan.failed_stage}: {plan.reason}"[:60], colour=RED)

    links = []
    if viewer is not None:
        geometry = robot_model.visual_model if meshes == "visual" else robot_model.collision_model
        kind = pin.GeometryType.VISUAL
        links = [(viewer.getViewerNodeName(obj, kind), g) for g, obj in enumerate(geometry.geometryObjects)]
        data, gdata = robot_model.model.createData(), pin.GeometryData(geometry)
    animation = meshcat.animation.Animation(default_framerate=fps)
    first, last = {}, {}
    box_pose = problem.box.pose
    for k, (theta, stage) in enumerate(zip(thetas, carried, strict=True)):
        poses = kinematic.palm_poses(theta)
        if stage and T_palm_box is not None:  # carried; once set down, it stays where the place left it
            box_pose = poses[arms[0]] @ T_palm_box
        frame_poses = {BOX_PATH: box_pose, **{palm_paths[arm]: poses[arm] for arm in arms}}
        if links:
            pin.updateGeometryPlacements(robot_model.model, data, geometry, gdata, robot_model.configuration(theta))
            frame_poses.update({name: gdata.oMg[g].homogeneous for name, g in links})
        with animation.at_frame(vis, k) as frame:
            for path, T in frame_poses.items():
                frame[path].set_transform(T)
        if k == 0:
            first = {p: np.array(T) for p, T in frame_poses.items()}
        last = {p: np.array(T) for p, T in frame_poses.items()}
    vis.set_animation(animation, play=True, repetitions=repetitions)
    framing.apply(vis)
    paths = {"box": BOX_PATH, "label": LABEL_PATH, **{f"palm {arm}": palm_paths[arm] for arm in arms},
             **{name: name for name, _ in links}}
    return PickAnimation(duration_s=float(times[-1]), frames=len(times), paths=paths, first=first, last=last)


def show_pick(plan: PickPlan, vis: Any = None, *, robot_model: Any = None, meshes: str = "visual",
              port: int | None = None) -> Scene:
    """Play ``plan`` in meshcat: into ``vis``, or into an owned server (stop it with ``scene.stop()``).

    Returns:
        :class:`planner.viz.scene.Scene` (``drawing`` is the :class:`PickAnimation`).
    """
    vis, server = open_visualizer(vis, port)
    try:
        drawn = animate_pick(plan, vis, robot_model=robot_model, meshes=meshes)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return Scene(visualizer=vis, drawing=drawn, server=server)


def view_pick(plan: PickPlan, *, port: int | None = None, meshes: str = VIEW_MESHES, robot_model: Any = None,
              announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp pick --view``: serve the pick's animation until Ctrl-C, then stop the server."""
    return serve_until_interrupted(lambda vis: animate_pick(plan, vis, meshes=meshes, robot_model=robot_model),
                                   port=port, announce=announce, **kwargs)


def save_pick_html(plan: PickPlan, path: str | Path, *, meshes: str = HTML_MESHES, robot_model: Any = None) -> int:
    """``palmgrasp pick --html FILE``: write the pick's animation as a self-contained page; returns its size."""
    return write_html(lambda vis: animate_pick(plan, vis, meshes=meshes, robot_model=robot_model), path)
