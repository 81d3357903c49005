"""Where palmgrasp's drawing lives in the meshcat scene tree.

Paths are below the visualizer's root, i.e. ``/meshcat/palmgrasp/...`` in the page's
``window.viewer.scene_tree``; each node's transform is the pose named:

=================================  ======================================================
``palmgrasp/box``                  box centre, ``T_world_box``; child ``<object>`` is the box
``palmgrasp/obstacles/<i>``        obstacle box ``i`` at its pose (grey)
``palmgrasp/obstacles/table``      the table: a slab whose top face is the table plane
``palmgrasp/palms/<name>``         palm frame ``T_world_palm`` (disk behind the contact plane)
``palmgrasp/cones/<name>``         cone frame: origin at the apex, z along the cone axis
``palmgrasp/cones/<name>/apex``    small sphere at the apex (the palm's focal point)
``palmgrasp/critical``             the rim point that sets the margin
``palmgrasp/label``                the verdict text ("FCGC, margin ..." / "NOT A GRASP ...")
``palmgrasp/palm_labels/<name>``   the name of a palm's arm, beside the palm
``palmgrasp/camera_target``        empty node: where the camera looks (the page aims it there)
``palmgrasp/frames/<name>``        a palm frame's axes (robot setup view): x red, y green, z blue
``palmgrasp/normals/<name>``       a palm's normal at rest (red when it points into its own arm)
``palmgrasp/reach/<name>``         an arm's reach sphere (wireframe)
``palmgrasp/title``                a robot setup view's label (its name, whether the mounts look right)
``palmgrasp/not_a_grasp``          present (an empty group) only when the scene is not a grasp
``palmgrasp/robot/visuals/..``     the robot's meshes (pinocchio's meshcat visualizer)
=================================  ======================================================

The page script (:data:`planner.viz.page.PAGE_SCRIPT`) and the object count of
:func:`planner.viz.export.screenshot_html` look for :data:`ROOT` by name.
"""

from __future__ import annotations

ROOT = "palmgrasp"
"""Top scene node of everything palmgrasp draws."""

BOX_PATH = f"{ROOT}/box"
OBSTACLES_PATH = f"{ROOT}/obstacles"
PALMS_PATH = f"{ROOT}/palms"
CONES_PATH = f"{ROOT}/cones"
CRITICAL_PATH = f"{ROOT}/critical"
LABEL_PATH = f"{ROOT}/label"
NOT_A_GRASP_PATH = f"{ROOT}/not_a_grasp"
ROBOT_PATH = f"{ROOT}/robot"
PALM_LABELS_PATH = f"{ROOT}/palm_labels"
CAMERA_TARGET_PATH = f"{ROOT}/camera_target"
FRAMES_PATH = f"{ROOT}/frames"
NORMALS_PATH = f"{ROOT}/normals"
REACH_PATH = f"{ROOT}/reach"
TITLE_PATH = f"{ROOT}/title"
