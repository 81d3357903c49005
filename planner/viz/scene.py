"""Whole scenes: a plan (robot, box, obstacles, palms, cones, verdict) or a checked palm pair.

Each scene can be drawn into a caller's visualizer, or into an owned server
(:class:`planner.viz.server.ViewerServer`) that the returned :class:`Scene` stops:
:func:`show_plan` and :func:`show_check`. The CLI's delivery of the two scenes sits on
top: :func:`view_plan` / :func:`view_check` (``--view``: serve until Ctrl-C) and
:func:`save_plan_html` / :func:`save_check_html` (``--html FILE``: a self-contained page).
The camera is put in front of the scene (:func:`set_camera`); the page then aims it at the
palms and the box (:data:`planner.viz.server.AIM_SCRIPT`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InputError
from ..geometry.margin import as_grasp
from ..transforms import as_transform
from ..validation import as_positive
from .export import save_html, write_html
from .grasp import GraspDrawing, Verdict, draw_grasp
from .label import draw_label
from .paths import NOT_A_GRASP_PATH, ROOT
from .primitives import MESHES, RED, check_vis, draw_box, draw_obstacles, draw_robot
from .server import ViewerServer, serve_until_interrupted

if TYPE_CHECKING:
    from ..grasp_plan import GraspPlan

VIEW_MESHES = "visual"
"""Default robot geometry of a live view (nothing is written; Baxter's meshes take 15-35 s
to parse in the browser)."""

HTML_MESHES = "collision"
"""Default robot geometry of a saved page: Baxter's page is 1.9 MB with the collision
geometry and 36 MB with the visual meshes (a scene without a robot: 0.87 MB, nearly all of
it the viewer's JavaScript)."""


def set_camera(vis: Any, position: object) -> None:
    """Put the viewer's camera at ``position`` [m] (world frame, z up), looking at the
    world origin (meshcat 0.3.2's orbit controls always target the origin)."""
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError("position", f"expected a finite 3-vector [m], got {p.tolist()}")
    # The camera node lives in three.js's y-up frame: (x, y, z)_world -> (x, z, -y).
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [float(p[0]), float(p[2]), float(-p[1])])


def _auto_camera(vis: Any, points: np.ndarray, distance_factor: float = 3.0) -> None:
    """Put the camera in front of (+x), beside and above the points' centre, far enough to
    see them all. Pages served by :class:`ViewerServer` or saved by
    :func:`planner.viz.export.save_html` then aim it at the palms and the box
    (``AIM_SCRIPT``); other meshcat pages look at the world origin from there."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = pts.mean(axis=0)
    radius = max(float(np.max(np.linalg.norm(pts - centre, axis=1))), 0.3)
    w = np.array([1.0, 0.5, 0.6])
    set_camera(vis, centre + distance_factor * radius * w / np.linalg.norm(w))


@dataclass(frozen=True)
class Scene:
    """A drawn scene: the visualizer, the server if this call started one, and the drawing.

    Attributes:
        visualizer: The ``meshcat.Visualizer`` drawn into.
        drawing: The :class:`GraspDrawing` (cones, verdict, critical point, paths); None
            for a failed plan that reached no palm poses (refused before any solve).
        server: The :class:`planner.viz.server.ViewerServer` started for this scene,
            or None when drawing into a caller's visualizer. ``stop()`` stops it.
        robot: pinocchio's ``MeshcatVisualizer`` of the robot, or None.
    """

    visualizer: Any
    drawing: GraspDrawing | None
    server: ViewerServer | None = None
    robot: Any = None

    @property
    def web_url(self) -> str:
        """URL of the live page."""
        return self.server.web_url if self.server is not None else self.visualizer.url()

    def save_html(self, path: str | Path) -> int:
        """Write the self-contained page (see :func:`planner.viz.export.save_html`); returns its size [bytes]."""
        return save_html(self.visualizer, path)

    def stop(self) -> None:
        """Stop the server this scene started (nothing when it drew into a given visualizer)."""
        if self.server is not None:
            self.server.stop()

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _open(vis: Any, port: int | None) -> tuple[Any, ViewerServer | None]:
    if vis is not None:
        return check_vis(vis), None
    server = ViewerServer(port)
    try:
        return server.visualizer, server
    except BaseException:
        server.stop()
        raise


def _check_pair(T1: object, T2: object, palm_radius: float, mu: float,
                grasp: str) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The validated poses, radius and mu of a palm pair (and ``grasp`` checked)."""
    A, B = as_transform(T1, "T1"), as_transform(T2, "T2")
    a, mu = as_positive(palm_radius, "palm_radius", unit="m"), as_positive(mu, "mu")
    as_grasp(grasp)
    return A, B, a, mu


def show_check(T1: object, T2: object, palm_radius: float, mu: float, vis: Any = None, *,
               grasp: str = "outside-in", port: int | None = None) -> Scene:
    """Show two palms and their friction cones (no robot), as for ``palmgrasp check --view``.

    Args:
        T1, T2: Palm poses (4x4). palm_radius: ``a`` [m]. mu: friction coefficient.
        vis: A ``meshcat.Visualizer`` to draw into; None starts an owned server (stop it
            with ``scene.stop()`` or use the scene as a context manager).
        grasp: ``"outside-in"`` or ``"inside-out"``.
        port: Web port of a new server (None: a free one).

    Returns:
        :class:`Scene`.

    Raises:
        InputError: Bad poses, radius, mu, grasp, or port.
        ViewerError: If a new server does not start.
    """
    A, B, a, mu = _check_pair(T1, T2, palm_radius, mu, grasp)  # validate before starting anything
    vis, server = _open(vis, port)
    try:
        vis[ROOT].delete()
        drawing = draw_grasp(vis, A, B, a, mu, grasp=grasp)
        pts = np.array([A[:3, 3], B[:3, 3], *(c.apex for c in drawing.cones.values())])
        _auto_camera(vis, pts)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return Scene(visualizer=vis, drawing=drawing, server=server)


def show_plan(plan: GraspPlan, vis: Any = None, *, robot_model: Any = None, meshes: str = "visual",
              port: int | None = None) -> Scene:
    """Show a :class:`planner.grasp_plan.GraspPlan`: robot at the planned angles, box, palms, cones.

    Everything drawn is the plan's own: its problem (box, obstacles, mu, palm radius), its
    robot (rebuilt from where the plan says it came from, ``plan.robot``: a built-in name
    or a setup file), its posture, its verified margin (``plan.margin``), the rim point that
    sets it (``plan.verification.critical_point``) and its verdict; nothing is computed
    again. A plan with ``success=False`` is still drawn (the configuration the solver
    reached) with red cones, the label "NOT A GRASP: <reason>" (the second line: the
    verdict, ``plan.status.headline``) and the node :data:`planner.viz.paths.NOT_A_GRASP_PATH`;
    one refused before any solve (no palm poses) shows the box, the robot at its rest
    posture and that label.

    Args:
        plan: The plan.
        vis: A ``meshcat.Visualizer`` to draw into; None starts an owned server.
        robot_model: The plan's robot, loaded with its meshes (default:
            ``load_robot(plan.robot, visuals=True)`` when ``meshes != "none"``).
        meshes: Robot geometry: ``"visual"``, ``"collision"`` or ``"none"``.
        port: Web port of a new server (None: a free one).

    Returns:
        :class:`Scene` (``scene.robot`` is pinocchio's visualizer of the robot).

    Raises:
        InputError: Not a plan, or a successful plan without palm poses, or palm poses but
            no verified margin and critical point; unknown ``meshes``, bad port.
        RobotError: The plan's robot cannot be loaded, or its meshes are missing.
        ViewerError: If a new server does not start.
    """
    from ..grasp_plan import GraspPlan

    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    if not isinstance(plan, GraspPlan):
        raise InputError("plan", f"expected a planner.GraspPlan, got {type(plan).__name__}")
    poses = plan.palm_poses
    if not poses and plan.success:
        raise InputError("plan", "a successful plan must have two palm poses")
    names = tuple(plan.arm_joints)  # the robot's arm order: palm 1 = its first arm
    verdict = _plan_verdict(plan, names) if poses else None
    theta = None
    if meshes != "none":
        if robot_model is None:
            from ..robot_model import load_robot

            robot_model = load_robot(plan.robot, visuals=True)
        theta = robot_model.joint_vector(dict(plan.q)) if plan.q else np.array(robot_model.rest)
    failed, failed_short = (None, None) if plan.success else (plan.reason, plan.status.headline)
    problem = plan.problem
    vis, server = _open(vis, port)
    try:
        vis[ROOT].delete()
        draw_box(vis, problem.box)
        draw_obstacles(vis, problem.obstacles)
        drawing = None
        pts = [problem.box.pose[:3, 3]]
        if poses:
            drawing = draw_grasp(vis, poses[names[0]], poses[names[1]], problem.palm_radius, problem.mu,
                                 names=names, failed=failed, failed_short=failed_short, verdict=verdict,
                                 load_line=None if plan.load is None else plan.load.label())  # issue 15
            pts += [np.asarray(T)[:3, 3] for T in poses.values()]
        else:  # refused or unsolved: nothing reached; show the box, the robot at rest, why
            vis[NOT_A_GRASP_PATH].set_transform(np.eye(4))
            top = problem.box.pose[:3, 3] + [0.0, 0.0, 0.5 * max(problem.box.size) + 0.15]
            draw_label(vis, "NOT A GRASP", top, detail=failed_short, colour=RED)
        robot = draw_robot(vis, robot_model, theta, meshes=meshes) if theta is not None else None
        if robot is not None:
            pts.append(np.zeros(3))  # frame the robot's base too, not just the grasp
        _auto_camera(vis, np.array(pts), 3.0 if robot is None else 2.3)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return Scene(visualizer=vis, drawing=drawing, server=server, robot=robot)


def _plan_verdict(plan: GraspPlan, names: tuple[str, str]) -> Verdict:
    """The plan's verified margin and the rim point that sets it, as the plan holds them.

    Raises:
        InputError: If the plan holds no margin or no verification.
    """
    if plan.margin is None or plan.verification is None:
        raise InputError("plan", "a plan with palm poses must hold its verified margin and critical point "
                                 "(margin, verification)")
    return Verdict.recorded(plan.margin, plan.verification.critical_point, names)


def view_plan(plan: GraspPlan, *, port: int | None = None, meshes: str = VIEW_MESHES, robot_model: Any = None,
              announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp plan --view``: serve the plan's scene until Ctrl-C, then stop the server.

    Prints (through ``announce``) the page URL and the server PID. Other keywords go to
    :func:`planner.viz.server.serve_until_interrupted`. Returns its exit status (0 after Ctrl-C).
    """
    return serve_until_interrupted(lambda vis: show_plan(plan, vis, meshes=meshes, robot_model=robot_model),
                                   port=port, announce=announce, **kwargs)


def save_plan_html(plan: GraspPlan, path: str | Path, *, meshes: str = HTML_MESHES, robot_model: Any = None) -> int:
    """``palmgrasp plan --html FILE``: write the plan's self-contained page; returns its size [bytes]."""
    return write_html(lambda vis: show_plan(plan, vis, meshes=meshes, robot_model=robot_model), path)


def view_check(T1: object, T2: object, palm_radius: float, mu: float, *, grasp: str = "outside-in",
               port: int | None = None, announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp check --view``: serve the two palms and their cones until Ctrl-C."""
    A, B, a, mu = _check_pair(T1, T2, palm_radius, mu, grasp)  # bad input fails before a server starts
    return serve_until_interrupted(lambda vis: show_check(A, B, a, mu, vis, grasp=grasp), port=port,
                                   announce=announce, **kwargs)


def save_check_html(T1: object, T2: object, palm_radius: float, mu: float, path: str | Path, *,
                    grasp: str = "outside-in") -> int:
    """``palmgrasp check --html FILE``: write the page of two palms and their cones; returns its size."""
    A, B, a, mu = _check_pair(T1, T2, palm_radius, mu, grasp)
    return write_html(lambda vis: show_check(A, B, a, mu, vis, grasp=grasp), path)
