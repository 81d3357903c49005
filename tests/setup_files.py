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
