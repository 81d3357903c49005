"""The meshcat objects palmgrasp draws: box, obstacles, palm disk, cone, marker, sprite, robot.

Each ``draw_*`` function puts one object at its scene path (:mod:`planner.viz.paths`) and
returns that path. This module and :mod:`planner.viz.server` are the only places that
import meshcat (lazily, so importing :mod:`planner.viz` stays light); the three.js
specifics live here too: cylinders along local +y, meshcat 0.3.2's row-major
``intrinsic_transform``, and a camera-facing ``Sprite`` (which meshcat's Python side does
not offer) lowered by hand for the label.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..exceptions import InputError
from ..geometry.cones import frame_with_z
from ..transforms import as_transform
from ..validation import as_positive
from .paths import BOX_PATH, CONES_PATH, OBSTACLES_PATH, PALMS_PATH, ROBOT_PATH

GREEN = 0x2CA02C
"""Colour of a cone that contains the other palm (in a grasp), and of the verdict of a grasp."""
RED = 0xD62728
"""Colour of a cone the other palm leaves (or of a failed plan), and of the "NOT A GRASP" verdict."""
PALM_COLOUR = 0x1F3A93
"""Colour of a palm disk (deep blue)."""
BOX_COLOUR = 0xC8A165
CRITICAL_COLOUR = 0xFFD700
"""The marker of the rim point that sets the margin (gold)."""

CONE_OPACITY = 0.35
BOX_OPACITY = 0.4
OBSTACLE_COLOUR = 0x808080
TABLE_COLOUR = 0x8B5A2B
NORMAL_COLOUR = 0x1F77B4
"""Colour of a palm normal arrow (the robot setup view); red when it points into its own arm."""
REACH_COLOUR = 0x9467BD
"""Colour of a reach sphere's wireframe."""
AXIS_COLOURS = (0xFF0000, 0x00C000, 0x0000FF)
"""Colours of a frame's x, y and z axes."""
PALM_THICKNESS = 0.004
"""Drawn thickness [m] of a palm disk; it lies behind the contact plane (z in [-t, 0])."""

MESHES = ("visual", "collision", "none")
"""Robot geometry choices: the visual meshes (Collada files, faithful, heavy), the
collision geometry (mostly primitives; a small page), or no robot."""

# meshcat (three.js) cylinders run along their local +y; this maps local -y (apex -> base
# of a cylinder with radiusTop = 0) onto +z and puts the apex (local y = +h/2) at the origin.
_Y_TO_MINUS_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def meshcat_geometry():
    """``meshcat.geometry``, imported on first use."""
    import meshcat.geometry as g

    return g


def check_vis(vis: Any) -> Any:
    """``vis`` if it looks like a ``meshcat.Visualizer``.

    Raises:
        InputError: If it does not.
    """
    if not (hasattr(vis, "__getitem__") and hasattr(vis, "window")):
        raise InputError("vis", f"expected a meshcat.Visualizer, got {type(vis).__name__}")
    return vis


def check_name(name: object) -> str:
    """``name`` if it can name one scene node (non-empty, no ``/``, no surrounding spaces).

    Raises:
        InputError: If it cannot.
    """
    if not isinstance(name, str) or not name or "/" in name or name.strip() != name:
        raise InputError("name", f"expected a non-empty scene name without '/' or surrounding spaces, "
                                 f"got {name!r}")
    return name


def finite_point(value: object, field: str) -> np.ndarray:
    """``value`` as a finite 3-vector [m].

    Raises:
        InputError: If it is not one (the message names ``field``).
    """
    p = np.asarray(value, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError(field, f"expected a finite 3-vector [m], got {p.tolist()}")
    return p


def nonzero_direction(value: object, field: str) -> np.ndarray:
    """``value`` as a finite, non-zero 3-vector (not normalised).

    Raises:
        InputError: If it is not one (the message names ``field``).
    """
    d = np.asarray(value, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-12:
        raise InputError(field, f"expected a finite non-zero 3-vector, got {d.tolist()}")
    return d


def material(colour: int, opacity: float = 1.0):
    """A Lambert material of ``colour`` (0xRRGGBB); translucent (no depth writes) when ``opacity < 1``."""
    g = meshcat_geometry()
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
    g = meshcat_geometry()
    vis = check_vis(vis)
    if not (hasattr(box, "size") and hasattr(box, "pose")):
        raise InputError("box", f"expected a planner.box.Box, got {type(box).__name__}")
    size = [as_positive(s, f"box.size[{i}]", unit="m") for i, s in enumerate(box.size)]
    node = vis[path]
    node.set_object(g.Box(size), material(colour, opacity))
    node.set_transform(as_transform(box.pose, "box.pose"))
    return path


def draw_obstacles(vis: Any, obstacles: Any, *, table_size_m: float = 2.0) -> list[str]:
    """Draw a plan's obstacles: each box grey at ``OBSTACLES_PATH/<i>``, the table as a
    ``table_size_m`` square slab 1 cm thick whose top is the table plane, at ``OBSTACLES_PATH/table``.

    Returns:
        The scene paths drawn.
    """
    from ..box import Box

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
    g = meshcat_geometry()
    vis = check_vis(vis)
    name = check_name(name)
    T = as_transform(T_world_palm, "T_world_palm")
    a = as_positive(palm_radius, "palm_radius", unit="m")
    Disk = _intrinsic(g.Cylinder, _Y_TO_MINUS_Z, np.array([0.0, 0.0, -0.5 * PALM_THICKNESS]))
    path = f"{PALMS_PATH}/{name}"
    node = vis[path]
    node.set_object(Disk(PALM_THICKNESS, a), material(colour))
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
    g = meshcat_geometry()
    vis = check_vis(vis)
    name = check_name(name)
    apex = finite_point(apex, "apex")
    axis = nonzero_direction(axis, "axis")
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
    node.set_object(Cone(length, radiusTop=0.0, radiusBottom=radius), material(colour, opacity))
    node.set_transform(T)
    vis[f"{path}/apex"].set_object(g.Sphere(max(0.004, 0.03 * length)), material(colour))
    return path


def draw_point(vis: Any, path: str, point: object, radius: float, colour: int) -> str:
    """Mark ``point`` [m] with an opaque sphere of ``radius`` [m] at ``path``; returns the path."""
    g = meshcat_geometry()
    node = vis[path]
    node.set_object(g.Sphere(radius), material(colour))
    T = np.eye(4)
    T[:3, 3] = point
    node.set_transform(T)
    return path


def draw_arrow(vis: Any, path: str, origin: object, direction: object, length: float, colour: int, *,
               radius: float | None = None) -> str:
    """An arrow from ``origin`` [m] along ``direction`` (normalised here), ``length`` [m] long:
    a shaft and a cone head, at ``path`` (origin at the tail, z along the arrow); returns the path.

    Raises:
        InputError: Non-finite origin, a zero direction or a length <= 0.
    """
    g = meshcat_geometry()
    vis = check_vis(vis)
    origin = finite_point(origin, "origin")
    direction = nonzero_direction(direction, "direction")
    length = as_positive(length, "length", unit="m")
    r = 0.02 * length if radius is None else as_positive(radius, "radius", unit="m")
    head = min(0.25 * length, 8.0 * r)
    T = np.eye(4)
    T[:3, :3] = frame_with_z(direction)
    T[:3, 3] = origin
    node = vis[path]
    node.set_transform(T)
    # Cylinders run along local +y: turn them onto +z, centred where they belong along it.
    Shaft = _intrinsic(g.Cylinder, _Y_TO_MINUS_Z.T, np.array([0.0, 0.0, 0.5 * (length - head)]))
    Head = _intrinsic(g.Cylinder, _Y_TO_MINUS_Z.T, np.array([0.0, 0.0, length - 0.5 * head]))
    node["shaft"].set_object(Shaft(length - head, r), material(colour))
    node["head"].set_object(Head(head, radiusTop=0.0, radiusBottom=2.5 * r), material(colour))
    return path


def draw_frame(vis: Any, path: str, T_world_frame: object, length: float = 0.1) -> str:
    """A frame's axes at ``path``: x red, y green, z blue arrows ``length`` [m] long; returns the path."""
    vis = check_vis(vis)
    T = as_transform(T_world_frame, "T_world_frame")
    for axis, name, colour in zip(range(3), "xyz", AXIS_COLOURS, strict=True):
        draw_arrow(vis, f"{path}/{name}", T[:3, 3], T[:3, axis], length, colour, radius=0.04 * length)
    return path


def draw_sphere(vis: Any, path: str, centre: object, radius: float, colour: int, *, opacity: float = 0.25,
                wireframe: bool = True) -> str:
    """A sphere of ``radius`` [m] at ``centre`` [m] (a translucent wireframe by default); returns the path."""
    g = meshcat_geometry()
    vis = check_vis(vis)
    c = finite_point(centre, "centre")
    node = vis[path]
    node.set_object(g.Sphere(as_positive(radius, "radius", unit="m")),
                    g.MeshBasicMaterial(color=int(colour), opacity=float(opacity), transparent=opacity < 1.0,
                                        wireframe=bool(wireframe), depthWrite=False))
    T = np.eye(4)
    T[:3, 3] = c
    node.set_transform(T)
    return path


def sprite(fields: dict, texture: dict | None, scale: tuple[float, float], render_order: int):
    """A camera-facing three.js Sprite (``scale`` [m] wide and high) with the given
    SpriteMaterial fields and optional texture (what :func:`planner.viz.label.draw_label` draws)."""
    g = meshcat_geometry()

    class Texture(g.Texture):
        def lower(self, object_data):
            return {"uuid": self.uuid, **texture}

    class SpriteMaterial(g.Material):
        def lower(self, object_data):
            out = {"uuid": self.uuid, "type": "SpriteMaterial", "transparent": True, "depthTest": False,
                   **fields}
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
    from ..exceptions import RobotError

    vis = check_vis(vis)
    if meshes not in MESHES:
        raise InputError("meshes", f"must be one of {list(MESHES)}, got {meshes!r}")
    if meshes == "none":
        return None
    geometry = robot_model.visual_model if meshes == "visual" else robot_model.collision_model
    if geometry is None:
        raise RobotError(f"robot model has no {meshes} geometry (load it with visuals=True)")
    palms = {p.frame for p in getattr(robot_model, "palms", {}).values()}
    if meshes == "collision" and palms:  # the palm bodies in the visual model's colour, not black
        from ..robot_model import PALM_COLOR

        geometry = geometry.copy()
        for obj in geometry.geometryObjects:
            if obj.name in palms:
                obj.meshColor = PALM_COLOR.copy()
    q = robot_model.configuration(theta)
    from pinocchio.visualize import MeshcatVisualizer

    viz = MeshcatVisualizer(robot_model.model, collision_model=None, visual_model=geometry)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROBOT_PATH)
    viz.display(q)
    return viz
