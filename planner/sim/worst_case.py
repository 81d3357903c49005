"""The paper's worst-case object for a palm pair: one contact per palm, at the critical rim pair.

The closure margin of two palms is set by a rim point ``q`` of one palm and the cone of the
other (:func:`planner.geometry.margin.closure_margin_details`). The cone of palm 1 is the
set of points inside the friction cone of *every* rim point of palm 1; the rim point whose
cone ``q`` is nearest to leaving is the one opposite ``q``'s offset from the axis,
``r = c_1 - a u`` (``u`` the unit in-plane direction of ``q - c_1``). An object that touches
the palms only at ``r`` and ``q`` is squeezed along the line ``r q``: it holds exactly when
that line lies in both friction cones, i.e. when the margin is positive, and slips out
otherwise. :func:`worst_case_spec` builds that object for :mod:`planner.sim.scene`: two
small spheres (torsional friction, condim 4) on a rod that touches nothing.
"""

from __future__ import annotations

import numpy as np

from ..geometry.margin import closure_margin_details
from .scene import SceneSpec

__all__ = ["critical_pair", "worst_case_spec"]


def critical_pair(T1: np.ndarray, T2: np.ndarray, radius_m: float, mu: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The contact points ``(p1, p2)`` [m] on palms 1 and 2 of the worst-case object, and the margin [m]."""
    details = closure_margin_details(T1, T2, radius_m, mu)
    if details.margin_2_in_1 <= details.margin_1_in_2:  # a rim point of palm 2 is nearest to leaving cone 1
        owner, q = np.asarray(T1), np.asarray(details.critical_point_2_in_1)
    else:
        owner, q = np.asarray(T2), np.asarray(details.critical_point_1_in_2)
    c, n = owner[:3, 3], owner[:3, 2]
    d = q - c
    perp = d - (d @ n) * n
    u = perp / np.linalg.norm(perp) if np.linalg.norm(perp) > 1e-12 else owner[:3, 0]
    r = c - radius_m * u
    return (r, q, float(details.margin)) if owner is T1 or np.array_equal(owner, T1) else (q, r, float(details.margin))


def worst_case_spec(T1: np.ndarray, T2: np.ndarray, radius_m: float, mu: float, *, mass_kg: float = 0.1,
                    sphere_radius_m: float = 0.002) -> SceneSpec:
    """The scene of the worst-case object between palms ``T1`` and ``T2`` (world frame)."""
    p1, p2, _ = critical_pair(T1, T2, radius_m, mu)
    tips = (p1 + sphere_radius_m * np.asarray(T1)[:3, 2], p2 + sphere_radius_m * np.asarray(T2)[:3, 2])
    centre = 0.5 * (tips[0] + tips[1])
    T = np.eye(4)
    T[:3, 3] = centre
    return SceneSpec(palm_poses=(np.asarray(T1), np.asarray(T2)), contact_radius_m=radius_m, mu=mu, mass_kg=mass_kg,
                     T_world_object=T, tips_object_m=(tips[0] - centre, tips[1] - centre),
                     sphere_radius_m=sphere_radius_m)
