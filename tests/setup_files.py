"""Helpers for tests that write robot setup files: a valid user setup as a dict and a TOML writer.

The TOML writer emits dotted keys (``arms.left.palm.parent = "tool0"``), which TOML
reads exactly like nested tables, so a test edits a plain dict and writes it.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

from planner.robot_setup import example_robot_data_dir

UR5_URDF = example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf"
PANDA_URDF = example_robot_data_dir() / "panda_description/urdf/panda.urdf"
BAXTER_URDF = example_robot_data_dir() / "baxter_description/urdf/baxter.urdf"
UR5_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
BAXTER_JOINTS = ["s0", "s1", "e0", "e1", "w0", "w1", "w2"]


def ur5_setup() -> dict[str, Any]:
    """A valid two-copy setup of a user's own file: UR5s by absolute path (source = "file")."""
    arm = {
        "urdf": {"source": "file", "path": str(UR5_URDF)},
        "joints": list(UR5_JOINTS),
        "rest": [0.0, -1.2, 1.5, -0.3, 0.1, 1.5],
        "palm": {"parent": "tool0", "mount": {"xyz": [0.0, 0.0, 0.01], "rpy": [0.0, 0.0, 0.0]},
                 "replaces": ["ee_link"]},
    }
    left = copy.deepcopy(arm) | {"prefix": "l_", "base": {"xyz": [0.0, 0.5, 0.0], "rpy": [0.0, 0.0, 0.0]}}
    right = copy.deepcopy(arm) | {"prefix": "r_", "base": {"xyz": [0.0, -0.5, 0.0], "rpy": [0.0, 0.0, 0.3]}}
    return {
        "description": "two UR5 arms from a user's setup file",
        "palm": {"radius_m": 0.05, "thickness_m": 0.01},
        "arms": {"left": left, "right": right},
    }


def baxter_setup() -> dict[str, Any]:
    """A valid one-URDF setup (Baxter, example-robot-data), as a dict."""
    def arm(side: str, s: str) -> dict[str, Any]:
        return {
            "joints": [f"{side}_{j}" for j in BAXTER_JOINTS],
            "rest": [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0],
            "locked": {f"{s}_gripper_l_finger_joint": 0.0, f"{s}_gripper_r_finger_joint": 0.0},
            "palm": {"parent": f"{side}_hand_link", "mount": {"xyz": [0.0, 0.0, 0.02]},
                     "replaces": [f"{side}_gripper_base_link"]},
        }
    return {
        "description": "Baxter",
        "urdf": {"source": "example-robot-data", "path": "baxter_description/urdf/baxter.urdf"},
        "locked": {"head_pan": 0.0},
        "palm": {"radius_m": 0.08, "thickness_m": 0.02},
        "arms": {"left": arm("left", "l"), "right": arm("right", "r")},
    }


def link_xml(name: str, box: bool = True) -> str:
    """A URDF <link>, with a small box collision unless ``box`` is False."""
    geometry = '<collision><geometry><box size="0.05 0.05 0.05"/></geometry></collision>' if box else ""
    return f'<link name="{name}">{geometry}</link>'


def joint_xml(name, jtype, parent, child, xyz="0 0 0.1", axis="0 0 1", limit=(-2.0, 2.0)) -> str:
    """A URDF <joint> (origin rpy 0.1 0.2 0.3 so that no placement is trivial)."""
    lim = f'<limit lower="{limit[0]}" upper="{limit[1]}" effort="1" velocity="1"/>' if limit else ""
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>{lim}</joint>')


def two_arm_urdf(tmp_path: Path, extra: str = "", first_type: str = "continuous") -> Path:
    """A torso with two 3-joint arms (continuous + revolute + prismatic) and a locked waist."""
    parts = [link_xml("torso"), link_xml("chest"),
             joint_xml("waist", "revolute", "torso", "chest", limit=(-1.0, 1.0))]
    for side, y in (("a", 0.3), ("b", -0.3)):
        parts += [
            link_xml(f"{side}1"), link_xml(f"{side}2"), link_xml(f"{side}3"),
            link_xml(f"{side}_tool", box=False), link_xml(f"{side}_gripper"),
            joint_xml(f"{side}_j1", first_type, "chest", f"{side}1", xyz=f"0 {y} 0.5", axis="1 0 0",
                      limit=None if first_type == "continuous" else (-2.0, 2.0)),
            joint_xml(f"{side}_j2", "revolute", f"{side}1", f"{side}2", axis="0.6 0 0.8"),
            joint_xml(f"{side}_j3", "prismatic", f"{side}2", f"{side}3", axis="0 0 1", limit=(0.0, 0.2)),
            joint_xml(f"{side}_toolj", "fixed", f"{side}3", f"{side}_tool"),
            joint_xml(f"{side}_gripj", "fixed", f"{side}_tool", f"{side}_gripper"),
        ]
    path = tmp_path / "robot.urdf"
    path.write_text('<robot name="twoarm">' + "".join(parts) + extra + "</robot>")
    return path


def two_arm_setup(urdf: Path) -> dict:
    """A one-URDF setup of :func:`two_arm_urdf`: arms "left" (a_*) and "right" (b_*), waist locked at 0.4."""
    def arm(side: str) -> dict:
        return {"joints": [f"{side}_j1", f"{side}_j2", f"{side}_j3"], "rest": [0.5, -0.2, 0.1],
                "palm": {"parent": f"{side}_tool", "mount": {"xyz": [0, 0, 0.01], "rpy": [0.1, 0, 0]},
                         "replaces": [f"{side}_gripper"]}}
    return {"description": "two 3-joint arms", "urdf": {"source": "file", "path": str(urdf)},
            "locked": {"waist": 0.4}, "palm": {"radius_m": 0.04, "thickness_m": 0.01},
            "arms": {"left": arm("a"), "right": arm("b")}}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):  # only reached for empty tables
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def to_toml(d: dict[str, Any], prefix: str = "") -> str:
    """TOML text of a nested dict, written as dotted keys."""
    lines = []
    for k, v in d.items():
        key = f"{prefix}{json.dumps(k)}"
        if isinstance(v, dict) and v:
            lines.append(to_toml(v, key + "."))
        else:
            lines.append(f"{key} = {_value(v)}")
    return "\n".join(lines)


def write_setup(folder: Path, setup: dict[str, Any], name: str = "mysetup") -> Path:
    """Write ``setup`` as ``folder/<name>.toml`` and return the path."""
    path = folder / f"{name}.toml"
    path.write_text(to_toml(setup) + "\n")
    return path
