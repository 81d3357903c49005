"""The object's bounding box and its six faces.

A box is given by its edge lengths along its own axes [m] and the 4x4 pose of its centre
in the robot setup's world frame, ``T_world_box``. Its faces are named by the outward
box axis they face: ``"+x"``, ``"-x"``, ``"+y"``, ``"-y"``, ``"+z"``, ``"-z"``.

Each face has a frame ``T_world_face`` with its origin at the face centre and its z axis
along the face's *inward* normal, i.e. the direction a palm on that face must point
(a palm's z axis points towards the object). Its x and y axes span the face and
``half_extents`` are the face's half-lengths along them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .exceptions import InputError
from .transforms import as_transform
from .validation import as_length, describe

FACE_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Names of a box's faces, by the outward box axis they face."""

FACE_PAIRS = (("+x", "-x"), ("+y", "-y"), ("+z", "-z"))
"""The three pairs of opposite faces."""


def _face_frame(name: str) -> np.ndarray:
    """The rotation of face ``name``'s frame in box coordinates (4x4, no translation): z = inward normal, x and y
    along the other two box axes, ordered so that the frame is right-handed (y = z x x, exactly: unit axes)."""
    axis = "xyz".index(name[1])
    sign = 1.0 if name[0] == "+" else -1.0
    u, v = (axis + 1) % 3, (axis + 2) % 3
    T = np.zeros((4, 4))
    T[u, 0] = 1.0
    T[v, 1] = -sign
    T[axis, 2] = -sign
    T[3, 3] = 1.0
    return T


_FACE_FRAMES = np.array([_face_frame(name) for name in FACE_NAMES])
_FACE_FRAMES.setflags(write=False)
_FACE_AXIS = np.array(["xyz".index(name[1]) for name in FACE_NAMES])
_FACE_SIGN = np.array([1.0 if name[0] == "+" else -1.0 for name in FACE_NAMES])
_FACE_AT = (np.arange(len(FACE_NAMES)), _FACE_AXIS, np.full(len(FACE_NAMES), 3))
"""Where each face's origin goes in the stack of the face frames: its axis's row of the last column."""


@dataclass(frozen=True)
class Face:
    """One face of a box.

    Attributes:
        name: ``"+x"`` ... ``"-z"``.
        T_world_face: 4x4 pose of the face frame (origin at the face centre, z = inward normal).
        half_extents: Half-lengths [m] of the face along its frame's x and y axes.
        width: Distance [m] to the opposite face (the box size along the face's normal).
    """

    name: str
    T_world_face: np.ndarray
    half_extents: tuple[float, float]
    width: float


@dataclass(frozen=True, eq=False)
class Box:
    """An object's bounding box.

    Args:
        size: Edge lengths ``(sx, sy, sz)`` [m] along the box's own x, y, z axes, each > 0.
        pose: 4x4 pose of the box centre in the world frame (``T_world_box``); identity
            when omitted.

    Raises:
        InputError: If a size is not a number in :data:`~planner.validation.LENGTH_RANGE_M`, or
            ``pose`` is not a rigid transform (within :data:`~planner.validation.POSITION_LIMIT_M`).
    """

    size: tuple[float, float, float]
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        ordered = isinstance(self.size, list | tuple) or (isinstance(self.size, np.ndarray) and self.size.ndim == 1)
        values = list(self.size) if ordered else []
        if len(values) != 3:
            raise InputError("size", f"expected three lengths (sx, sy, sz) in metres, got {describe(self.size)}")
        sizes = tuple(as_length(v, f"size[{i}]") for i, v in enumerate(values))
        object.__setattr__(self, "size", sizes)
        pose = as_transform(self.pose, "pose")
        pose.setflags(write=False)
        object.__setattr__(self, "pose", pose)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Box):
            return NotImplemented
        return self.size == other.size and np.array_equal(self.pose, other.pose)

    def __hash__(self) -> int:
        return hash((self.size, self.pose.tobytes()))

    @property
    def half_size(self) -> np.ndarray:
        """Half edge lengths [m]."""
        return 0.5 * np.asarray(self.size)

    @property
    def lowest_z(self) -> float:
        """Height [m] of the box's lowest corner (world z)."""
        return float(self.pose[2, 3] - np.abs(self.pose[2, :3]) @ self.half_size)

    def distance(self, points: np.ndarray) -> np.ndarray | float:
        """Distance [m] from each point to the solid box (0 inside): ``points`` (3,) gives a float,
        (n, 3) an (n,) array."""
        p = np.asarray(points, dtype=float)
        local = (p - self.pose[:3, 3]) @ self.pose[:3, :3]  # the points in the box's frame
        beyond = np.maximum(np.abs(local) - self.half_size, 0.0)
        d = np.sqrt(np.sum(beyond * beyond, axis=-1))
        return float(d) if p.ndim == 1 else d

    def face(self, name: str) -> Face:
        """The face called ``name`` (one of :data:`FACE_NAMES`).

        Raises:
            InputError: If ``name`` is not a face name.
        """
        if name not in FACE_NAMES:
            raise InputError("face", f"unknown face {name!r}; valid faces: {', '.join(FACE_NAMES)}")
        return self._faces[name]

    def faces(self) -> tuple[Face, ...]:
        """All six faces, in the order of :data:`FACE_NAMES`."""
        return tuple(self._faces.values())

    @cached_property
    def _faces(self) -> dict[str, Face]:
        """The six faces, built on first use (a box does not change; their poses are read-only).

        All six face frames are one product ``pose @ T_box_face`` over the stack of the six (:data:`_FACE_FRAMES`):
        the products numpy computes for each face alone, in one call (a sixth of the 94 us the six took one by one,
        a one-off timing; ``tests/test_box.py`` checks the poses bit for bit against the products one by one)."""
        half = self.half_size
        T_box_face = _FACE_FRAMES.copy()
        T_box_face[_FACE_AT] = _FACE_SIGN * half[_FACE_AXIS]  # each frame's origin: the face centre
        T_world_face = self.pose @ T_box_face
        T_world_face.setflags(write=False)
        halves, sizes = half.tolist(), self.size
        return {name: Face(name=name, T_world_face=T_world_face[k],
                           half_extents=(halves[(axis + 1) % 3], halves[(axis + 2) % 3]), width=float(sizes[axis]))
                for k, (name, axis) in enumerate(zip(FACE_NAMES, _FACE_AXIS.tolist(), strict=True))}

    def to_dict(self) -> dict:
        """Plain JSON types: ``{"size": [...], "pose": 4x4 nested list}``."""
        return {"size": list(self.size), "pose": self.pose.tolist()}
