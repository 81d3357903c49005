"""Grasp problems: a box, a friction coefficient, a palm radius and a robot, as small files.

The built-in problems live in ``problems/*.toml`` (see :func:`planner.data.data_dir`) and
are shared by the CLI, the examples, the tests and the benchmarks. Format::

    description = "A 30 x 40 x 30 cm carton in front of Baxter"
    robot = "baxter"            # a built-in setup name or a path to a setup file
    mu = 0.5                    # friction coefficient [1], > 0
    palm_radius_m = 0.06        # [m], > 0
    faces = ["+y", "-y"]        # optional: force the face of each arm (robot's arm order)

    [box]
    size_m = [0.30, 0.40, 0.30]   # edge lengths along the box's own axes [m]
    position_m = [0.75, 0.0, 0.10]  # box centre in the robot setup's world frame [m]
    rpy_rad = [0.0, 0.0, 0.3]       # optional, URDF roll-pitch-yaw [rad]

    table_height_m = 0.0        # optional: a support plane z = height the robot stays above [m]
    [[obstacles]]               # optional, repeatable: boxes the arms must avoid
    size_m = [0.4, 0.1, 0.5]
    position_m = [0.6, 0.5, 0.25]
    rpy_rad = [0.0, 0.0, 0.0]

    [expect]                    # optional: what the tests assert about this problem
    success = true
    reason_contains = "too narrow"   # for problems that must fail, a phrase of the reason
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .box import FACE_NAMES, Box
from .data import data_dir
from .exceptions import InputError
from .obstacles import Obstacles
from .transforms import pose_from_xyz_rpy

DEFAULT_PROBLEM = "baxter_carton"
"""The problem ``palmgrasp plan`` solves when given none."""

_TOP_KEYS = {"description", "robot", "mu", "palm_radius_m", "faces", "box", "table_height_m", "obstacles", "expect"}
_BOX_KEYS = {"size_m", "position_m", "rpy_rad"}
_EXPECT_KEYS = {"success", "reason_contains"}


@dataclass(frozen=True)
class GraspProblem:
    """One grasp problem.

    Attributes:
        name: The file's stem (``"baxter_carton"``).
        description: One line for people.
        robot: Robot setup name or path.
        box: The object's bounding box in the setup's world frame.
        mu: Friction coefficient.
        palm_radius: Palm radius [m].
        faces: Forced face of each arm (robot's arm order), or None to search all pairs.
        obstacles: The support table and obstacle boxes.
        expect: What the tests assert (``success``, ``reason_contains``); may be empty.
        path: The file it was read from.
    """

    name: str
    description: str
    robot: str
    box: Box
    mu: float
    palm_radius: float
    faces: tuple[str, str] | None = None
    obstacles: Obstacles = field(default_factory=Obstacles)
    expect: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


def available_problems() -> tuple[str, ...]:
    """Names of the built-in problems, sorted."""
    return tuple(sorted(p.stem for p in data_dir("problems").glob("*.toml")))


def problem_path(name_or_path: str | os.PathLike) -> Path:
    """The file of a built-in problem name, or ``name_or_path`` itself if it is a file.

    Raises:
        InputError: If it is neither (the message lists the built-in problems).
    """
    text = os.fspath(name_or_path)
    candidate = Path(text)
    if candidate.suffix == ".toml" or os.sep in text:
        if not candidate.is_file():
            raise InputError("problem", f"no such problem file: {candidate}")
        return candidate
    builtin = data_dir("problems") / f"{text}.toml"
    if not builtin.is_file():
        raise InputError("problem", f"unknown problem {text!r}; built-in problems: "
                                    f"{', '.join(available_problems())} (or give a path to a .toml file)")
    return builtin


def load_problem(name_or_path: str | os.PathLike) -> GraspProblem:
    """Read a problem file (see the module docstring for the format).

    Raises:
        InputError: If the file is missing, is not valid TOML, or a key is missing,
            unknown or out of range (the message names the file and the key).
    """
    path = problem_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(str(path), f"not valid TOML: {e}") from e

    def bad(key: str, message: str) -> InputError:
        return InputError(f"{path}: {key}", message)

    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise bad(sorted(unknown)[0], f"unknown key; valid keys: {', '.join(sorted(_TOP_KEYS))}")
    for key in ("robot", "mu", "palm_radius_m", "box"):
        if key not in data:
            raise bad(key, "missing")
    box = _box(data["box"], bad, "box")
    table = data.get("table_height_m")
    if table is not None and (isinstance(table, bool) or not isinstance(table, int | float)
                              or not math.isfinite(table)):
        raise bad("table_height_m", f"must be a finite number [m], got {table!r}")
    entries = data.get("obstacles", [])
    if not isinstance(entries, list):
        raise bad("obstacles", "must be an array of tables ([[obstacles]] with size_m, position_m, rpy_rad)")
    obstacles = Obstacles(table_height_m=table,
                          boxes=tuple(_box(e, bad, f"obstacles[{i}]") for i, e in enumerate(entries)))
    mu, palm_radius = data["mu"], data["palm_radius_m"]
    for key, value in (("mu", mu), ("palm_radius_m", palm_radius)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
            raise bad(key, f"must be a number > 0, got {value!r}")
    if not isinstance(data["robot"], str) or not data["robot"]:
        raise bad("robot", f"must be a robot setup name or path, got {data['robot']!r}")
    faces = data.get("faces")
    if faces is not None:
        if (not isinstance(faces, list) or len(faces) != 2 or any(f not in FACE_NAMES for f in faces)
                or faces[0][1] != faces[1][1] or faces[0] == faces[1]):
            raise bad("faces", f"must be two opposite faces of {', '.join(FACE_NAMES)} (e.g. [\"+y\", \"-y\"]), "
                               f"got {faces!r}")
        faces = (faces[0], faces[1])
    expect = data.get("expect", {})
    if not isinstance(expect, dict) or set(expect) - _EXPECT_KEYS:
        raise bad("expect", f"must be a table with keys among {', '.join(sorted(_EXPECT_KEYS))}")
    if not isinstance(expect.get("success", False), bool):
        raise bad("expect.success", f"must be true or false, got {expect['success']!r}")
    if not isinstance(expect.get("reason_contains", ""), str):
        raise bad("expect.reason_contains", f"must be a string, got {expect['reason_contains']!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise bad("description", "must be a string")
    robot = data["robot"]
    if not os.path.isabs(robot) and (os.sep in robot or robot.endswith(".toml")):
        robot = str((path.parent / robot).resolve())  # a setup path relative to the problem file
    return GraspProblem(name=path.stem, description=description, robot=robot, box=box, mu=mu,
                        palm_radius=palm_radius, faces=faces, obstacles=obstacles, expect=dict(expect), path=path)


def _box(table: object, bad, key: str) -> Box:
    """A Box from a ``{size_m, position_m, rpy_rad}`` table of a problem file."""
    if not isinstance(table, dict):
        raise bad(key, "must be a table with size_m, position_m and optionally rpy_rad")
    unknown = set(table) - _BOX_KEYS
    if unknown:
        raise bad(f"{key}.{sorted(unknown)[0]}", f"unknown key; valid keys: {', '.join(sorted(_BOX_KEYS))}")
    for name in ("size_m", "position_m"):
        if name not in table:
            raise bad(f"{key}.{name}", "missing")
    pose = pose_from_xyz_rpy(_triple(table["position_m"], bad, f"{key}.position_m", "position"),
                             _triple(table.get("rpy_rad", [0.0, 0.0, 0.0]), bad, f"{key}.rpy_rad", "rpy"))
    size = _triple(table["size_m"], bad, f"{key}.size_m", "size")
    for i, v in enumerate(size):
        if v <= 0.0:
            raise bad(f"{key}.size_m", f"size[{i}] must be > 0 m, got {v!r}")
    return Box(size=size, pose=pose)


def _triple(value: object, bad, key: str, label: str) -> list[float]:
    if not isinstance(value, list) or len(value) != 3:
        raise bad(key, f"must be a list of three numbers, got {value!r}")
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise bad(key, f"{label}[{i}] must be a finite number, got {v!r}")
    return [float(v) for v in value]
