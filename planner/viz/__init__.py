"""The grasp in meshcat: robot, box, palms, friction cones, live or as a saved page.

One concept per module, each building on the ones before it:

- :mod:`planner.viz.paths`: where everything is drawn in the scene tree (``palmgrasp/...``);
- :mod:`planner.viz.primitives`: the meshcat objects (box, obstacles, palm disk, cone,
  marker, the camera-facing sprite, the robot through pinocchio's visualizer);
- :mod:`planner.viz.label`: the verdict label;
- :mod:`planner.viz.grasp`: a palm pair with its cones, critical rim point and verdict;
- :mod:`planner.viz.server`: the meshcat server process, owned and stopped by PID;
- :mod:`planner.viz.export`: self-contained HTML pages and Chromium screenshots;
- :mod:`planner.viz.page`: the script every page gets (the camera's aim, the legend);
- :mod:`planner.viz.scene`: whole scenes of a plan, a checked palm pair or a robot setup
  at rest, framed from the first frame, shown live, served until Ctrl-C (``--view``) or
  saved (``--html``).

meshcat is imported only inside this package (lazily: importing it stays light). The cone
geometry it draws is numpy-only and lives in :mod:`planner.geometry.cones`.
"""

from .export import CHROMIUM, save_html, screenshot_html, write_html
from .grasp import GraspDrawing, Verdict, draw_grasp
from .label import draw_label, fit, label_extent
from .page import LEGEND, PAGE_SCRIPT
from .paths import (
    BOX_PATH,
    CAMERA_TARGET_PATH,
    CONES_PATH,
    CRITICAL_PATH,
    FRAMES_PATH,
    LABEL_PATH,
    NORMALS_PATH,
    NOT_A_GRASP_PATH,
    OBSTACLES_PATH,
    PALM_LABELS_PATH,
    PALMS_PATH,
    REACH_PATH,
    ROBOT_PATH,
    ROOT,
    TITLE_PATH,
)
from .primitives import (
    GREEN,
    MESHES,
    PALM_THICKNESS,
    RED,
    draw_arrow,
    draw_box,
    draw_cone,
    draw_frame,
    draw_obstacles,
    draw_palm,
    draw_point,
    draw_robot,
    draw_sphere,
)
from .scene import (
    HTML_MESHES,
    VIEW_MESHES,
    Scene,
    SetupScene,
    camera_pose,
    save_check_html,
    save_plan_html,
    save_setup_html,
    set_camera,
    show_check,
    show_plan,
    show_setup,
    view_check,
    view_plan,
    view_setup,
)
from .server import ViewerError, ViewerServer, check_port, free_port, serve_until_interrupted

__all__ = [
    "BOX_PATH",
    "CAMERA_TARGET_PATH",
    "CHROMIUM",
    "CONES_PATH",
    "CRITICAL_PATH",
    "FRAMES_PATH",
    "GREEN",
    "HTML_MESHES",
    "LABEL_PATH",
    "LEGEND",
    "MESHES",
    "NORMALS_PATH",
    "NOT_A_GRASP_PATH",
    "OBSTACLES_PATH",
    "PAGE_SCRIPT",
    "PALMS_PATH",
    "PALM_LABELS_PATH",
    "PALM_THICKNESS",
    "REACH_PATH",
    "RED",
    "ROBOT_PATH",
    "ROOT",
    "TITLE_PATH",
    "VIEW_MESHES",
    "GraspDrawing",
    "Scene",
    "SetupScene",
    "Verdict",
    "ViewerError",
    "ViewerServer",
    "camera_pose",
    "check_port",
    "draw_arrow",
    "draw_box",
    "draw_cone",
    "draw_frame",
    "draw_grasp",
    "draw_label",
    "draw_obstacles",
    "draw_palm",
    "draw_point",
    "draw_robot",
    "draw_sphere",
    "fit",
    "free_port",
    "label_extent",
    "save_check_html",
    "save_html",
    "save_plan_html",
    "save_setup_html",
    "screenshot_html",
    "serve_until_interrupted",
    "set_camera",
    "show_check",
    "show_plan",
    "show_setup",
    "view_check",
    "view_plan",
    "view_setup",
    "write_html",
]
