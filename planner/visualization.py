"""The grasp in meshcat: robot, box, palms, friction cones, live or as a saved page.

All meshcat drawing in palmgrasp happens here (the server process is owned by
:mod:`planner.viewer_server`). A scene shows why a grasp holds: each palm is a thin disk
of the real radius at its palm pose, and each palm's friction cone (ERRATA, "exact
geometry"; paper eqs 8 and 24a) is drawn from its focal point

    apex  zeta_i = c_i + (a / mu) n_i,   axis n_i,   half-angle theta = atan(mu)

(inside-out grasps, eq 24b: apex ``c_i - (a / mu) n_i``, axis ``-n_i``), long enough to
pass the other palm. The configuration is a force-closure grasp configuration (FCGC)
exactly when each palm lies inside the other palm's cone; a cone is drawn green when it
contains the other palm's whole rim and red when it does not. The rim point that sets the
closure margin (:func:`planner.geometry.margin.closure_margin_details`) is marked with a small
sphere, and a text label states the verdict. A failed plan is still drawn (what the
solver reached) with red cones and the label "NOT A GRASP".

Scene paths (below the visualizer's root, i.e. ``/meshcat/palmgrasp/...`` in the page's
``window.viewer.scene_tree``), each node's transform being the pose named:

=============================  ==========================================================
``palmgrasp/box``              box centre, ``T_world_box``; child ``<object>`` is the box
``palmgrasp/palms/<name>``     palm frame ``T_world_palm`` (disk behind the contact plane)
``palmgrasp/cones/<name>``     cone frame: origin at the apex, z along the cone axis
``palmgrasp/cones/<name>/apex``  small sphere at the apex (the palm's focal point)
``palmgrasp/critical``         the rim point that sets the margin
``palmgrasp/label``            the verdict text ("FCGC, margin ..." / "NOT A GRASP ...")
``palmgrasp/not_a_grasp``      present (an empty group) only when the scene is not a grasp
``palmgrasp/robot/visuals/..`` the robot's meshes (pinocchio's meshcat visualizer)
=============================  ==========================================================

Entry points: :func:`show_plan` and :func:`show_check` (draw into a given visualizer, or
start an owned server and return a :class:`Scene` whose ``stop()`` ends it),
:func:`save_html` / :func:`write_html` (a self-contained page, opens from disk with no
server and no network), :func:`serve_until_interrupted` (the CLI's ``--view``) and
:func:`screenshot_html` (a PNG through headless Chromium).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import InputError
from .geometry.cones import FrictionCone, frame_with_z, friction_cone
from .geometry.margin import GRASPS, as_grasp, closure_margin_details
from .transforms import as_transform
from .validation import as_positive
from .viewer_server import AIM_SCRIPT, ViewerError, ViewerServer, serve_until_interrupted

ROOT = "palmgrasp"
"""Top scene node of everything palmgrasp draws."""

BOX_PATH = f"{ROOT}/box"
PALMS_PATH = f"{ROOT}/palms"
CONES_PATH = f"{ROOT}/cones"
CRITICAL_PATH = f"{ROOT}/critical"
LABEL_PATH = f"{ROOT}/label"
NOT_A_GRASP_PATH = f"{ROOT}/not_a_grasp"
ROBOT_PATH = f"{ROOT}/robot"

GREEN = 0x2CA02C
"""Cone colour when the cone contains the other palm (and the scene is a grasp)."""
RED = 0xD62728
"""Cone colour when the other palm leaves the cone, or the plan failed."""
PALM_COLOUR = 0x1F3A93
BOX_COLOUR = 0xC8A165
CRITICAL_COLOUR = 0xFFD700

CONE_OPACITY = 0.35
BOX_OPACITY = 0.4
OBSTACLES_PATH = f"{ROOT}/obstacles"
OBSTACLE_COLOUR = 0x808080
TABLE_COLOUR = 0x8B5A2B
PALM_THICKNESS = 0.004
"""Drawn thickness [m] of a palm disk; it lies behind the contact plane (z in [-t, 0])."""

VIEW_MESHES = "visual"
"""Default robot geometry of a live view (nothing is written; Baxter's meshes take 15-35 s
to parse in the browser)."""

HTML_MESHES = "collision"
"""Default robot geometry of a saved page: Baxter's page is 1.9 MB with the collision
geometry and 36 MB with the visual meshes (a scene without a robot: 0.87 MB, nearly all of
it the viewer's JavaScript)."""

MESHES = ("visual", "collision", "none")
"""Robot geometry choices: the visual meshes (Collada files, faithful, heavy), the
collision geometry (mostly primitives; a small page), or no robot."""

# meshcat (three.js) cylinders run along their local +y; this maps local -y (apex -> base
# of a cylinder with radiusTop = 0) onto +z and puts the apex (local y = +h/2) at the origin.
_Y_TO_MINUS_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class GraspDrawing:
    """What :func:`draw_grasp` drew, and why it coloured it so.

    Attributes:
        names: The two palm names, in the order (palm 1, palm 2) of the checker.
        palm_poses: Name -> 4x4 palm pose.
        cones: Name -> :class:`FrictionCone`.
        contains_other: Name -> True when that palm's cone contains the other palm's rim
            (margin > 0 in that direction).
        margin: Exact closure margin [m] (> 0: FCGC).
        fcgc: ``margin > 0``.
        is_grasp: What the label says: ``fcgc`` and not overridden by a failed plan.
        critical_point: World position [m] of the rim point that sets the margin.
        critical_palm: Name of the palm that rim point belongs to.
        colours: Scene path -> colour (0xRRGGBB) of the cones.
        label: The verdict: ``"FCGC  margin <m> mm"`` or ``"NOT A GRASP: <full reason>"``
            (the scene shows the headline and the reason's first clause).
        paths: Role -> scene path of every node drawn.
    """

    names: tuple[str, str]
    palm_poses: dict[str, np.ndarray]
    cones: dict[str, FrictionCone]
    contains_other: dict[str, bool]
    margin: float
    fcgc: bool
    is_grasp: bool
    critical_point: np.ndarray
    critical_palm: str
    colours: dict[str, int]
    label: str
    paths: dict[str, str] = field(default_factory=dict)


def _meshcat():
    import meshcat.geometry as g

    return g


def _check_vis(vis: Any) -> Any:
    if not (hasattr(vis, "__getitem__") and hasattr(vis, "window")):
        raise InputError("vis", f"expected a meshcat.Visualizer, got {type(vis).__name__}")
    return vis


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not name or "/" in name or name.strip() != name:
        raise InputError("name", f"expected a non-empty scene name without '/' or surrounding spaces, "
                                 f"got {name!r}")
    return name


def _material(colour: int, opacity: float = 1.0):
    g = _meshcat()
    return g.MeshLambertMaterial(color=int(colour), opacity=float(opacity), transparent=opacity < 1.0,
                                 depthWrite=opacity >= 1.0)


def _intrinsic(geometry_cls, R: np.ndarray, p: np.ndarray):
    """A subclass of a meshcat geometry with a fixed transform inside its node."""
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = p
    # meshcat 0.3.2 sends intrinsic_transform().flatten() (row-major) and three.js reads it
    # column-major: hand it the transpose so the browser gets M itself.
    return type(geometry_cls.__name__, (geometry_cls,), {"intrinsic_transform": lambda self: M.T.copy()})


def draw_box(vis: Any, box: Any, *, colour: int = BOX_COLOUR, opacity: float = BOX_OPACITY,
             path: str = BOX_PATH) -> str:
    """Draw ``box`` (a :class:`planner.box.Box`) semi-transparent at its pose.

    Returns:
        The scene path (default :data:`BOX_PATH`).

    Raises:
        InputError: If ``vis`` or ``box`` is not what is expected.
    """
    g = _meshcat()
    vis = _check_vis(vis)
    if not (hasattr(box, "size") and hasattr(box, "pose")):
        raise InputError("box", f"expected a planner.box.Box, got {type(box).__name__}")
    size = [as_positive(s, f"box.size[{i}]", unit="m") for i, s in enumerate(box.size)]
    node = vis[path]
    node.set_object(g.Box(size), _material(colour, opacity))
    node.set_transform(as_transform(box.pose, "box.pose"))
    return path


def draw_obstacles(vis: Any, obstacles: Any, *, table_size_m: float = 2.0) -> list[str]:
    """Draw a plan's obstacles: each box grey at ``OBSTACLES_PATH/<i>``, the table as a
    ``table_size_m`` square slab 1 cm thick whose top is the table plane, at ``OBSTACLES_PATH/table``.

    Returns:
        The scene paths drawn.
    """
    from .box import Box

    paths = [draw_box(vis, box, colour=OBSTACLE_COLOUR, opacity=0.6, path=f"{OBSTACLES_PATH}/{i}")
             for i, box in enumerate(getattr(obstacles, "boxes", ()))]
    height = getattr(obstacles, "table_height_m", None)
    if height is not None:
        slab = Box((table_size_m, table_size_m, 0.01), pose=np.array(
            [[1.0, 0, 0, 0.5], [0, 1.0, 0, 0], [0, 0, 1.0, height - 0.005], [0, 0, 0, 1.0]]))
        paths.append(draw_box(vis, slab, colour=TABLE_COLOUR, opacity=0.5, path=f"{OBSTACLES_PATH}/table"))
    return paths


def draw_palm(vis: Any, name: str, T_world_palm: object, palm_radius: float, *,
              colour: int = PALM_COLOUR) -> str:
    """Draw a palm: a disk of radius ``palm_radius`` [m] at ``T_world_palm``.

    The node's transform is the palm pose; the disk is :data:`PALM_THICKNESS` thick and
    lies behind the contact plane (palm-frame z in ``[-t, 0]``), so it never appears to
    sink into the object.

    Returns:
        The scene path ``palmgrasp/palms/<name>``.

    Raises:
        InputError: Bad name, pose or radius.
    """
    g = _meshcat()
    vis = _check_vis(vis)
    name = _check_name(name)
    T = as_transform(T_world_palm, "T_world_palm")
    a = as_positive(palm_radius, "palm_radius", unit="m")
    Disk = _intrinsic(g.Cylinder, _Y_TO_MINUS_Z, np.array([0.0, 0.0, -0.5 * PALM_THICKNESS]))
    path = f"{PALMS_PATH}/{name}"
    node = vis[path]
    node.set_object(Disk(PALM_THICKNESS, a), _material(colour))
    node.set_transform(T)
    return path


def draw_cone(vis: Any, name: str, apex: object, axis: object, half_angle: float, length: float,
              colour: int, *, opacity: float = CONE_OPACITY, x_hint: object = None) -> str:
    """Draw a translucent cone: apex [m], unit axis, half-angle [rad], length [m] along the axis.

    The node ``palmgrasp/cones/<name>`` has its origin at the apex and z along the axis;
    its ``<object>`` is a meshcat ``Cylinder`` with ``radiusTop = 0`` and ``radiusBottom =
    length tan(half_angle)`` rotated from three.js's +y onto the axis. A small sphere
    marks the apex (``.../apex``).

    Returns:
        The scene path of the cone node.

    Raises:
        InputError: Non-finite apex, a zero axis, a half-angle outside (0, pi/2) or a
            length <= 0.
    """
    g = _meshcat()
    vis = _check_vis(vis)
    name = _check_name(name)
    apex = np.asarray(apex, dtype=float)
    axis = np.asarray(axis, dtype=float)
    if apex.shape != (3,) or not np.all(np.isfinite(apex)):
        raise InputError("apex", f"expected a finite 3-vector [m], got {apex.tolist()}")
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
        raise InputError("axis", f"expected a finite non-zero 3-vector, got {axis.tolist()}")
    half_angle = float(half_angle)
    if not 0.0 < half_angle < 0.5 * math.pi:
        raise InputError("half_angle", f"expected a value in (0, pi/2) rad, got {half_angle!r}")
    length = as_positive(length, "length", unit="m")
    radius = length * math.tan(half_angle)
    T = np.eye(4)
    T[:3, :3] = frame_with_z(axis, x_hint)
    T[:3, 3] = apex
    Cone = _intrinsic(g.Cylinder, _Y_TO_MINUS_Z, np.array([0.0, 0.0, 0.5 * length]))
    path = f"{CONES_PATH}/{name}"
    node = vis[path]
    node.set_object(Cone(length, radiusTop=0.0, radiusBottom=radius), _material(colour, opacity))
    node.set_transform(T)
    vis[f"{path}/apex"].set_object(g.Sphere(max(0.004, 0.03 * length)), _material(colour))
    return path



def _sprite(material: dict, texture: dict | None, scale: tuple[float, float], render_order: int):
    """A camera-facing three.js Sprite (``scale`` [m] wide and high) with the given
    SpriteMaterial fields and optional texture."""
    g = _meshcat()

    class Texture(g.Texture):
        def lower(self, object_data):
            return {"uuid": self.uuid, **texture}

    class SpriteMaterial(g.Material):
        def lower(self, object_data):
            out = {"uuid": self.uuid, "type": "SpriteMaterial", "transparent": True, "depthTest": False,
                   **material}
            if texture is not None:
                out["map"] = Texture().lower_in_object(object_data)
            return out

    class SpriteGeometry(g.Geometry):  # a Sprite has no geometry of its own; this sets its size
        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "BufferGeometry", "data": {"attributes": {}}}

        def intrinsic_transform(self):
            return np.diag([scale[0], scale[1], 1.0, 1.0])

    class Sprite(g.Object):
        _type = "Sprite"

        def lower(self):
            data = super().lower()
            data["object"]["renderOrder"] = render_order  # drawn after (over) the scene
            return data

    return Sprite(SpriteGeometry(), SpriteMaterial())


def short_reason(reason: str, limit: int = 48) -> str:
    """The first clause of a failure reason (up to the first ``": "`` or ``"; "``), at most
    ``limit`` characters: what fits on the scene's label (the full text stays in the plan)."""
    head = reason.strip()
    for sep in (": ", "; "):
        head = head.split(sep, 1)[0]
    return head if len(head) <= limit else head[: limit - 3].rstrip() + "..."


def draw_label(vis: Any, text: str, position: object, *, colour: int, detail: str | None = None,
               width_m: float = 0.5) -> str:
    """Draw a camera-facing label centred at ``position`` [m] (path :data:`LABEL_PATH`).

    ``text`` is the headline, ``detail`` (optional) a smaller second line
    (``LABEL_PATH/detail``); both are black text drawn by the page on a canvas (meshcat's
    ``_text`` texture; no font or file is fetched), shrunk to fit the width, on a bar of
    ``colour`` (``LABEL_PATH/background``).

    Raises:
        InputError: Empty text, a bad position or width.
    """
    vis = _check_vis(vis)
    if not isinstance(text, str) or not text.strip():
        raise InputError("text", f"expected a non-empty string, got {text!r}")
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError("position", f"expected a finite 3-vector [m], got {p.tolist()}")
    width_m = as_positive(width_m, "width_m", unit="m")

    def lift(dz: float) -> np.ndarray:
        T = np.eye(4)
        T[2, 3] = dz * width_m
        return T

    node = vis[LABEL_PATH]
    node.set_object(_sprite({"color": 0xFFFFFF}, {"type": "_text", "text": text, "font_size": 40,
                                                 "font_face": "sans-serif"}, (width_m, width_m), 3))
    # Canvas text is drawn with its baseline at the canvas centre: the glyphs of a 40 px
    # (24 px) line are centred about 11/256 (7/256) of the width above the sprite's centre.
    rows = 0.2
    if detail:
        line = vis[f"{LABEL_PATH}/detail"]
        line.set_object(_sprite({"color": 0xFFFFFF}, {"type": "_text", "text": detail, "font_size": 24,
                                                     "font_face": "sans-serif"}, (width_m, width_m), 3))
        line.set_transform(lift(-0.11))
        rows = 0.3
    bar = vis[f"{LABEL_PATH}/background"]
    bar.set_object(_sprite({"color": int(colour), "opacity": 0.75}, None, (1.02 * width_m, rows * width_m), 2))
    bar.set_transform(lift(11 / 256 - (0.06 if detail else 0.0)))
    T = np.eye(4)
    T[:3, 3] = p
    node.set_transform(T)
    return LABEL_PATH


def _check_names(names: object) -> tuple[str, str]:
    if not isinstance(names, (tuple, list)) or len(names) != 2:
        raise InputError("names", f"expected two palm names, got {names!r}")
    a, b = (_check_name(n) for n in names)
    if a == b:
        raise InputError("names", f"the two palm names must differ, got {a!r} twice")
    return a, b


def draw_grasp(vis: Any, T1: object, T2: object, palm_radius: float, mu: float, *,
               grasp: str = "outside-in", names: tuple[str, str] = ("palm1", "palm2"),
               failed: str | None = None, label: bool = True) -> GraspDrawing:
    """Draw two palms, their friction cones, the critical rim point and the verdict.

    Cone ``i`` is green when it contains palm ``j``'s whole rim (directional margin > 0
    from :func:`planner.geometry.margin.closure_margin_details`) and red when it does not; both
    are red when ``failed`` is given. The rim point that sets the closure margin is a
    gold sphere at :data:`CRITICAL_PATH`.

    Args:
        vis: A ``meshcat.Visualizer``.
        T1: Pose of palm 1 (4x4, z = palm normal towards the object).
        T2: Pose of palm 2.
        palm_radius: Palm radius ``a`` [m], > 0.
        mu: Friction coefficient, > 0.
        grasp: ``"outside-in"`` (front cones, eq 24a) or ``"inside-out"`` (rear, eq 24b).
        names: Scene names of palm 1 and palm 2 (e.g. the arm names).
        failed: When the drawing shows a failed plan: the reason. Cones are then red and
            the label reads "NOT A GRASP: <reason>".
        label: Draw the verdict label above the palms.

    Returns:
        :class:`GraspDrawing`.

    Raises:
        InputError: Bad poses, radius, mu, grasp or names.
    """
    g = _meshcat()
    vis = _check_vis(vis)
    n1, n2 = _check_names(names)
    A = as_transform(T1, "T1")
    B = as_transform(T2, "T2")
    a = as_positive(palm_radius, "palm_radius", unit="m")
    mu = as_positive(mu, "mu")
    grasp = as_grasp(grasp)
    details = closure_margin_details(A, B, a, mu, grasp=grasp)
    fcgc = details.margin > 0.0
    is_grasp = fcgc and failed is None
    contains = {n1: details.margin_2_in_1 > 0.0, n2: details.margin_1_in_2 > 0.0}
    cones = {n1: friction_cone(A, a, mu, reach=B, grasp=grasp),
             n2: friction_cone(B, a, mu, reach=A, grasp=grasp)}
    poses = {n1: A, n2: B}
    paths: dict[str, str] = {}
    colours: dict[str, int] = {}
    for name in (n1, n2):
        paths[f"palm:{name}"] = draw_palm(vis, name, poses[name], a)
        c = cones[name]
        colour = GREEN if contains[name] and failed is None else RED
        path = draw_cone(vis, name, c.apex, c.axis, c.half_angle, c.length, colour,
                         x_hint=c.T_world_cone[:3, 0])
        paths[f"cone:{name}"] = path
        colours[path] = colour
    critical_palm = n2 if details.critical_palm == 2 else n1
    node = vis[CRITICAL_PATH]
    node.set_object(g.Sphere(max(0.006, 0.12 * a)), _material(CRITICAL_COLOUR))
    T = np.eye(4)
    T[:3, 3] = details.critical_point
    node.set_transform(T)
    paths["critical"] = CRITICAL_PATH
    margin_mm = 1000.0 * details.margin
    if is_grasp:
        headline = text = f"FCGC  margin {margin_mm:.1f} mm"
        detail = None
    else:
        why = failed if failed is not None else f"margin {margin_mm:.1f} mm"
        headline, text = "NOT A GRASP", f"NOT A GRASP: {why}"
        detail = short_reason(why)
        vis[NOT_A_GRASP_PATH].set_transform(np.eye(4))  # an empty, named node tests and users can find
        paths["not_a_grasp"] = NOT_A_GRASP_PATH
    if label:
        top = max(A[2, 3], B[2, 3]) + max(c.base_radius for c in cones.values()) + 0.05
        centre = 0.5 * (A[:3, 3] + B[:3, 3])
        paths["label"] = draw_label(vis, headline, [centre[0], centre[1], top], detail=detail,
                                    colour=GREEN if is_grasp else RED)
    return GraspDrawing(names=(n1, n2), palm_poses=poses, cones=cones, contains_other=contains,
                        margin=details.margin, fcgc=fcgc, is_grasp=is_grasp,
                        critical_point=np.array(details.critical_point), critical_palm=critical_palm,
                        colours=colours, label=text, paths=paths)


def draw_robot(vis: Any, robot_model: Any, theta: object, *, meshes: str = "visual") -> Any:
    """Draw the robot at joint vector ``theta`` with pinocchio's meshcat visualizer.

    Args:
        vis: A ``meshcat.Visualizer``.
        robot_model: A :class:`planner.robot_model.RobotModel` (``.model``,
            ``.visual_model``, ``.collision_model``, ``.configuration(theta)``).
        theta: The robot's joint vector (``robot_model.joint_vector(q_by_arm)``).
        meshes: ``"visual"`` (the visual meshes), ``"collision"`` (the collision
            geometry, a much smaller page) or ``"none"`` (draw nothing).

    Returns:
        The ``pinocchio.visualize.MeshcatVisualizer`` (None for ``"none"``); its nodes are
        under :data:`ROBOT_PATH`.

    Raises:
        InputError: Unknown ``meshes``, or ``theta`` rejected by the robot model.
        RobotError: If the robot model has no geometry of the requested kind.
    """
    from .exceptions import RobotError

    vis = _check_vis(vis)
    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    if meshes == "none":
        return None
    geometry = robot_model.visual_model if meshes == "visual" else robot_model.collision_model
    if geometry is None:
        raise RobotError(f"robot model has no {meshes} geometry (load it with visuals=True)")
    q = robot_model.configuration(theta)
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(robot_model.model, collision_model=None, visual_model=geometry)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROBOT_PATH)
    viz.display(q)
    return viz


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
    see them all. Pages served by :class:`ViewerServer` or saved by :func:`save_html` then
    aim it at the palms and the box (``AIM_SCRIPT``); other meshcat pages look at the world
    origin from there."""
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
        server: The :class:`planner.viewer_server.ViewerServer` started for this scene,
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
        """Write the self-contained page (see :func:`save_html`); returns its size [bytes]."""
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
        return _check_vis(vis), None
    server = ViewerServer(port)
    try:
        return server.visualizer, server
    except BaseException:
        server.stop()
        raise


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
    # Validate before starting anything.
    A, B = as_transform(T1, "T1"), as_transform(T2, "T2")
    a, mu = as_positive(palm_radius, "palm_radius", unit="m"), as_positive(mu, "mu")
    as_grasp(grasp)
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


def show_plan(plan: Any, vis: Any = None, *, robot_model: Any = None, meshes: str = "visual",
              port: int | None = None) -> Scene:
    """Show a :class:`planner.plan.GraspPlan`: robot at the planned angles, box, palms, cones.

    A plan with ``success=False`` is still drawn (the configuration the solver reached)
    with red cones, the label "NOT A GRASP: <reason>" and the node
    :data:`NOT_A_GRASP_PATH`; one refused before any solve (no palm poses) shows the box,
    the robot at its rest posture and that label.

    Args:
        plan: The plan (``robot``, ``box``, ``mu``, ``palm_radius``, ``faces``, ``q``,
            ``palm_poses``, ``success``, ``reason``).
        vis: A ``meshcat.Visualizer`` to draw into; None starts an owned server.
        robot_model: The loaded robot (``load_robot(plan.robot, visuals=True)`` when None
            and ``meshes != "none"``).
        meshes: Robot geometry: ``"visual"``, ``"collision"`` or ``"none"``.
        port: Web port of a new server (None: a free one).

    Returns:
        :class:`Scene` (``scene.robot`` is pinocchio's visualizer of the robot).

    Raises:
        InputError: A plan without two palm poses, unknown ``meshes``, bad port.
        RobotError: Unknown robot or missing meshes.
        ViewerError: If a new server does not start.
    """
    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    poses = getattr(plan, "palm_poses", None)
    if not isinstance(poses, Mapping) or len(poses) not in (0, 2) or not hasattr(plan, "box"):
        raise InputError("plan", f"expected a GraspPlan (a box and two palm poses), "
                                 f"got {type(plan).__name__}")
    if not poses and plan.success:
        raise InputError("plan", "a successful plan must have two palm poses")
    names = tuple(poses)
    if robot_model is None and meshes != "none":
        from .robot_model import load_robot

        robot_model = load_robot(plan.robot, visuals=True)
    if robot_model is not None and poses and set(robot_model.arms) == set(names):
        names = tuple(robot_model.arms)  # palm 1 = the robot's first arm
    theta = None
    if robot_model is not None and meshes != "none":
        q = getattr(plan, "q", None)
        theta = robot_model.joint_vector(dict(q)) if q else np.array(robot_model.rest)
    failed = None if plan.success else (plan.reason or "verification failed")
    vis, server = _open(vis, port)
    try:
        vis[ROOT].delete()
        draw_box(vis, plan.box)
        if getattr(plan, "obstacles", None) is not None:
            draw_obstacles(vis, plan.obstacles)
        drawing = None
        pts = [plan.box.pose[:3, 3]]
        if poses:
            drawing = draw_grasp(vis, poses[names[0]], poses[names[1]], plan.palm_radius, plan.mu,
                                 names=names, failed=failed)
            pts += [np.asarray(T)[:3, 3] for T in poses.values()]
        else:  # refused or unsolved: nothing reached; show the box, the robot at rest, why
            vis[NOT_A_GRASP_PATH].set_transform(np.eye(4))
            top = plan.box.pose[:3, 3] + [0.0, 0.0, 0.5 * max(plan.box.size) + 0.15]
            draw_label(vis, "NOT A GRASP", top, detail=short_reason(failed), colour=RED)
        robot = draw_robot(vis, robot_model, theta, meshes=meshes) if theta is not None else None
        if robot is not None:
            pts.append(np.zeros(3))  # frame the robot's base too, not just the grasp
        _auto_camera(vis, np.array(pts), 3.0 if robot is None else 2.3)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    return Scene(visualizer=vis, drawing=drawing, server=server, robot=robot)


def save_html(vis: Any, path: str | Path) -> int:
    """Write the visualizer's scene as a self-contained HTML page (meshcat's ``static_html``).

    The page embeds the viewer's JavaScript and every drawing command; it opens from disk
    with no server and no network. :data:`planner.viewer_server.AIM_SCRIPT` is appended
    (it aims the camera at the palms and the box once they have loaded).

    Returns:
        The page size [bytes].

    Raises:
        InputError: If the folder of ``path`` does not exist.
    """
    vis = _check_vis(vis)
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("path", f"folder {str(path.parent)!r} does not exist")
    html = vis.static_html()
    html = html.replace("</body>", AIM_SCRIPT + "</body>", 1) if "</body>" in html else html + AIM_SCRIPT
    data = html.encode("utf-8")
    path.write_bytes(data)
    return len(data)


def write_html(draw: Callable[[Any], object], path: str | Path) -> int:
    """Start a temporary server, ``draw(visualizer)``, save the page to ``path``, stop it.

    For ``--html FILE``: e.g. ``write_html(lambda vis: show_plan(plan, vis), "plan.html")``.

    Returns:
        The page size [bytes].
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("path", f"folder {str(path.parent)!r} does not exist")
    with ViewerServer() as server:
        draw(server.visualizer)
        return save_html(server.visualizer, path)


def view_plan(plan: Any, *, port: int | None = None, meshes: str = VIEW_MESHES, robot_model: Any = None,
              announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp plan --view``: serve the plan's scene until Ctrl-C, then stop the server.

    Prints (through ``announce``) the page URL and the server PID. Other keywords go to
    :func:`serve_until_interrupted`. Returns its exit status (0 after Ctrl-C).
    """
    return serve_until_interrupted(lambda vis: show_plan(plan, vis, meshes=meshes, robot_model=robot_model),
                                   port=port, announce=announce, **kwargs)


def save_plan_html(plan: Any, path: str | Path, *, meshes: str = HTML_MESHES, robot_model: Any = None) -> int:
    """``palmgrasp plan --html FILE``: write the plan's self-contained page; returns its size [bytes]."""
    return write_html(lambda vis: show_plan(plan, vis, meshes=meshes, robot_model=robot_model), path)


def view_check(T1: object, T2: object, palm_radius: float, mu: float, *, grasp: str = "outside-in",
               port: int | None = None, announce: Callable[[str], object] = print, **kwargs: Any) -> int:
    """``palmgrasp check --view``: serve the two palms and their cones until Ctrl-C."""
    A, B = as_transform(T1, "T1"), as_transform(T2, "T2")  # bad input fails before a server starts
    a, mu = as_positive(palm_radius, "palm_radius", unit="m"), as_positive(mu, "mu")
    as_grasp(grasp)
    return serve_until_interrupted(lambda vis: show_check(A, B, a, mu, vis, grasp=grasp), port=port,
                                   announce=announce, **kwargs)


def save_check_html(T1: object, T2: object, palm_radius: float, mu: float, path: str | Path, *,
                    grasp: str = "outside-in") -> int:
    """``palmgrasp check --html FILE``: write the page of two palms and their cones; returns its size."""
    A, B = as_transform(T1, "T1"), as_transform(T2, "T2")
    a, mu = as_positive(palm_radius, "palm_radius", unit="m"), as_positive(mu, "mu")
    as_grasp(grasp)
    return write_html(lambda vis: show_check(A, B, a, mu, vis, grasp=grasp), path)


CHROMIUM = "/usr/bin/chromium"
"""The browser :func:`screenshot_html` drives (Debian's package; never downloaded)."""

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")

_COUNT_OBJECTS_JS = """() => { const v = window.viewer; if (!v || !v.scene_tree) return -1;
  let n = v.scene_tree.children.meshcat; n = n && n.children.palmgrasp; if (!n) return 0;
  let count = 0; const walk = (node) => { for (const [k, c] of Object.entries(node.children)) {
    if (k === '<object>') count++; else walk(c); } }; walk(n); return count; }"""


def screenshot_html(html_path: str | Path, png_path: str | Path, *, width: int = 1200, height: int = 800,
                    timeout_s: float = 180.0, settle_s: float = 2.0, chromium: str = CHROMIUM) -> int:
    """Render a saved page in headless Chromium and write a PNG screenshot.

    Waits until the number of loaded objects under ``palmgrasp`` has been stable for
    ``settle_s`` (Collada meshes are parsed by the page: Baxter's take 15-35 s), then
    captures the viewport. Uses a fresh, temporary browser profile.

    Returns:
        The number of objects loaded.

    Raises:
        InputError: If ``html_path`` does not exist or the folder of ``png_path`` does not.
        ViewerError: If playwright or Chromium is missing, or the page loads nothing
            within ``timeout_s``.
    """
    import tempfile
    import time

    html_path, png_path = Path(html_path), Path(png_path)
    if not html_path.is_file():
        raise InputError("html_path", f"no such file: {str(html_path)!r}")
    if not png_path.parent.is_dir():
        raise InputError("png_path", f"folder {str(png_path.parent)!r} does not exist")
    if not Path(chromium).exists():
        raise ViewerError(f"Chromium not found at {chromium!r} (Debian: apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as e:
        raise ViewerError("screenshots need the 'playwright' package (pip install 'palmgrasp[test]'); "
                          "it drives the system Chromium, no browser download") from e
    with tempfile.TemporaryDirectory(prefix="palmgrasp-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(profile, executable_path=chromium, headless=True,
                                                        args=list(CHROMIUM_FLAGS),
                                                        viewport={"width": width, "height": height})
        try:
            page = context.new_page()
            page.goto(html_path.resolve().as_uri())
            deadline = time.monotonic() + timeout_s
            last, since = -1, time.monotonic()
            while True:
                count = page.evaluate(_COUNT_OBJECTS_JS)
                now = time.monotonic()
                if count != last:
                    last, since = count, now
                elif count > 0 and now - since >= settle_s:
                    break
                if now > deadline:
                    if count > 0:
                        break
                    raise ViewerError(f"the page loaded no palmgrasp objects within {timeout_s:g} s")
                time.sleep(0.25)
            page.wait_for_timeout(500)
            page.screenshot(path=str(png_path))
        finally:
            context.close()
    return last


__all__ = [
    "BOX_PATH",
    "CHROMIUM",
    "CONES_PATH",
    "CRITICAL_PATH",
    "GRASPS",
    "GREEN",
    "HTML_MESHES",
    "LABEL_PATH",
    "MESHES",
    "NOT_A_GRASP_PATH",
    "PALMS_PATH",
    "RED",
    "ROBOT_PATH",
    "ROOT",
    "VIEW_MESHES",
    "FrictionCone",
    "GraspDrawing",
    "Scene",
    "ViewerError",
    "ViewerServer",
    "draw_box",
    "draw_cone",
    "draw_grasp",
    "draw_label",
    "draw_palm",
    "draw_robot",
    "friction_cone",
    "save_check_html",
    "save_html",
    "save_plan_html",
    "screenshot_html",
    "serve_until_interrupted",
    "set_camera",
    "short_reason",
    "show_check",
    "show_plan",
    "view_check",
    "view_plan",
    "write_html",
]
