"""Palm pairs shared by the cone tests and the viewer tests (no meshcat here)."""

from __future__ import annotations

import math

import numpy as np

from planner.transforms import make_transform, rot_x

A = 0.05  # palm radius [m]
MU = 0.5


def facing_palms(gap: float = 0.4, offset: float = 0.0, tilt: float = 0.0):
    """Palm 1 at y = -gap/2 facing +y, palm 2 at y = +gap/2 facing -y (shifted by offset
    along x, tilted by ``tilt`` about x)."""
    T1 = make_transform(rot_x(-math.pi / 2), [0.0, -gap / 2, 0.5])
    T2 = make_transform(rot_x(math.pi / 2) @ rot_x(tilt), [offset, gap / 2, 0.5])
    return T1, T2


def rim(T, a, k=3600):
    """``k`` points evenly spaced on the rim of the palm of radius ``a`` at pose ``T``."""
    t = np.linspace(0, 2 * math.pi, k, endpoint=False)
    return T[:3, 3] + a * (np.cos(t)[:, None] * T[:3, 0] + np.sin(t)[:, None] * T[:3, 1])
