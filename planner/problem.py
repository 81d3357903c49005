"""The grasp problem: one frozen, self-validating object that every stage of the pipeline takes.

A :class:`GraspProblem` holds everything a plan is made from besides the robot's posture:
the box, the friction coefficient, the palm radius, how far the palm centres keep inside
the face edges, the obstacles, forced faces, the robot it is meant for, and what it is
called. It validates itself once, when it is made; the planner, the NLP, the
verification, the baselines, the benchmark and the viewer read it whole.

Problems are also small files, TOML or JSON with the same keys; the built-in ones live in
``problems/*.toml`` (see :func:`planner.data.data_dir`) and are shared by the CLI, the
examples, the tests and the benchmarks. Format::

    description = "A 30 x 40 x 30 cm carton in front of Baxter"
    robot = "baxter"            # optional: a built-in setup name or a path to a setup file
    mu = 0.5                    # friction coefficient [1], > 0
    # palm_radius_m = 0.06      # optional contact radius [m], > 0 and <= the robot's palm radius;
                                # default: the robot's palm (RobotModel.palms[arm].radius_m)
    face_inset_m = 0.06         # optional [m], >= 0: palm centre inside the face edges (default: the radius)
    mass_kg = 2.0               # optional [kg], >= 0: the load the arms must hold (default: no load analysis)
    com_box_m = [0.0, 0.0, 0.05]  # optional: centre of mass in the box frame [m] (default: the box centre)
    safety_factor = 1.5         # optional [1], >= 1: the contacts must hold this multiple of the load
    disturbance_wrench = [0, 0, 0, 0, 0, 0]  # optional: extra wrench on the box at its centre of mass,
                                # world axes [N, N, N, N m, N m, N m] (scaled by the safety factor too)
    faces = ["+y", "-y"]        # optional: force the face of each arm (robot's arm order),
                                # or a table {left = "+y", right = "-y"}

    [box]
    size_m = [0.30, 0.40, 0.30]   # edge lengths along the box's own axes [m]
    position_m = [0.75, 0.0, 0.10]  # box centre in the robot setup's world frame [m]
    rpy_rad = [0.0, 0.0, 0.3]       # optional, URDF roll-pitch-yaw [rad]
    # or, instead of position_m and rpy_rad: pose = 4 rows of the 4x4 T_world_box

    table_height_m = 0.0        # optional: a support plane z = height the robot stays above [m]
    [[obstacles]]               # optional, repeatable: boxes the arms must avoid
    size_m = [0.4, 0.1, 0.5]
    position_m = [0.6, 0.5, 0.25]

    [labels]                    # optional: free-form strings (the benchmark's classes); unused by the planner
    position_class = "far"

    [expect]                    # optional: what the tests assert about this problem
    success = true
    reason_contains = "too narrow"   # for problems that must fail, a phrase of the reason

``name`` (optional key) defaults to the file's stem.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .box import FACE_NAMES, Box
from .data import data_dir
from .exceptions import InputError, RobotError
from .fields import Fields, did_you_mean, is_file, parse_document, read_document
from .obstacles import MAX_BOXES, Obstacles
from .robot_setup import resolve_setup_file
from .transforms import as_transform, matrix_to_rpy, pose_from_xyz_rpy
from .validation import (
    LENGTH_RANGE_M,
    MU_RANGE,
    POSITION_LIMIT_M,
    as_friction,
    as_length,
    as_nonnegative,
    as_number,
    as_vector,
    clip,
    describe,
    short_repr,
)

DEFAULT_PROBLEM = "baxter_carton"
"""The problem ``palmgrasp plan`` solves when given none."""

_TOP_KEYS = ("name", "description", "robot", "mu", "palm_radius_m", "face_inset_m", "faces", "box",
             "table_height_m", "obstacles", "mass_kg", "com_box_m", "safety_factor", "disturbance_wrench", "labels",
             "expect")
_BOX_KEYS = ("size_m", "position_m", "rpy_rad", "pose")
_EXPECT_KEYS = ("success", "reason_contains")
_READ_ONLY = ("labels", "expect", "faces")  # the fields held as read-only mappings (faces: when given by arm)
_COORDINATE = (-POSITION_LIMIT_M, POSITION_LIMIT_M)


@dataclass(frozen=True)
class GraspProblem:
    """One grasp problem: what to hold and under which conditions (the robot's posture aside).

    Construct it in code with the two required fields (every other one has a default)::

        GraspProblem(box=Box((0.3, 0.4, 0.3), T_world_box), mu=0.5)

    **One palm.** The palm is the robot's: its radius is ``RobotModel.palms[arm].radius_m``
    (the setup file's ``[palm] radius_m``). ``palm_radius`` None (the default) means that
    radius; :meth:`for_robot` (called once by :meth:`GraspPlanner.plan
    <planner.plan.GraspPlanner.plan>` before anything else) returns the problem with it
    filled in, and every later stage (the candidates' bounds, the inset, the NLP, the
    exact margin and the verification, the palm disk of the collision checks, the viewer's
    palms and cones, the load analysis) reads that one number, ``plan.problem.palm_radius``.
    A problem may ask for a smaller *contact* radius explicitly (a palm whose contact pad is
    smaller than its disk); it must not exceed the robot's palm radius.

    **Load.** ``mass_kg`` None: no load analysis. Given, the planner keeps only postures
    whose joint torques hold the load within the URDF effort limits (:mod:`planner.load`).

    Attributes:
        box: The object's bounding box in the robot setup's world frame.
        mu: Friction coefficient between palm and object [1], > 0.
        palm_radius: Contact radius ``a`` of both palms [m], > 0; None: the robot's palm
            radius (resolved by :meth:`for_robot`). See "One palm" above.
        face_inset_m: Distance [m] the palm centre keeps from the face edges, >= 0;
            None: the palm radius (the whole palm disk rests on the face). See :attr:`inset_m`.
        obstacles: The support table and obstacle boxes the arms must avoid.
        faces: Forced face of each arm: a pair in the robot's arm order (``("+y", "-y")``)
            or a mapping ``{arm: face}``; the two faces are opposite. None: search every pair.
        robot: The robot setup it is meant for (a built-in name or a setup file path), or
            None for any robot.
        name: Short identifier (a problem file's stem).
        description: One line for people.
        source_file: The file it was read from, if any.
        labels: Free-form strings about the problem (the benchmark's position and rotation
            classes); the planner does not read them.
        expect: What the tests assert about it (``success``, ``reason_contains``).
        mass_kg: Mass of the object [kg], >= 0; None: no load analysis.
        com_box_m: Its centre of mass in the box frame [m] (inside the box); None: the box centre.
        safety_factor: The contact forces must hold this multiple of the load (gravity plus
            ``disturbance_wrench``) [1], >= 1.
        disturbance_wrench: An extra wrench on the object at its centre of mass, world axes,
            ``(fx, fy, fz, tx, ty, tz)`` [N, N m]; None: none.

    Raises:
        InputError: A field is of the wrong type or out of range (the message names it).
    """

    box: Box
    mu: float
    palm_radius: float | None = None
    face_inset_m: float | None = None
    obstacles: Obstacles = field(default_factory=Obstacles)
    faces: tuple[str, str] | Mapping[str, str] | None = None
    robot: str | None = None
    name: str = ""
    description: str = ""
    source_file: Path | None = None
    labels: Mapping[str, str] = field(default_factory=dict)
    expect: Mapping[str, Any] = field(default_factory=dict)
    mass_kg: float | None = None
    com_box_m: tuple[float, float, float] | None = None
    safety_factor: float = 1.0
    disturbance_wrench: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.box, Box):
            raise InputError("box", f"expected a planner.Box, got {describe(self.box)}")
        _set(self, "mu", as_friction(self.mu, "mu"))
        if self.palm_radius is not None:
            _set(self, "palm_radius", as_length(self.palm_radius, "palm_radius"))
        if self.face_inset_m is not None:
            _set(self, "face_inset_m", as_number(self.face_inset_m, "face_inset_m", nonnegative=True,
                                                 within=(0.0, LENGTH_RANGE_M[1]), unit="m"))
        if self.obstacles is None:
            _set(self, "obstacles", Obstacles())
        elif not isinstance(self.obstacles, Obstacles):
            raise InputError("obstacles", f"expected planner.Obstacles or None, got {describe(self.obstacles)}")
        _set(self, "faces", _faces(self.faces))
        if self.robot is not None:
            if not isinstance(self.robot, str | os.PathLike) or not os.fspath(self.robot):
                raise InputError("robot", f"expected a robot setup name or path, got {describe(self.robot)}")
            _set(self, "robot", os.fspath(self.robot))
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                raise InputError(key, f"expected a string, got {describe(getattr(self, key))}")
        if self.source_file is not None:
            if not isinstance(self.source_file, str | os.PathLike):
                raise InputError("source_file", f"expected a path or None, got {describe(self.source_file)}")
            _set(self, "source_file", Path(self.source_file))
        for key in ("labels", "expect"):
            value = getattr(self, key)
            if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
                raise InputError(key, f"expected a mapping with string keys, got {describe(value)}")
            _set(self, key, MappingProxyType(dict(value)))
        if not all(isinstance(v, str) for v in self.labels.values()):
            raise InputError("labels", f"values must be strings, got {describe(dict(self.labels))}")
        self._check_load()

    def _check_load(self) -> None:
        if self.mass_kg is not None:
            _set(self, "mass_kg", as_nonnegative(self.mass_kg, "mass_kg", unit="kg"))
        if self.com_box_m is not None:
            _set(self, "com_box_m", _com_inside(self.com_box_m, self.box, "com_box_m"))
        factor = as_number(self.safety_factor, "safety_factor", within=(1.0, math.inf))
        _set(self, "safety_factor", factor)
        if self.disturbance_wrench is not None:
            _set(self, "disturbance_wrench",
                 tuple(float(v) for v in as_vector(self.disturbance_wrench, 6, "disturbance_wrench")))

    @property
    def inset_m(self) -> float:
        """The inset in effect [m]: :attr:`face_inset_m`, or the palm radius when that is None.

        Raises:
            InputError: Neither is set yet (the palm radius is the robot's: see :meth:`for_robot`).
        """
        if self.face_inset_m is not None:
            return self.face_inset_m
        return self.contact_radius_m

    @property
    def contact_radius_m(self) -> float:
        """The contact radius ``a`` in effect [m] (:attr:`palm_radius` once resolved).

        Raises:
            InputError: The problem takes the robot's palm and is not resolved yet
                (:meth:`for_robot`; :meth:`GraspPlanner.plan <planner.plan.GraspPlanner.plan>` does it).
        """
        if self.palm_radius is None:
            raise InputError("palm_radius", "not resolved: the problem takes the robot's palm radius; "
                                            "use problem.for_robot(robot) (GraspPlanner.plan does)")
        return self.palm_radius

    @property
    def com_world(self) -> np.ndarray:
        """The object's centre of mass in the world frame [m] (the box centre by default)."""
        com = np.zeros(3) if self.com_box_m is None else np.asarray(self.com_box_m)
        return self.box.pose[:3, :3] @ com + self.box.pose[:3, 3]

    def __getstate__(self) -> dict[str, Any]:
        """The fields for :mod:`pickle`, the read-only mappings (``labels``, ``expect``, ``faces`` by arm) as dicts:
        the standard pickler refuses a ``MappingProxyType``, so without this a plan could not go to another process
        through ``multiprocessing`` or ``concurrent.futures``."""
        return {key: dict(value) if isinstance(value, MappingProxyType) else value for key, value in vars(self).items()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            _set(self, key, MappingProxyType(value) if isinstance(value, dict) and key in _READ_ONLY else value)

    def for_robot(self, robot: Any) -> GraspProblem:
        """This problem with the palm radius of ``robot`` filled in (the one-palm rule).

        Args:
            robot: A :class:`~planner.robot_model.RobotModel` (its ``palms[arm].radius_m``).

        Returns:
            ``self`` if :attr:`palm_radius` is set and fits, else a copy whose ``palm_radius``
            is the robot's palm radius (the larger of the two palms if they differ: a cone
            of a larger palm lies inside a smaller one's, so the FCGC stays conservative).

        Raises:
            InputError: An explicit ``palm_radius`` exceeds the robot's palm radius (the
                smaller palm's, when the two differ): the contact disk must lie on the palm.
        """
        radii = [float(palm.radius_m) for palm in robot.palms.values()]
        if self.palm_radius is None:
            # a copy with the radius set, not dataclasses.replace: the robot's radius is validated (its setup
            # file), every other field already was, and the re-validation is most of a warm re-plan's overhead
            resolved = object.__new__(type(self))
            resolved.__dict__.update(self.__dict__)  # (every field validated; its read-only mappings shared)
            _set(resolved, "palm_radius", max(radii))
            return resolved
        if self.palm_radius > min(radii) * (1.0 + 1e-12):
            raise InputError("palm_radius", f"a contact radius of {self.palm_radius:g} m exceeds the robot's palm "
                                            f"radius {min(radii):g} m (the setup's [palm] radius_m); give at most "
                                            f"that, or none to use the palm's")
        return self

    def forced_faces(self, arms: tuple[str, str]) -> dict[str, str] | None:
        """The forced face of each of ``arms`` (a robot's arm order), or None to search every pair.

        Raises:
            InputError: ``faces`` is a mapping that does not name exactly these arms.
        """
        if self.faces is None:
            return None
        if isinstance(self.faces, Mapping):
            if set(self.faces) != set(arms):
                raise InputError("faces", f"a mapping must name exactly the arms {list(arms)}, "
                                          f"got {sorted(self.faces)}")
            return {arm: self.faces[arm] for arm in arms}
        return dict(zip(arms, self.faces, strict=True))

    # ----------------------------------------------------------------------------------
    # Files

    def to_dict(self) -> dict[str, Any]:
        """The problem in the file format's keys (plain JSON types); :meth:`from_dict` reads it back.

        The box pose is written as ``position_m`` and the shortest ``rpy_rad`` that rebuilds
        it exactly, or as the 4x4 ``pose`` when no roll-pitch-yaw does.
        """
        out: dict[str, Any] = {}
        if self.name:
            out["name"] = self.name
        if self.description:
            out["description"] = self.description
        if self.robot is not None:
            out["robot"] = self.robot
        out["mu"] = self.mu
        if self.palm_radius is not None:
            out["palm_radius_m"] = self.palm_radius
        if self.face_inset_m is not None:
            out["face_inset_m"] = self.face_inset_m
        if self.faces is not None:
            out["faces"] = dict(self.faces) if isinstance(self.faces, Mapping) else list(self.faces)
        out["box"] = _box_dict(self.box)
        if self.obstacles.table_height_m is not None:
            out["table_height_m"] = self.obstacles.table_height_m
        if self.obstacles.boxes:
            out["obstacles"] = [_box_dict(b) for b in self.obstacles.boxes]
        if self.mass_kg is not None:
            out["mass_kg"] = self.mass_kg
        if self.com_box_m is not None:
            out["com_box_m"] = list(self.com_box_m)
        if self.safety_factor != 1.0:
            out["safety_factor"] = self.safety_factor
        if self.disturbance_wrench is not None:
            out["disturbance_wrench"] = list(self.disturbance_wrench)
        if self.labels:
            out["labels"] = dict(self.labels)
        if self.expect:
            out["expect"] = dict(self.expect)
        return out

    def to_json(self) -> str:
        """The problem as a JSON document (:meth:`to_dict`)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"

    def to_toml(self) -> str:
        """The problem as a TOML document in the format of the module docstring."""
        data = self.to_dict()
        tables = {k: data.pop(k) for k in ("box", "labels", "expect") if k in data}
        obstacles = data.pop("obstacles", [])
        lines = [f"{k} = {_toml_value(v)}" for k, v in data.items()]
        for key, table in tables.items():
            lines += ["", f"[{key}]", *(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in table.items())]
        for entry in obstacles:
            lines += ["", "[[obstacles]]", *(f"{k} = {_toml_value(v)}" for k, v in entry.items())]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "problem", source_file: Path | None = None,
                  name: str = "") -> GraspProblem:
        """Read a problem from the file format's keys (a parsed TOML or JSON document).

        Args:
            data: The document.
            where: What to call it in error messages (a file path).
            source_file: The file it came from; a relative ``robot`` path is taken relative
                to its folder.
            name: The name when the document has no ``name`` key.

        Raises:
            InputError: A key is missing, unknown or out of range (the message names
                ``where`` and the key).
        """
        return _read(data, where, source_file, name)

    @classmethod
    def from_toml(cls, text: str, *, where: str = "problem", source_file: Path | None = None,
                  name: str = "") -> GraspProblem:
        """Read a problem from TOML text (see :meth:`from_dict`)."""
        return cls.from_dict(parse_document(text, where, kind="TOML"), where=where, source_file=source_file,
                             name=name)

    @classmethod
    def from_json(cls, text: str, *, where: str = "problem", source_file: Path | None = None,
                  name: str = "") -> GraspProblem:
        """Read a problem from JSON text (see :meth:`from_dict`)."""
        return cls.from_dict(parse_document(text, where, kind="JSON"), where=where, source_file=source_file,
                             name=name)


def _set(problem: GraspProblem, key: str, value: object) -> None:
    object.__setattr__(problem, key, value)


def _com_inside(com: object, box: Box, field: str) -> tuple[float, float, float]:
    """A centre of mass in the box frame, checked to lie inside the box."""
    x = as_vector(com, 3, field)
    half = 0.5 * np.asarray(box.size)
    if np.any(np.abs(x) > half):
        raise InputError(field, f"must lie inside the box (|x_i| <= {half.tolist()} m), got {x.tolist()}")
    return tuple(float(v) for v in x)


def _faces(faces: object) -> tuple[str, str] | Mapping[str, str] | None:
    """Validated forced faces: None, an ordered pair, or a read-only mapping ``{arm: face}``.

    A pair is a list or tuple (or a 1-D numpy array of strings) in the robot's arm order; a
    set is refused, since it has no order (the arm assignment would follow the hash seed).
    """
    if faces is None:
        return None
    pair = "expected two faces (a list or tuple in the robot's arm order, or a mapping {arm: face})"
    if isinstance(faces, Mapping):
        if len(faces) != 2 or not all(isinstance(k, str) for k in faces):
            raise InputError("faces", f"a mapping must name exactly two arms, got {describe(faces)}")
        values = list(faces.values())
    elif isinstance(faces, list | tuple) or (isinstance(faces, np.ndarray) and faces.ndim == 1):
        values = list(faces)
        if len(values) != 2:
            raise InputError("faces", f"{pair}, got {describe(faces)}")
    elif isinstance(faces, set | frozenset):
        raise InputError("faces", f"{pair}; a set has no order, got {describe(faces)}")
    else:
        raise InputError("faces", f"{pair}, got {describe(faces)}")
    for name in values:
        if not isinstance(name, str) or name not in FACE_NAMES:
            hint = did_you_mean(name, FACE_NAMES) if isinstance(name, str) else ""
            raise InputError("faces", f"unknown face {short_repr(name)}{hint}; valid faces: {', '.join(FACE_NAMES)}")
    first, second = (str(v) for v in values)
    if first[1] != second[1] or first[0] == second[0]:
        raise InputError("faces", f"the two faces must be opposite (e.g. '+y' and '-y'), got {first!r} and {second!r}")
    return MappingProxyType(dict(zip(faces, (first, second), strict=True))) if isinstance(faces, Mapping) \
        else (first, second)


def _box_dict(box: Box) -> dict[str, Any]:
    out: dict[str, Any] = {"size_m": list(box.size)}
    xyz = [float(v) for v in box.pose[:3, 3]]
    rpy = matrix_to_rpy(box.pose[:3, :3])
    for digits in range(1, 18):  # the shortest roll-pitch-yaw that gives back the same matrix
        short = [round(v, digits) + 0.0 for v in rpy]
        if np.array_equal(pose_from_xyz_rpy(xyz, short), box.pose):
            out["position_m"] = xyz
            if any(short):
                out["rpy_rad"] = short
            return out
    out["pose"] = box.pose.tolist()
    return out


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_value(key)


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value))
    if isinstance(value, str):  # a TOML basic string: escape quotes, backslashes and control characters
        return '"' + "".join(_TOML_ESCAPES.get(c, f"\\u{ord(c):04X}") if c in '"\\' or c < " " or c == "\x7f"
                             else c for c in value) + '"'
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    return "[" + ", ".join(_toml_value(v) for v in value) + "]"


# --------------------------------------------------------------------------------------
# Reading


def available_problems() -> tuple[str, ...]:
    """Names of the built-in problems, sorted."""
    return tuple(sorted(p.stem for p in data_dir("problems").glob("*.toml")))


def problem_path(name_or_path: str | os.PathLike) -> Path:
    """The file of a built-in problem name, or ``name_or_path`` itself if it is a file.

    Raises:
        InputError: If it is neither (the message lists the built-in problems).
    """
    text = os.fspath(name_or_path) if isinstance(name_or_path, str | os.PathLike) else None
    if not isinstance(text, str) or not text:
        raise InputError("problem", f"expected a built-in problem name or a file path, got {describe(name_or_path)}")
    candidate = Path(text)
    if candidate.suffix in (".toml", ".json") or os.sep in text:
        if not is_file(candidate):
            raise InputError("problem", f"no such problem file: {clip(text)}")
        return candidate
    builtin = data_dir("problems") / f"{text}.toml"
    if not is_file(builtin):
        raise InputError("problem", f"unknown problem {short_repr(text)}{did_you_mean(text, available_problems())}; "
                                    f"built-in problems: {', '.join(available_problems())} (or give a path to a .toml "
                                    "file)")
    return builtin


def load_problem(name_or_path: str | os.PathLike) -> GraspProblem:
    """Read a built-in problem or a problem file (TOML, or JSON for a ``.json`` file).

    Raises:
        InputError: If the file is missing, is not valid TOML/JSON, or a key is missing,
            unknown or out of range (the message names the file and the key).
    """
    path = problem_path(name_or_path)
    data = read_document(path, what="problem file")
    return GraspProblem.from_dict(data, where=str(path), source_file=path, name=path.stem)


def _read(data: Mapping[str, Any], where: str, source_file: Path | None, name: str) -> GraspProblem:
    if not isinstance(data, Mapping):
        raise InputError(where, f"expected a table/object of problem keys, got {describe(data)}")
    doc = Fields(dict(data), where).allowed(_TOP_KEYS)
    robot = doc.string("robot", None)
    if robot is not None and source_file is not None and not os.path.isabs(robot) and (
            os.sep in robot or robot.endswith((".toml", ".json"))):
        robot = str((source_file.parent / robot).resolve())  # a setup path relative to the problem file
    if robot is not None:
        try:
            resolve_setup_file(robot)  # an unknown robot is this file's error, at this key
        except RobotError as e:
            raise doc.error("robot", str(e)) from e
    boxes = doc.tables("obstacles")
    if len(boxes) > MAX_BOXES:
        raise doc.error("obstacles", f"at most {MAX_BOXES} obstacle boxes, got {len(boxes)} (merge neighbouring "
                                     "boxes into their bounding box)")
    faces = doc.raw("faces", None)
    if isinstance(faces, dict):
        table = doc.table("faces")
        faces = {arm: table.choice(arm, FACE_NAMES) for arm in table}
    elif faces is not None:
        faces = doc.names("faces", length=2, choices=FACE_NAMES)
    if faces is not None:
        doc.validate("faces", lambda value, _field: _faces(value), faces)
    expect = doc.table("expect", {}).allowed(_EXPECT_KEYS)
    box = _box(doc.table("box"))
    com = doc.vector("com_box_m", 3, None, unit="m")
    if com is not None:
        doc.validate("com_box_m", _com_inside, com, box)
    return GraspProblem(
        box=box,
        mu=doc.number("mu", positive=True, within=MU_RANGE),
        palm_radius=doc.number("palm_radius_m", None, positive=True, within=LENGTH_RANGE_M, unit="m"),
        face_inset_m=doc.number("face_inset_m", None, nonnegative=True, within=(0.0, LENGTH_RANGE_M[1]), unit="m"),
        obstacles=Obstacles(table_height_m=doc.number("table_height_m", None, within=_COORDINATE, unit="m"),
                            boxes=tuple(_box(t) for t in boxes)),
        faces=faces, robot=robot, name=doc.string("name", name, allow_empty=True),
        description=doc.string("description", "", allow_empty=True), source_file=source_file,
        mass_kg=doc.number("mass_kg", None, nonnegative=True, unit="kg"),
        com_box_m=com,
        safety_factor=doc.number("safety_factor", 1.0, within=(1.0, math.inf)),
        disturbance_wrench=doc.vector("disturbance_wrench", 6, None),
        labels={key: labels.string(key, allow_empty=True) for labels in [doc.table("labels", {})] for key in labels},
        expect={k: v for k, v in (("success", expect.boolean("success", None)),
                                  ("reason_contains", expect.string("reason_contains", None))) if v is not None})


def _box(table: Fields) -> Box:
    """A Box from a ``{size_m, position_m, rpy_rad}`` or ``{size_m, pose}`` table of a problem file."""
    table.allowed(_BOX_KEYS)
    size = table.vector("size_m", 3, positive=True, within=LENGTH_RANGE_M, unit="m")
    if "pose" in table:
        if "position_m" in table or "rpy_rad" in table:
            raise table.error("pose", "give either pose or position_m (and rpy_rad), not both")
        pose = table.validate("pose", as_transform, table.matrix("pose", 4, 4), context="not a rigid transform")
    else:
        pose = pose_from_xyz_rpy(table.vector("position_m", 3, within=_COORDINATE, unit="m"),
                                 table.vector("rpy_rad", 3, (0.0, 0.0, 0.0)))
    return Box(size=size, pose=pose)
