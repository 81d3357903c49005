"""The paper's 2-D FCGC algorithm (section 5.1.5), corrected, and the exact 2-D test.

Conventions (ERRATA, "2-D algorithm"; they make eq 28 right): palm 1 is the segment of
half-length ``a`` centred at the origin with normal ``+y``; palm 2 is centred at
``(x, y)``, rotated by ``beta`` counter-clockwise, with normal ``(sin beta, -cos beta)``;
``theta = atan(mu)``, ``b = a / mu``.

The algorithm:

1. palm 1 is the one at the origin (equal palms, so either);
2. ``x``, ``y``, ``beta`` are given;
3. inequalities 25: ``y >= 2b`` (25a), ``|x| < mu y - a`` (25b, with the ``|x|`` of 45b),
   ``|beta| < 2 theta`` (25c);
4. ``beta_min <= beta <= beta_max`` with, eqs 26-31 corrected::

       rho_1 = atan2(a - x, y),   alpha_1 = asin(b sin(theta) / sqrt((a - x)^2 + y^2))
       beta_min = alpha_1 - theta + rho_1                                  (eq 28)
       rho_2 = atan2(-a - x, y),  alpha_2 = asin(b sin(theta) / sqrt((a + x)^2 + y^2))
       beta_max = theta - alpha_2 + rho_2                                  (eq 29, corrected)

5. ``|x| <= mu (y - b - d)`` with ``d = a (cos(beta) / mu + sin|beta|)`` (eqs 32-33).

As printed, eq 29 reads ``alpha_2 - theta + rho_2`` and eq 30 ``atan2(-a + x, y)``; the
tests keep that variant (``as_printed=True``) to show it rejects most true FCGCs. The
paper's inequalities are non-strict, the exact test is strict (open cones): they differ
only on the boundary (exact margin 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..validation import LENGTH_RANGE_M, POSITION_LIMIT_M, as_finite, as_friction, as_number


@dataclass(frozen=True)
class Fcgc2dReport:
    """Result of :func:`check_fcgc_2d`.

    Attributes:
        is_fcgc: The corrected algorithm's verdict.
        failed_step: 3, 4 or 5 (the step of section 5.1.5 that failed), or None.
        x: Palm 2 centre abscissa in palm 1's frame [length].
        y: Palm 2 centre ordinate (along palm 1's normal) [length].
        beta: Palm 2 rotation, counter-clockwise [rad].
        half_length: Palm half-length ``a`` [length].
        mu: Friction coefficient.
        theta: ``atan(mu)`` [rad].
        b: ``a / mu``, distance of the cone apex from the palm [length].
        beta_min: Eq 28 [rad].
        beta_max: Eq 29, corrected [rad].
        x_max: Right side of eq 33, ``mu (y - b - d)`` [length].
        margin: Exact signed 2-D closure margin [length] (> 0 for an FCGC).
    """

    is_fcgc: bool
    failed_step: int | None
    x: float
    y: float
    beta: float
    half_length: float
    mu: float
    theta: float
    b: float
    beta_min: float
    beta_max: float
    x_max: float
    margin: float

    def to_dict(self) -> dict:
        """Plain-JSON form (NaN becomes None)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


def _segment_margin(p: np.ndarray, q: np.ndarray, apex: np.ndarray, n: np.ndarray, mu: np.ndarray
                    ) -> np.ndarray:
    """min of the 2-D point margin of the two endpoints ``p``, ``q`` (arrays (..., 2))."""
    out = []
    for e in (p, q):
        d = e - apex
        dn = d[..., 0] * n[..., 0] + d[..., 1] * n[..., 1]
        cross = np.abs(d[..., 0] * n[..., 1] - d[..., 1] * n[..., 0])
        out.append(mu * dn - cross)
    return np.minimum(out[0], out[1]) / np.sqrt(1.0 + mu * mu)


def margin_2d_arrays(x: object, y: object, beta: object, a: object, mu: object) -> np.ndarray:
    """Exact signed 2-D closure margin, vectorized (broadcasting) over all arguments.

    A segment is inside a convex cone exactly when both endpoints are (ERRATA), so the
    margin is the smallest point margin of the four endpoints, each in the other palm's
    cone. > 0 exactly for an FCGC (Theorem 4.1).
    """
    x, y, beta, a, mu = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, beta, a, mu)))
    b = a / mu
    zero = np.zeros_like(x)
    c2 = np.stack([x, y], axis=-1)
    t2 = np.stack([np.cos(beta), np.sin(beta)], axis=-1)
    n2 = np.stack([np.sin(beta), -np.cos(beta)], axis=-1)
    n1 = np.stack([zero, zero + 1.0], axis=-1)
    apex1 = np.stack([zero, b], axis=-1)
    apex2 = c2 + b[..., None] * n2
    e1 = np.stack([a, zero], axis=-1)
    m2in1 = _segment_margin(c2 + a[..., None] * t2, c2 - a[..., None] * t2, apex1, n1, mu)
    m1in2 = _segment_margin(e1, -e1, apex2, n2, mu)
    return np.minimum(m2in1, m1in2)


def algorithm_2d_arrays(x: object, y: object, beta: object, a: object, mu: object, *,
                        as_printed: bool = False) -> dict[str, np.ndarray]:
    """Section 5.1.5, vectorized. Returns arrays ``is_fcgc``, ``failed_step`` (0 = none),
    ``beta_min``, ``beta_max``, ``x_max``.

    Args:
        as_printed: Use eqs 29-30 as printed (wrong; for the errata tests only).
    """
    x, y, beta, a, mu = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, beta, a, mu)))
    theta = np.arctan(mu)
    b = a / mu
    with np.errstate(invalid="ignore", divide="ignore"):
        ok3 = (y >= 2.0 * b) & (np.abs(x) < mu * y - a) & (np.abs(beta) < 2.0 * theta)
        rho1 = np.arctan2(a - x, y)
        alpha1 = np.arcsin(b * np.sin(theta) / np.hypot(a - x, y))
        beta_min = alpha1 - theta + rho1
        alpha2 = np.arcsin(b * np.sin(theta) / np.hypot(a + x, y))
        beta_max = (alpha2 - theta + np.arctan2(-a + x, y) if as_printed   # eqs 29-30 as printed
                    else theta - alpha2 + np.arctan2(-a - x, y))          # corrected
        ok4 = (beta_min <= beta) & (beta <= beta_max)
        d = a * (np.cos(beta) / mu + np.sin(np.abs(beta)))
        x_max = mu * (y - b - d)
        ok5 = np.abs(x) <= x_max
    failed = np.where(~ok3, 3, np.where(~ok4, 4, np.where(~ok5, 5, 0)))
    return {"is_fcgc": failed == 0, "failed_step": failed, "beta_min": beta_min,
            "beta_max": beta_max, "x_max": x_max}


def check_fcgc_2d(x: float, y: float, beta: float, half_length: float, mu: float) -> Fcgc2dReport:
    """The corrected 2-D algorithm of section 5.1.5 for one configuration.

    Args:
        x: Palm 2 centre along palm 1 [length].
        y: Palm 2 centre along palm 1's normal [length].
        beta: Palm 2 rotation from palm 1, counter-clockwise [rad]; palm 2's normal is
            ``(sin beta, -cos beta)``.
        half_length: Palm half-length ``a`` [length], > 0.
        mu: Friction coefficient, > 0.

    Returns:
        :class:`Fcgc2dReport` with the verdict, the failed step and the exact margin.

    Raises:
        InputError: A non-finite value, or ``half_length`` / ``mu`` not > 0.
    """
    x = as_number(x, "x", within=(-POSITION_LIMIT_M, POSITION_LIMIT_M))
    y = as_number(y, "y", within=(-POSITION_LIMIT_M, POSITION_LIMIT_M))
    beta = as_finite(beta, "beta")
    a = as_number(half_length, "half_length", positive=True, within=LENGTH_RANGE_M)
    mu = as_friction(mu, "mu")
    r = algorithm_2d_arrays(x, y, beta, a, mu)
    failed = int(r["failed_step"])
    return Fcgc2dReport(
        is_fcgc=bool(r["is_fcgc"]), failed_step=failed or None, x=x, y=y, beta=beta,
        half_length=a, mu=mu, theta=math.atan(mu), b=a / mu, beta_min=float(r["beta_min"]),
        beta_max=float(r["beta_max"]), x_max=float(r["x_max"]),
        margin=float(margin_2d_arrays(x, y, beta, a, mu)))
