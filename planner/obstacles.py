"""Obstacles around the object: a support table and further boxes.

The arms must stay clear of them (the NLP's clearance constraints, :mod:`planner.clearance`)
and the verification checks the robot's real collision geometry against them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .box import Box
from .exceptions import InputError
from .validation import as_finite


@dataclass(frozen=True)
class Obstacles:
    """What the arms must avoid besides the object.

    Attributes:
        table_height_m: Height [m] of a horizontal support plane ``z = table_height_m`` in
            the world frame; the robot must stay above it. None: no table.
        boxes: Further obstacle boxes (world poses).

    Raises:
        InputError: A non-finite table height, or a box that is not a :class:`Box`.
    """

    table_height_m: float | None = None
    boxes: tuple[Box, ...] = ()

    def __post_init__(self) -> None:
        if self.table_height_m is not None:
            object.__setattr__(self, "table_height_m", as_finite(self.table_height_m, "table_height_m"))
        boxes = tuple(self.boxes)
        for i, box in enumerate(boxes):
            if not isinstance(box, Box):
                raise InputError(f"obstacles.boxes[{i}]", f"expected a planner.Box, got {type(box).__name__}")
        object.__setattr__(self, "boxes", boxes)

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"table_height_m": self.table_height_m, "boxes": [b.to_dict() for b in self.boxes]}
