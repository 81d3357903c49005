"""Obstacles around the object: a support table and further boxes.

The arms must stay clear of them (the NLP's clearance constraints, :mod:`planner.clearance`)
and the verification checks the robot's real collision geometry against them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .box import Box
from .exceptions import InputError
from .validation import POSITION_LIMIT_M, as_number, describe

MAX_BOXES = 32
"""Most obstacle boxes a problem may hold. Each box adds a clearance row to the grasp NLP
(about 6 MB and 0.1 s of build per box on Baxter); merge small neighbouring boxes into
their bounding box beyond that."""


@dataclass(frozen=True)
class Obstacles:
    """What the arms must avoid besides the object.

    Attributes:
        table_height_m: Height [m] of a horizontal support plane ``z = table_height_m`` in
            the world frame; the robot must stay above it. None: no table.
        boxes: Further obstacle boxes (world poses), a list or tuple of at most
            :data:`MAX_BOXES` :class:`Box` es.

    Raises:
        InputError: A table height that is not a finite number within
            :data:`~planner.validation.POSITION_LIMIT_M`, ``boxes`` that is not a list or
            tuple of :class:`Box` es, or more than :data:`MAX_BOXES` of them.
    """

    table_height_m: float | None = None
    boxes: tuple[Box, ...] = ()

    def __post_init__(self) -> None:
        if self.table_height_m is not None:
            object.__setattr__(self, "table_height_m", as_number(
                self.table_height_m, "table_height_m", within=(-POSITION_LIMIT_M, POSITION_LIMIT_M), unit="m"))
        if not isinstance(self.boxes, list | tuple):
            raise InputError("obstacles.boxes", f"expected a list or tuple of planner.Box, got {describe(self.boxes)}")
        boxes = tuple(self.boxes)
        if len(boxes) > MAX_BOXES:
            raise InputError("obstacles.boxes", f"at most {MAX_BOXES} obstacle boxes, got {len(boxes)} "
                                                "(merge neighbouring boxes into their bounding box)")
        for i, box in enumerate(boxes):
            if not isinstance(box, Box):
                raise InputError(f"obstacles.boxes[{i}]", f"expected a planner.Box, got {describe(box)}")
        object.__setattr__(self, "boxes", boxes)

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"table_height_m": self.table_height_m, "boxes": [b.to_dict() for b in self.boxes]}
