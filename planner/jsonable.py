"""Plain JSON values of the numbers in results (numpy scalars become Python ones, non-finite become None)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def plain_json(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers and non-finite floats as None; anything else as it is."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value
