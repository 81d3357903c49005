"""The grasp in meshcat: robot, box, palms, friction cones, live or as a saved page.

One concept per module, each building on the ones before it:

- :mod:`planner.viz.paths`: where everything is drawn in the scene tree (``palmgrasp/...``);
- :mod:`planner.viz.primitives`: the meshcat objects (box, obstacles, palm disk, cone,
  marker, the camera-facing sprite, the robot through pinocchio's visualizer);
- :mod:`planner.viz.label`: the verdict label;
- :mod:`planner.viz.grasp`: a palm pair with its cones, critical rim point and verdict;
- :mod:`planner.viz.server`: the meshcat server process, owned and stopped by PID;
- :mod:`planner.viz.export`: self-contained HTML pages and Chromium screenshots;
- :mod:`planner.viz.scene`: whole scenes of a plan or a checked palm pair, shown live,
  served until Ctrl-C (``--view``) or saved (``--html``).

meshcat is imported only inside this package (lazily: importing it stays light). The cone
geometry it draws is numpy-only and lives in :mod:`planner.geometry.cones`.
"""

from .export import CHROMIUM, save_html, screenshot_html, write_html
from .grasp import GraspDrawing, Verdict, draw_grasp
from .label import draw_label, fit
from .paths import (
    BOX_PATH,
    CONES_PATH,
    CRITICAL_PATH,
    LABEL_PATH,
    NOT_A_GRASP_PATH,
    OBSTACLES_PATH,
    PALMS_PATH,
    ROBOT_PATH,
    ROOT,
)
from .primitives import (
    GREEN,
    MESHES,
    PALM_THICKNESS,
    RED,
    draw_box,
    draw_cone,
    draw_obstacles,
    draw_palm,
    draw_point,
    draw_robot,
)
from .scene import (
    HTML_MESHES,
    VIEW_MESHES,
    Scene,
    save_check_html,
    save_plan_html,
    set_camera,
    show_check,
    show_plan,
    view_check,
    view_plan,
)
from .server import ViewerError, ViewerServer, check_port, free_port, serve_until_interrupted

__all__ = [
    "BOX_PATH",
    "CHROMIUM",
    "CONES_PATH",
    "CRITICAL_PATH",
    "GREEN",
    "HTML_MESHES",
    "LABEL_PATH",
    "MESHES",
    "NOT_A_GRASP_PATH",
    "OBSTACLES_PATH",
    "PALMS_PATH",
    "PALM_THICKNESS",
    "RED",
    "ROBOT_PATH",
    "ROOT",
    "VIEW_MESHES",
    "GraspDrawing",
    "Scene",
    "Verdict",
    "ViewerError",
    "ViewerServer",
    "check_port",
    "draw_box",
    "draw_cone",
    "draw_grasp",
    "draw_label",
    "draw_obstacles",
    "draw_palm",
    "draw_point",
    "draw_robot",
    "fit",
    "free_port",
    "save_check_html",
    "save_html",
    "save_plan_html",
    "screenshot_html",
    "serve_until_interrupted",
    "set_camera",
    "show_check",
    "show_plan",
    "view_check",
    "view_plan",
    "write_html",
]
