"""The grasp NLP's contact and closure rows as ``planner.nlp``'s docstring writes them, in numpy from the rim
polygon's vertices: the reference that tests/test_nlp.py and tests/test_grasp_rows.py compare the planner's rows
with (no planner code)."""

from __future__ import annotations

import math

import numpy as np


def rim_margins(T_i: np.ndarray, T_j: np.ndarray, K: int, mu: float, a: float, eps: float) -> np.ndarray:
    """Smoothed point margins of palm j's K-gon vertices (circumscribing its rim of radius ``a``) in palm i's cone."""
    n = T_i[:3, 2]
    apex = T_i[:3, 3] + (a / mu) * n
    phi = 2.0 * math.pi * np.arange(K) / K
    v = T_j[:3, 3] + (a / math.cos(math.pi / K)) * (np.cos(phi)[:, None] * T_j[:3, 0]
                                                     + np.sin(phi)[:, None] * T_j[:3, 1])
    d = v - apex
    dn = d @ n
    perp = np.sqrt(np.sum((d - dn[:, None] * n) ** 2, axis=1) + eps**2)
    return (mu * dn - perp) / math.sqrt(1.0 + mu**2)


def grasp_rows(palms: list[np.ndarray], faces: list[tuple[np.ndarray, np.ndarray]], K: int, mu: float, a: float,
               eps: float) -> np.ndarray:
    """The 12 contact rows (per palm: its centre's height above its face, the normal's components along the face's
    x, y, z axes, the centre's x and y on the face) and the 2K closure rows (palm 2's vertices in palm 1's cone, then
    palm 1's in palm 2's), for the palm poses ``palms`` and the faces' ``(R_world_face, origin)``."""
    contact = []
    for T, (F, o) in zip(palms, faces, strict=True):
        d, n = T[:3, 3] - o, T[:3, 2]
        contact += [F[:, 2] @ d, F[:, 0] @ n, F[:, 1] @ n, F[:, 2] @ n, F[:, 0] @ d, F[:, 1] @ d]
    closure = [rim_margins(palms[i], palms[j], K, mu, a, eps) for i, j in ((0, 1), (1, 0))]
    return np.r_[contact, closure[0], closure[1]]
