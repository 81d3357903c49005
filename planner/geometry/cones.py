"""A palm's friction cone as a solid: apex, axis, half-angle, and a length that passes the other palm.

Each palm's friction cone (ERRATA, "exact geometry"; paper eqs 8 and 24a) has

    apex  zeta_i = c_i + (a / mu) n_i,   axis n_i,   half-angle theta = atan(mu)

(inside-out grasps, eq 24b: apex ``c_i - (a / mu) n_i``, axis ``-n_i``). The cone is
infinite; :func:`friction_cone` cuts it long enough to pass the other palm, which is what
a drawing needs (:mod:`planner.viz` draws it). Whether a cone contains the other palm is
the closure margin's business (:func:`planner.geometry.margin.closure_margin_details`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError
from ..transforms import as_transform
from ..validation import as_friction, as_length
from .margin import as_grasp


@dataclass(frozen=True)
class FrictionCone:
    """A palm's friction cone, cut to a finite length.

    Attributes:
        apex: Focal point [m], shape (3,).
        axis: Unit axis, shape (3,) (the palm normal; reversed for inside-out).
        half_angle: ``atan(mu)`` [rad].
        length: Height [m] from the apex to the base.
        base_radius: Radius [m] of the base, ``length * mu``.
        T_world_cone: 4x4 pose of the cone frame: origin at the apex, z along the axis.
    """

    apex: np.ndarray
    axis: np.ndarray
    half_angle: float
    length: float
    base_radius: float
    T_world_cone: np.ndarray


def frame_with_z(axis: np.ndarray, hint_x: np.ndarray | None = None) -> np.ndarray:
    """A rotation (3x3) whose z column is ``axis`` normalised.

    Its x column is ``hint_x`` made orthogonal to the axis (default: world x); when the
    hint is parallel to the axis, world x or world y, whichever is not.
    """
    z = axis / np.linalg.norm(axis)
    hint = np.array([1.0, 0.0, 0.0]) if hint_x is None else np.asarray(hint_x, dtype=float)
    x = hint - (hint @ z) * z
    if np.linalg.norm(x) < 1e-9:
        hint = np.array([0.0, 1.0, 0.0]) if abs(z[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        x = hint - (hint @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def friction_cone(T_world_palm: object, palm_radius: float, mu: float, *, reach: object = None,
                  grasp: str = "outside-in") -> FrictionCone:
    """The friction cone of a palm, sized to pass the point or palm ``reach``.

    Apex ``c + (a / mu) n`` and axis ``n`` (outside-in, eq 24a) or ``c - (a / mu) n`` and
    ``-n`` (inside-out, eq 24b), half-angle ``atan(mu)``. The length is the height of the
    farthest rim point of the other palm above the apex, plus an overshoot of
    ``max(a, 10 %)`` so the cone visibly passes it; at least ``a`` when there is nothing
    to reach.

    Args:
        T_world_palm: 4x4 palm pose (z = palm normal towards the object).
        palm_radius: Palm radius ``a`` [m], > 0.
        mu: Friction coefficient, > 0.
        reach: The other palm's 4x4 pose (its whole rim is passed), a 3-vector point [m],
            or None.
        grasp: ``"outside-in"`` or ``"inside-out"``.

    Raises:
        InputError: Bad pose, radius, mu, grasp or ``reach``.
    """
    T = as_transform(T_world_palm, "T_world_palm")
    a = as_length(palm_radius, "palm_radius")
    mu = as_friction(mu, "mu")
    sign = 1.0 if as_grasp(grasp) == "outside-in" else -1.0
    n = sign * T[:3, 2]
    apex = T[:3, 3] + sign * (a / mu) * T[:3, 2]
    far = 0.0
    if reach is not None:
        arr = np.asarray(reach, dtype=float)
        if arr.shape == (4, 4):
            Q = as_transform(arr, "reach")
            cos_tilt = float(np.clip(Q[:3, 2] @ n, -1.0, 1.0))
            far = float((Q[:3, 3] - apex) @ n) + a * math.sqrt(max(0.0, 1.0 - cos_tilt**2))
        elif arr.shape == (3,) and np.all(np.isfinite(arr)):
            far = float((arr - apex) @ n)
        else:
            raise InputError("reach", f"expected a 4x4 pose or a 3-vector point, got shape {arr.shape}")
    far = max(far, 0.0)
    length = far + max(a, 0.1 * far)
    T_cone = np.eye(4)
    T_cone[:3, :3] = frame_with_z(n, T[:3, 0])
    T_cone[:3, 3] = apex
    return FrictionCone(apex=apex, axis=n, half_angle=math.atan(mu), length=length,
                        base_radius=length * mu, T_world_cone=T_cone)
