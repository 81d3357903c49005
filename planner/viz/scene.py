"""Whole scenes: a plan (robot, box, obstacles, palms, cones, verdict), a checked palm pair, a robot setup.

Each scene can be drawn into a caller's visualizer, or into an owned server
(:class:`planner.viz.server.ViewerServer`) that the returned :class:`Scene` stops:
:func:`show_plan`, :func:`show_check` and :func:`show_setup` (a robot at rest with its
palm frames, normals and reach spheres, before any planning). The CLI's delivery of the
scenes sits on top: ``view_*`` (``--view``: serve until Ctrl-C) and ``save_*_html``
(``--html FILE``: a self-contained page).

Every scene is framed from its first frame: the camera position and its target
(:func:`camera_pose`: every palm, the box, the arms and the labels inside the view) are
the first things drawn (:func:`set_camera`; the page script of :mod:`planner.viz.page`
aims the orbit controls at the target the moment it arrives), and set again once the
labels are placed. Palms carry a label naming their arm; the page shows a legend.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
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
from .label import draw_label, label_extent
from .paths import (
    CAMERA_TARGET_PATH,
    FRAMES_PATH,
    NORMALS_PATH,
    NOT_A_GRASP_PATH,
    PALM_LABELS_PATH,
    REACH_PATH,
    ROOT,
    TITLE_PATH,
)
from .primitives import (
    GREEN,
    MESHES,
    NORMAL_COLOUR,
    REACH_COLOUR,
    RED,
    check_vis,
    draw_arrow,
    draw_box,
    draw_frame,
    draw_obstacles,
    draw_palm,
    draw_robot,
    draw_sphere,
    finite_point,
)
from .server import ViewerServer, serve_until_interrupted

if TYPE_CHECKING:
    from ..grasp_plan import GraspPlan
    from ..robot_model import RobotModel

VIEW_MESHES = "visual"
"""Default robot geometry of a live view (nothing is written; Baxter's meshes take 15-35 s
to parse in the browser)."""

HTML_MESHES = "collision"
"""Default robot geometry of a saved page: Baxter's page is 1.9 MB with the collision
geometry and 36 MB with the visual meshes (a scene without a robot: 0.87 MB, nearly all of
it the viewer's JavaScript)."""


FIELD_OF_VIEW_DEG = 75.0
"""Vertical field of view of meshcat's default camera (three.js ``PerspectiveCamera(75, ...)``)."""

VIEW_DIRECTION = (1.0, 0.5, 0.6)
"""Where the camera stands, seen from what it looks at: in front (+x), to the side (+y) and above."""

MIN_ASPECT = 1.0
"""The narrowest viewport (width / height) the framing keeps everything inside of."""

FRAME_MARGIN = 1.12
"""Room [1] left around the framed points (1: they touch the viewport's edges)."""


def _set_camera_position(vis: Any, position: np.ndarray) -> None:
    # The camera node lives in three.js's y-up frame: (x, y, z)_world -> (x, z, -y).
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [float(position[0]), float(position[2]), float(-position[1])])


def _set_target(vis: Any, target: np.ndarray) -> None:
    T = np.eye(4)
    T[:3, 3] = target
    vis[CAMERA_TARGET_PATH].set_transform(T)


def set_camera(vis: Any, position: object, target: object = (0.0, 0.0, 0.0)) -> None:
    """Put the viewer's camera at ``position`` [m] (world frame, z up), looking at ``target`` [m].

    The position is the camera node's; the target is the transform of the empty node
    :data:`planner.viz.paths.CAMERA_TARGET_PATH`, which the page script
    (:data:`planner.viz.page.PAGE_SCRIPT`) applies to the orbit controls as soon as it is
    drawn (meshcat 0.3.2's Python side cannot move them; on a page without that script the
    camera looks at the world origin).

    Raises:
        InputError: A position or target that is not a finite 3-vector.
    """
    p, t = finite_point(position, "position"), finite_point(target, "target")
    _set_camera_position(vis, p)
    _set_target(vis, t)


def camera_pose(points: object, sprites: Sequence[tuple[object, float, float]] = (), *,
                direction: object = VIEW_DIRECTION, fov_deg: float = FIELD_OF_VIEW_DEG,
                aspect: float = MIN_ASPECT, margin: float = FRAME_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Where to put the camera to see every point and sprite: ``(position, target)`` [m].

    The camera looks at the centre of the points' bounding box from ``direction``, just
    far enough that every point, and every camera-facing sprite ``(centre, half width,
    half height)`` [m] (the labels), lies inside a viewport of ``aspect`` (width / height)
    or wider, with ``margin`` to spare: for a point at offset ``q`` from the target, at
    ``x, y`` across the view and ``q . w`` towards the camera, the distance ``d`` needs
    ``|y| <= (d - q . w) tan(fov / 2)`` and ``|x| <= (d - q . w) aspect tan(fov / 2)``.

    Raises:
        InputError: No points, or non-finite ones.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if pts.size == 0 or not np.all(np.isfinite(pts)):
        raise InputError("points", "expected at least one finite 3-D point to frame")
    w = np.asarray(direction, dtype=float)
    w = w / np.linalg.norm(w)
    up = np.array([0.0, 0.0, 1.0]) - w[2] * w
    up = up / np.linalg.norm(up)
    right = np.cross(-w, up)
    extra = [np.asarray(c, dtype=float) + sx * hw * right + sy * hh * up
             for c, hw, hh in sprites for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]
    if extra:
        pts = np.vstack([pts, np.array(extra)])
    target = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    q = pts - target
    tan_y = math.tan(math.radians(0.5 * fov_deg))
    needed = q @ w + margin * np.maximum(np.abs(q @ up) / tan_y, np.abs(q @ right) / (aspect * tan_y))
    distance = max(float(needed.max()), 0.3)
    return target + distance * w, target


class Framing:
    """What a scene must keep inside the view: points, and labels (camera-facing sprites)."""

    def __init__(self) -> None:
        self.points: list[np.ndarray] = []
        self.sprites: list[tuple[np.ndarray, float, float]] = []

    def add(self, *points: object) -> None:
        self.points += [np.asarray(p, dtype=float).reshape(-1, 3) for p in points]

    def add_palm(self, T: object, radius: float) -> None:
        T = np.asarray(T, dtype=float)
        angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
        self.add(T[:3, 3] + radius * (np.outer(np.cos(angles), T[:3, 0]) + np.outer(np.sin(angles), T[:3, 1])))

    def add_box(self, box: Any) -> None:
        signs = np.array(np.meshgrid(*[(-1.0, 1.0)] * 3)).reshape(3, -1)
        self.add((box.pose[:3, :3] @ (signs * box.half_size[:, None]) + box.pose[:3, 3:4]).T)

    def add_label(self, position: object, width_m: float, detail: bool = False) -> None:
        hw, hh = label_extent(width_m, detail)
        self.sprites.append((np.asarray(position, dtype=float), hw, hh))

    def add_arms(self, robot_model: Any, theta: np.ndarray) -> None:
        """The origins of every arm joint at ``theta`` (the arms' extent, not the whole robot)."""
        import pinocchio as pin

        model = robot_model.model
        data = model.createData()
        pin.forwardKinematics(model, data, robot_model.configuration(theta))
        self.add([data.oMi[j].translation for chain in robot_model.arm_chain.values() for j in chain])

    def apply(self, vis: Any) -> tuple[np.ndarray, np.ndarray]:
        position, target = camera_pose(np.vstack(self.points), self.sprites)
        set_camera(vis, position, target)
        return position, target


def begin_scene(vis: Any, framing: Framing) -> None:
    """Before drawing: the camera and its target first (the server replays its scene tree in
    the order the nodes were made, so a page that connects later gets them before anything
    visible), then a clean palmgrasp tree."""
    position, target = camera_pose(np.vstack(framing.points), framing.sprites)
    _set_camera_position(vis, position)
    vis[ROOT].delete()
    _set_target(vis, target)


def _palm_tags(vis: Any, poses: dict[str, np.ndarray], text: dict[str, str], radius: float,
               framing: Framing) -> None:
    """A small label naming each palm (its arm), just behind and below it (the verdict is above)."""
    for name, T in poses.items():
        T = np.asarray(T)
        where = T[:3, 3] - 0.6 * radius * T[:3, 2] - np.array([0.0, 0.0, radius + PALM_TAG_WIDTH_M * 0.2])
        draw_label(vis, text[name], where, colour=PALM_TAG_COLOUR, width_m=PALM_TAG_WIDTH_M,
                   path=f"{PALM_LABELS_PATH}/{name}")
        framing.add_label(where, PALM_TAG_WIDTH_M)


LABEL_WIDTH_M = 0.5
"""Width [m] of the verdict label (:func:`planner.viz.label.draw_label`'s default)."""
PALM_TAG_WIDTH_M = 0.2
"""Width [m] of the label naming a palm."""
PALM_TAG_COLOUR = 0xDDE4F5
"""Bar colour of the label naming a palm (a pale tint of the palm's blue)."""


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


def open_visualizer(vis: Any, port: int | None) -> tuple[Any, ViewerServer | None]:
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
    framing = Framing()
    for T in (A, B):
        framing.add_palm(T, a)
    vis, server = open_visualizer(vis, port)
    try:
        begin_scene(vis, framing)
        drawing = draw_grasp(vis, A, B, a, mu, grasp=grasp)
        framing.add(*(c.apex for c in drawing.cones.values()))
        framing.add_label(drawing.label_position, LABEL_WIDTH_M, detail=not drawing.is_grasp)
        _palm_tags(vis, drawing.palm_poses, {"palm1": "palm 1", "palm2": "palm 2"}, a, framing)
        framing.apply(vis)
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
    framing = Framing()
    framing.add_box(problem.box)
    for T in poses.values():
        framing.add_palm(T, problem.palm_radius)
    if theta is not None:
        framing.add_arms(robot_model, theta)
    vis, server = open_visualizer(vis, port)
    try:
        begin_scene(vis, framing)
        draw_box(vis, problem.box)
        draw_obstacles(vis, problem.obstacles)
        drawing = None
        if poses:
            drawing = draw_grasp(vis, poses[names[0]], poses[names[1]], problem.palm_radius, problem.mu,
                                 names=names, failed=failed, failed_short=failed_short, verdict=verdict,
                                 load_line=None if plan.load is None else plan.load.label())  # issue 15
            framing.add(*(c.apex for c in drawing.cones.values()))
            framing.add_label(drawing.label_position, LABEL_WIDTH_M,
                              detail=not drawing.is_grasp or plan.load is not None)
            _palm_tags(vis, drawing.palm_poses, {n: f"{n} palm" for n in names}, problem.palm_radius, framing)
        else:  # refused or unsolved: nothing reached; show the box, the robot at rest, why
            vis[NOT_A_GRASP_PATH].set_transform(np.eye(4))
            top = problem.box.pose[:3, 3] + [0.0, 0.0, 0.5 * max(problem.box.size) + 0.15]
            draw_label(vis, "NOT A GRASP", top, detail=failed_short, colour=RED)
            framing.add_label(top, LABEL_WIDTH_M, detail=True)
        robot = draw_robot(vis, robot_model, theta, meshes=meshes) if theta is not None else None
        framing.apply(vis)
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


NORMAL_LENGTH_M = 0.2
"""Length [m] of a palm normal arrow in the robot setup view."""
FRAME_LENGTH_M = 0.08
"""Length [m] of a palm frame's axes in the robot setup view."""


@dataclass(frozen=True)
class SetupScene(Scene):
    """A drawn robot setup (:func:`show_setup`).

    Attributes:
        warnings: The palms whose normal points back into their own arm at rest
            (:func:`planner.setup_check.palm_mount_warnings`).
    """

    warnings: tuple = ()


def _setup_robot(robot: str | Path | RobotModel, meshes: str) -> RobotModel:
    from ..robot_model import RobotModel, load_robot

    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    if isinstance(robot, RobotModel):
        if meshes == "visual" and robot.visual_model is None:
            return load_robot(robot.setup.file, visuals=True)
        return robot
    return load_robot(robot, visuals=meshes == "visual")


def show_setup(robot: str | Path | RobotModel, vis: Any = None, *, meshes: str = "visual",
               port: int | None = None) -> SetupScene:
    """Show a robot setup at rest, as ``palmgrasp robots NAME --view`` does: before any planning.

    Draws the robot at its rest posture, and for each arm: its palm disk, the palm frame's
    axes (x red, y green, z = the normal blue), an arrow along the palm normal (red when
    the normal points back into the arm's own links:
    :func:`planner.setup_check.palm_mount_warnings`), its reach sphere (no palm centre of
    that arm can leave it: :func:`planner.candidates.reach_sphere`) and a label naming the
    palm. The label above says whether the mounts look right.

    Args:
        robot: A built-in setup name, a setup file path, or a loaded :class:`RobotModel`.
        vis: A ``meshcat.Visualizer`` to draw into; None starts an owned server.
        meshes: Robot geometry: ``"visual"``, ``"collision"`` or ``"none"``.
        port: Web port of a new server (None: a free one).

    Raises:
        InputError: Unknown ``meshes``, bad port.
        RobotError: The setup cannot be loaded.
        ViewerError: If a new server does not start.
    """
    from ..setup_check import palm_mount_warnings

    model = _setup_robot(robot, meshes)
    warnings = tuple(palm_mount_warnings(model))
    warned = {w.arm for w in warnings}
    rest = np.array(model.rest)
    poses = model.palm_poses(rest)
    framing = Framing()
    framing.add_arms(model, rest)
    for arm, T in poses.items():
        framing.add_palm(T, model.palms[arm].radius_m)
        framing.add(T[:3, 3] + NORMAL_LENGTH_M * T[:3, 2])
    top = np.vstack(framing.points).max(axis=0)[2] + 0.15
    centre = 0.5 * (poses[model.arms[0]][:3, 3] + poses[model.arms[1]][:3, 3])
    title_at = np.array([centre[0], centre[1], top])
    framing.add_label(title_at, LABEL_WIDTH_M, detail=True)
    vis, server = open_visualizer(vis, port)
    try:
        begin_scene(vis, framing)
        for arm, T in poses.items():
            palm = model.palms[arm]
            draw_palm(vis, arm, T, palm.radius_m)
            draw_frame(vis, f"{FRAMES_PATH}/{arm}", T, FRAME_LENGTH_M)
            draw_arrow(vis, f"{NORMALS_PATH}/{arm}", T[:3, 3], T[:3, 2], NORMAL_LENGTH_M,
                       RED if arm in warned else NORMAL_COLOUR)
            centre_r, radius = model.reach_spheres[arm]
            if math.isfinite(radius):
                draw_sphere(vis, f"{REACH_PATH}/{arm}", centre_r, radius, REACH_COLOUR, opacity=0.12)
        _palm_tags(vis, poses, {arm: f"{arm} palm" for arm in model.arms}, max(p.radius_m for p in
                   model.palms.values()), framing)
        detail = ("palm normal points into its arm: " + ", ".join(w.arm for w in warnings) if warnings
                  else "palm normals point away from the arms")
        draw_label(vis, f"{model.setup.name} at rest", title_at, detail=detail, colour=RED if warnings else GREEN,
                   path=TITLE_PATH)
        robot_drawing = draw_robot(vis, model, rest, meshes=meshes) if meshes != "none" else None
        framing.apply(vis)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return SetupScene(visualizer=vis, drawing=None, server=server, robot=robot_drawing, warnings=warnings)


def view_setup(robot: str | Path | RobotModel, *, port: int | None = None, meshes: str = VIEW_MESHES,
               announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp robots NAME --view``: serve the setup's scene until Ctrl-C (see :func:`view_plan`)."""
    model = _setup_robot(robot, meshes)  # bad input fails before a server starts
    return serve_until_interrupted(lambda vis: show_setup(model, vis, meshes=meshes), port=port,
                                   announce=announce, **kwargs)


def save_setup_html(robot: str | Path | RobotModel, path: str | Path, *, meshes: str = HTML_MESHES) -> int:
    """``palmgrasp robots NAME --html FILE``: write the setup's self-contained page; returns its size [bytes]."""
    model = _setup_robot(robot, meshes)
    return write_html(lambda vis: show_setup(model, vis, meshes=meshes), path)
