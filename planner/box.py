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
        """The six faces, built on first use (a box does not change; their poses are read-only)."""
        return {name: self._build_face(name) for name in FACE_NAMES}

    def _build_face(self, name: str) -> Face:
        axis = "xyz".index(name[1])
        sign = 1.0 if name[0] == "+" else -1.0
        # Face frame in box coordinates: z = inward normal, x and y along the other two box axes,
        # ordered so that the frame is right-handed (y = z x x, exactly: unit axes).
        u, v = (axis + 1) % 3, (axis + 2) % 3
        T_box_face = np.eye(4)
        T_box_face[:3, :3] = 0.0
        T_box_face[u, 0] = 1.0
        T_box_face[v, 1] = -sign
        T_box_face[axis, 2] = -sign
        T_box_face[axis, 3] = sign * self.half_size[axis]
        half = self.half_size
        T_world_face = self.pose @ T_box_face
        T_world_face.setflags(write=False)
        return Face(
            name=name,
            T_world_face=T_world_face,
            half_extents=(float(half[u]), float(half[v])),
            width=float(self.size[axis]),
        )

    def to_dict(self) -> dict:
        """Plain JSON types: ``{"size": [...], "pose": 4x4 nested list}``."""
        return {"size": list(self.size), "pose": self.pose.tolist()}
