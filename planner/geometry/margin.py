"""Exact FCGC geometry: signed point margin, closure margin and required friction.

Ground truth for everything else in palmgrasp (the paper's algorithms are checked
against it; the planner's verification reuses it). Notation of the paper and ERRATA:

- Palm ``i``: disk of radius ``a`` [m], centre ``c_i``, unit normal ``n_i`` (the z axis
  of its pose ``T_i``) pointing towards the object; ``theta = atan(mu)``, ``b = a / mu``.
- Outside-in cone of palm ``i`` (eqs 8, 24a): apex ``zeta_i = c_i + b n_i``, axis ``n_i``,
  half-angle ``theta``. Inside-out grasps (Theorem 4.1, second case) use the rear cone,
  apex ``c_i - b n_i``, axis ``-n_i`` (eq 24b): the same as an outside-in cone of the palm
  with its normal reversed, which is how it is implemented.
- Signed point margin of ``p`` in a cone (apex ``zeta``, axis ``n``), with
  ``d = p - zeta`` and ``d_perp = d - (d.n) n``::

      m(p) = (mu (d.n) - |d_perp|) / sqrt(1 + mu^2)

  the Euclidean distance to the cone surface inside the cone, ``m >= 0`` exactly in the
  (closed) cone; concave and 1-Lipschitz in ``p``.
- A disk is inside a convex cone exactly when its rim circle is, so the closure margin
  ``min(min_{rim 2} m_cone1, min_{rim 1} m_cone2)`` is exact; the configuration is an
  FCGC (Theorems 4.1/4.2, open cones of eq 21) exactly when it is ``> 0``.

The minimum over a rim is computed as the minimum of a smooth function of the rim angle
``t``: ``f(t) = mu g(t) - sqrt(h(t))`` with ``g`` a first-order and ``h`` a second-order
trigonometric polynomial. ``f`` is non-smooth only where the rim crosses the cone axis,
and there it has a local *maximum* (a ridge), so every minimum is at a smooth point.
The rim is sampled at :data:`RIM_SAMPLES` angles; each discrete local minimum of the
samples (at most 4 are kept: ``f' = 0`` squared is a degree-8 polynomial in ``exp(i t)``,
so ``f`` has at most 4 local minima) is refined by safeguarded Newton steps on
``f'(t) = 0``, clipped to its two neighbouring cells, and the smallest value seen is
returned. Every value is that of a real rim point, so the result never under-estimates
the minimum; the tests bound it from below with the circumscribed polygon of ERRATA and
find it within 1e-9 a of the true minimum (measured: 3.9e-10 a, the 100 000-point
sampling's own resolution). Single calls use a scalar Python refinement
(:func:`_rim_min_newton`), stacks of poses the vectorized twin (:func:`rim_min_batch`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError
from ..fields import did_you_mean
from ..transforms import as_transform
from ..validation import as_friction, as_length, describe

GRASPS = ("outside-in", "inside-out")
"""Accepted values of the ``grasp`` keyword (Theorem 4.1: front cones / rear cones)."""

RIM_SAMPLES = 48
"""Rim angles sampled before refinement (one per 7.5 degrees)."""

NEWTON_STEPS = 8
"""Most Newton steps per discrete local minimum in the scalar path (converges in 3-5)."""

_T = np.arange(RIM_SAMPLES) * (2.0 * math.pi / RIM_SAMPLES)
_COS, _SIN = np.cos(_T), np.sin(_T)
_CC, _SS, _CS = _COS * _COS, _SIN * _SIN, _COS * _SIN
_G_BASIS = np.stack([np.ones_like(_T), _COS, _SIN])                    # g = (g0, g1, g2) @ this
_H_BASIS = np.stack([np.ones_like(_T), _CC, _SS, 2 * _COS, 2 * _SIN, 2 * _CS])  # h = (hA..hF) @ this
_PREV = np.roll(np.arange(RIM_SAMPLES), 1)
_NEXT = np.roll(np.arange(RIM_SAMPLES), -1)

FRICTION_RTOL = 1e-9
"""Relative width of the final bracket ``[lo, hi]`` of :func:`required_friction`."""

FRICTION_MAX = 1e12
"""Largest friction coefficient :func:`required_friction` searches before giving up (inf)."""

_FLIP = np.diag([1.0, -1.0, -1.0])  # rotation by pi about x: reverses the palm normal


@dataclass(frozen=True)
class MarginDetails:
    """The exact closure margin with the rim points that set it.

    Attributes:
        margin: ``min(margin_2_in_1, margin_1_in_2)`` [m]; ``> 0`` means FCGC.
        margin_2_in_1: Smallest point margin of palm 2's rim in palm 1's cone [m].
        margin_1_in_2: Smallest point margin of palm 1's rim in palm 2's cone [m].
        critical_point_2_in_1: World position of the palm-2 rim point with margin
            ``margin_2_in_1`` [m], shape (3,).
        critical_point_1_in_2: World position of the palm-1 rim point with margin
            ``margin_1_in_2`` [m], shape (3,).
        grasp: ``"outside-in"`` or ``"inside-out"``.
    """

    margin: float
    margin_2_in_1: float
    margin_1_in_2: float
    critical_point_2_in_1: np.ndarray
    critical_point_1_in_2: np.ndarray
    grasp: str

    @property
    def critical_palm(self) -> int:
        """Which palm's rim point sets :attr:`margin` (2: palm 2's rim in cone 1; 1: the other)."""
        return 2 if self.margin_2_in_1 <= self.margin_1_in_2 else 1

    @property
    def critical_point(self) -> np.ndarray:
        """World position [m] of the rim point that sets :attr:`margin`."""
        return self.critical_point_2_in_1 if self.critical_palm == 2 else self.critical_point_1_in_2

    def to_dict(self) -> dict:
        """Plain-JSON form (floats and lists)."""
        return {
            "margin": self.margin,
            "margin_2_in_1": self.margin_2_in_1,
            "margin_1_in_2": self.margin_1_in_2,
            "critical_point_2_in_1": [float(v) for v in self.critical_point_2_in_1],
            "critical_point_1_in_2": [float(v) for v in self.critical_point_1_in_2],
            "critical_palm": self.critical_palm,
            "grasp": self.grasp,
        }


def as_grasp(grasp: object) -> str:
    """Validate the ``grasp`` keyword.

    Raises:
        InputError: If ``grasp`` is not one of :data:`GRASPS`.
    """
    if not isinstance(grasp, str) or grasp not in GRASPS:
        hint = did_you_mean(grasp, GRASPS) if isinstance(grasp, str) else ""
        raise InputError("grasp", f"must be one of {list(GRASPS)}, got {describe(grasp)}{hint}")
    return grasp


def effective_poses(T1: object, T2: object, grasp: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated poses, with both normals reversed for inside-out grasps.

    The rear cone of a palm (eq 24b) is the front cone of the same disk with its normal
    reversed, so every inside-out computation is an outside-in one on these poses.
    """
    A = as_transform(T1, "T1")
    B = as_transform(T2, "T2")
    if as_grasp(grasp) == "inside-out":
        A[:3, :3] = A[:3, :3] @ _FLIP
        B[:3, :3] = B[:3, :3] @ _FLIP
    return A, B


def point_margin(p: object, apex: object, axis: object, mu: float) -> np.ndarray:
    """Signed margin [m] of points ``p`` (shape (..., 3)) in the cone (apex, unit axis, mu).

    ``(mu (d.n) - |d_perp|) / sqrt(1 + mu^2)`` with ``d = p - apex`` (ERRATA, "exact
    geometry"): distance to the cone surface inside, negative outside. Broadcasts.
    """
    d = np.asarray(p, dtype=float) - np.asarray(apex, dtype=float)
    n = np.asarray(axis, dtype=float)
    dn = np.sum(d * n, axis=-1)
    perp = np.linalg.norm(d - dn[..., None] * n, axis=-1)
    return (mu * dn - perp) / math.sqrt(1.0 + mu * mu)


def cone_of(T: np.ndarray, palm_radius: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Apex [m] and axis of the outside-in cone of the palm at pose ``T`` (eq 24a)."""
    n = T[:3, 2]
    return T[:3, 3] + (palm_radius / mu) * n, n


def rim_min_batch(centre: np.ndarray, u: np.ndarray, v: np.ndarray, radius: float | np.ndarray,
                  apex: np.ndarray, axis: np.ndarray, mu: float | np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Minimum of the point margin over rims ``centre + radius (cos t u + sin t v)``.

    All array arguments have shape (B, 3) (``u``, ``v`` orthonormal, ``axis`` unit);
    ``radius`` and ``mu`` are scalars or shape (B,). Vectorized twin of
    :func:`_rim_min_newton` (same sampling, the 4 lowest local minima, at most
    :data:`NEWTON_STEPS` Newton steps each, without the early stop).

    Returns:
        ``(margin, t)``: the smallest margin [m] per row, shape (B,), and the rim angle
        [rad] where it is reached.
    """
    nrow = centre.shape[0]
    mu_c = np.broadcast_to(np.asarray(mu, dtype=float), (nrow,))[:, None]
    rad = np.broadcast_to(np.asarray(radius, dtype=float), (nrow,))
    d0 = centre - apex
    g0 = np.sum(d0 * axis, axis=1)
    g1 = rad * np.sum(u * axis, axis=1)
    g2 = rad * np.sum(v * axis, axis=1)
    P0 = d0 - g0[:, None] * axis
    P1 = rad[:, None] * u - g1[:, None] * axis
    P2 = rad[:, None] * v - g2[:, None] * axis
    hA = np.sum(P0 * P0, axis=1)[:, None]
    hB = np.sum(P1 * P1, axis=1)[:, None]
    hC = np.sum(P2 * P2, axis=1)[:, None]
    hD = np.sum(P0 * P1, axis=1)[:, None]
    hE = np.sum(P0 * P2, axis=1)[:, None]
    hF = np.sum(P1 * P2, axis=1)[:, None]
    g0, g1, g2 = g0[:, None], g1[:, None], g2[:, None]
    scale = 1.0 / np.sqrt(1.0 + mu_c * mu_c)

    def value(t: np.ndarray) -> np.ndarray:
        c, s = np.cos(t), np.sin(t)
        h = hA + hB * c * c + hC * s * s + 2.0 * (hD * c + hE * s + hF * c * s)
        return (mu_c * (g0 + g1 * c + g2 * s) - np.sqrt(np.maximum(h, 0.0))) * scale

    # Same method as the scalar path (_rim_min_newton): sample, then refine the (at most 4)
    # lowest discrete local minima of each row with Newton steps clipped to their cells.
    cell = 2.0 * math.pi / RIM_SAMPLES
    vals0 = value(np.broadcast_to(_T, (nrow, RIM_SAMPLES)))
    is_min = (vals0 <= vals0[:, _PREV]) & (vals0 <= vals0[:, _NEXT])
    masked = np.where(is_min, vals0, np.inf)
    nk = min(4, RIM_SAMPLES)
    k = np.argpartition(masked, nk - 1, axis=1)[:, :nk]
    t0 = k * cell
    t = t0.copy()
    best_v = np.take_along_axis(vals0, k, axis=1)
    best_t = t0.copy()
    for _ in range(NEWTON_STEPS):
        c, s = np.cos(t), np.sin(t)
        cc, ss, cs = c * c, s * s, c * s
        h = np.maximum(hA + hB * cc + hC * ss + 2.0 * (hD * c + hE * s + hF * cs), 1e-300)
        dh = 2.0 * ((hC - hB) * cs - hD * s + hE * c + hF * (cc - ss))
        ddh = 2.0 * ((hC - hB) * (cc - ss) - hD * c - hE * s) - 8.0 * hF * cs
        sq = np.sqrt(h)
        df = mu_c * (g2 * c - g1 * s) - 0.5 * dh / sq
        ddf = -mu_c * (g1 * c + g2 * s) - 0.5 * ddh / sq + 0.25 * dh * dh / (h * sq)
        convex = ddf > 0.0
        step = np.where(convex, -df / np.where(convex, ddf, 1.0), np.copysign(0.25 * cell, -df))
        t = np.clip(t + step, t0 - cell, t0 + cell)
        v = value(t)
        better = v < best_v
        best_v = np.where(better, v, best_v)
        best_t = np.where(better, t, best_t)
    j = np.argmin(best_v, axis=1)
    rows = np.arange(nrow)
    vals, ts, k = best_v, best_t, j
    return vals[rows, k], ts[rows, k]


def _rim_min_newton(coefs: list[tuple[float, ...]], mu: float) -> list[tuple[float, float]]:
    """Scalar fast path of :func:`rim_min_batch` for a few rims: sampling + bracketed Newton.

    The rim is sampled at :data:`RIM_SAMPLES` angles (vectorized); each discrete local
    minimum (the 4 lowest, as ``f`` has at most 4) is refined by Newton steps on
    ``f'(t) = 0`` clipped to its two neighbouring cells, stopping after a step below
    1e-7 rad (quadratic convergence) (at most :data:`NEWTON_STEPS`).
    Returns ``(margin, t)`` per rim.
    """
    C = np.array(coefs)
    # g and h at the samples as two small matrix products with precomputed trig bases.
    h = C[:, 3:] @ _H_BASIS
    vals = mu * (C[:, :3] @ _G_BASIS) - np.sqrt(np.maximum(h, 0.0))
    is_min = (vals <= vals[:, _PREV]) & (vals <= vals[:, _NEXT])
    scale = 1.0 / math.sqrt(1.0 + mu * mu)
    cell = 2.0 * math.pi / RIM_SAMPLES
    out = []
    step_out = 0.25 * cell
    for row, (cg0, cg1, cg2, a0, b0, c0, d0, e0, f0) in enumerate(coefs):
        vrow = vals[row].tolist()
        best_v = min(vrow)
        best_t = vrow.index(best_v) * cell
        ks = np.flatnonzero(is_min[row]).tolist()
        if len(ks) > 4:  # f has at most 4 local minima (f' = 0 has <= 8 roots); plateaus give more
            ks = sorted(ks, key=vrow.__getitem__)[:4]
        cb, f8 = c0 - b0, 8.0 * f0
        for k in ks:
            t0 = k * cell
            lo, hi = t0 - cell, t0 + cell
            # Start from the vertex of the parabola through the three samples (error O(cell^3)).
            vm, v0, vp = vrow[k - 1], vrow[k], vrow[(k + 1) % RIM_SAMPLES]
            curv = vm - 2.0 * v0 + vp
            t = t0 + (0.5 * cell * (vm - vp) / curv if curv > 0.0 else 0.0)
            # (cos, sin and h at t carry over from the step that reached t: the same values, computed once)
            ct, st = math.cos(t), math.sin(t)
            hh = a0 + b0 * ct * ct + c0 * st * st + 2.0 * (d0 * ct + e0 * st + f0 * ct * st)
            for _ in range(NEWTON_STEPS):
                if hh <= 1e-300:
                    break
                sq = math.sqrt(hh)
                c2 = ct * ct - st * st
                dh = 2.0 * (cb * ct * st - d0 * st + e0 * ct + f0 * c2)
                ddh = 2.0 * (cb * c2 - d0 * ct - e0 * st) - f8 * ct * st
                df = mu * (cg2 * ct - cg1 * st) - 0.5 * dh / sq
                ddf = -mu * (cg1 * ct + cg2 * st) - 0.5 * ddh / sq + 0.25 * dh * dh / (hh * sq)
                step = -df / ddf if ddf > 0.0 else math.copysign(step_out, -df)
                t_new = t + step  # (clipped to the two cells around the sample, as min(max(., lo), hi))
                if lo > t_new:
                    t_new = lo
                if hi < t_new:
                    t_new = hi
                ct, st = math.cos(t_new), math.sin(t_new)
                hh = a0 + b0 * ct * ct + c0 * st * st + 2.0 * (d0 * ct + e0 * st + f0 * ct * st)
                v = mu * (cg0 + cg1 * ct + cg2 * st) - math.sqrt(max(hh, 0.0))
                if v < best_v:
                    best_v, best_t = v, t_new
                if abs(t_new - t) < 1e-7:  # quadratic convergence: t is now good to ~1e-13 rad
                    break
                t = t_new
        out.append((best_v * scale, best_t))
    return out


def _margins_batch(T1: np.ndarray, T2: np.ndarray, a: float, mu: float | np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Directional margins and critical rim angles for stacks of poses (B, 4, 4).

    Outside-in only (callers reverse the normals for inside-out). Returns
    ``(m_2_in_1, m_1_in_2, t_2_in_1, t_1_in_2)``, each shape (B,).
    """
    B = T1.shape[0]
    mu_arr = np.broadcast_to(np.asarray(mu, dtype=float), (B,))
    centre = np.concatenate([T2[:, :3, 3], T1[:, :3, 3]])
    u = np.concatenate([T2[:, :3, 0], T1[:, :3, 0]])
    v = np.concatenate([T2[:, :3, 1], T1[:, :3, 1]])
    axis = np.concatenate([T1[:, :3, 2], T2[:, :3, 2]])
    mu2 = np.concatenate([mu_arr, mu_arr])
    apex = np.concatenate([T1[:, :3, 3], T2[:, :3, 3]]) + (a / mu2)[:, None] * axis
    m, t = rim_min_batch(centre, u, v, a, apex, axis, mu2)
    return m[:B], m[B:], t[:B], t[B:]


def _coefficients(rim: list[list[float]], cone: list[list[float]], radius: float, b: float) -> tuple[float, ...]:
    """Coefficients ``(g0, g1, g2, hA, hB, hC, hD, hE, hF)`` of ``g(t)`` and ``h(t)`` for the rim (of ``radius``) of
    the palm at pose ``rim`` in the cone of the palm at pose ``cone`` (both 4x4 poses as nested lists; the cone's
    apex ``c + b n``, ``b = a / mu``). In floats: the operations of the array version it replaced, so the same bits
    (``tests/test_margin.py`` keeps that version as its reference), without the arrays' calls."""
    (c0, u0, v0, o0, n0), (c1, u1, v1, o1, n1), (c2, u2, v2, o2, n2) = (
        (rim[i][3], rim[i][0], rim[i][1], cone[i][3], cone[i][2]) for i in range(3))
    d0, d1, d2 = c0 - (o0 + b * n0), c1 - (o1 + b * n1), c2 - (o2 + b * n2)  # centre - apex
    uu0, uu1, uu2 = radius * u0, radius * u1, radius * u2
    vv0, vv1, vv2 = radius * v0, radius * v1, radius * v2
    # (sum() of three floats is ((0.0 + x) + y) + z)
    g0 = 0.0 + d0 * n0 + d1 * n1 + d2 * n2
    g1 = 0.0 + uu0 * n0 + uu1 * n1 + uu2 * n2
    g2 = 0.0 + vv0 * n0 + vv1 * n1 + vv2 * n2
    p00, p01, p02 = d0 - g0 * n0, d1 - g0 * n1, d2 - g0 * n2
    p10, p11, p12 = uu0 - g1 * n0, uu1 - g1 * n1, uu2 - g1 * n2
    p20, p21, p22 = vv0 - g2 * n0, vv1 - g2 * n1, vv2 - g2 * n2
    return (g0, g1, g2, p00 * p00 + p01 * p01 + p02 * p02, p10 * p10 + p11 * p11 + p12 * p12,
            p20 * p20 + p21 * p21 + p22 * p22, p00 * p10 + p01 * p11 + p02 * p12, p00 * p20 + p01 * p21 + p02 * p22,
            p10 * p20 + p11 * p21 + p12 * p22)


def _margins_pair(A: np.ndarray, B: np.ndarray, a: float, mu: float
                  ) -> list[tuple[float, float]]:
    """``[(m_2_in_1, t), (m_1_in_2, t)]`` for one pair of (valid, outside-in) poses."""
    b = a / mu
    rows_a, rows_b = A.tolist(), B.tolist()
    return _rim_min_newton([_coefficients(rows_b, rows_a, a, b), _coefficients(rows_a, rows_b, a, b)], mu)


def closure_margin_batch(T1: np.ndarray, T2: np.ndarray, palm_radius: float, mu: float | np.ndarray,
                         *, grasp: str = "outside-in") -> np.ndarray:
    """Exact closure margins [m] for stacks of (already valid) poses, shape (B, 4, 4).

    No validation beyond the grasp keyword: meant for tests, sampling and benchmarks.
    """
    T1 = np.array(T1, dtype=float)
    T2 = np.array(T2, dtype=float)
    if as_grasp(grasp) == "inside-out":
        T1[:, :3, :3] = T1[:, :3, :3] @ _FLIP
        T2[:, :3, :3] = T2[:, :3, :3] @ _FLIP
    out = np.empty(T1.shape[0])
    mu_arr = np.broadcast_to(np.asarray(mu, dtype=float), (T1.shape[0],))
    for i in range(0, T1.shape[0], 20000):  # bounded memory
        sl = slice(i, i + 20000)
        m21, m12, _, _ = _margins_batch(T1[sl], T2[sl], float(palm_radius), mu_arr[sl])
        out[sl] = np.minimum(m21, m12)
    return out


def checked_inputs(T1: object, T2: object, palm_radius: float, mu: float,
                   grasp: str) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The validated ``(A, B, a, mu)`` of a palm pair: the effective poses (:func:`effective_poses`),
    the palm radius and the friction coefficient.

    Raises:
        InputError: Bad pose (shape, non-finite, not rigid within 1e-6), ``palm_radius``
            or ``mu`` not > 0 or out of range (:data:`~planner.validation.LENGTH_RANGE_M`,
            :data:`~planner.validation.MU_RANGE`), or an unknown ``grasp``.
    """
    A, B = effective_poses(T1, T2, grasp)
    return A, B, as_length(palm_radius, "palm_radius"), as_friction(mu, "mu")


def closure_margin_details(T1: object, T2: object, palm_radius: float, mu: float, *,
                           grasp: str = "outside-in") -> MarginDetails:
    """Exact closure margin with, per direction, the rim point that sets it.

    Args:
        T1: Pose of palm 1 (4x4, world frame; z = palm normal towards the object).
        T2: Pose of palm 2 (4x4, same frame).
        palm_radius: Palm radius ``a`` [m], > 0.
        mu: Friction coefficient, > 0.
        grasp: ``"outside-in"`` (front cones) or ``"inside-out"`` (rear cones).

    Returns:
        :class:`MarginDetails`.

    Raises:
        InputError: Bad pose (shape, non-finite, not rigid within 1e-6), ``palm_radius``
            or ``mu`` not > 0, or an unknown ``grasp``.
    """
    A, B, a, mu = checked_inputs(T1, T2, palm_radius, mu, grasp)
    return margin_details_unchecked(A, B, a, mu, grasp)


def margin_details_unchecked(A: np.ndarray, B: np.ndarray, palm_radius: float, mu: float,
                             grasp: str = "outside-in") -> MarginDetails:
    """:func:`closure_margin_details` of inputs already valid: the effective poses (:func:`checked_inputs`;
    for an outside-in grasp, rigid 4x4 float poses as they are), a palm radius and a friction coefficient in range
    (the verification's, from pinocchio and a validated problem). Reads, never writes, ``A`` and ``B``."""
    a = palm_radius
    (m21, t21), (m12, t12) = _margins_pair(A, B, a, mu)
    p21 = B[:3, 3] + a * (math.cos(t21) * B[:3, 0] + math.sin(t21) * B[:3, 1])
    p12 = A[:3, 3] + a * (math.cos(t12) * A[:3, 0] + math.sin(t12) * A[:3, 1])
    return MarginDetails(margin=min(m21, m12), margin_2_in_1=m21,
                         margin_1_in_2=m12, critical_point_2_in_1=p21,
                         critical_point_1_in_2=p12, grasp=grasp)


def closure_margin(T1: object, T2: object, palm_radius: float, mu: float, *,
                   grasp: str = "outside-in") -> float:
    """Exact signed closure margin [m] of two palms; ``> 0`` exactly for an FCGC.

    ``min(min over palm 2's rim of its margin in palm 1's cone, min over palm 1's rim of
    its margin in palm 2's cone)`` (Theorems 4.1/4.2 with the point margin of ERRATA),
    accurate to 1e-9 ``palm_radius``.

    The arguments and errors are those of :func:`closure_margin_details`.
    """
    (m21, _), (m12, _) = _margins_pair(*checked_inputs(T1, T2, palm_radius, mu, grasp))
    return min(m21, m12)


def _front_clearance(A: np.ndarray, B: np.ndarray, a: float) -> float:
    """Smallest height [m] of either palm's rim above the other palm's plane.

    The mu -> inf limit of the cones is the open half-space in front of the palm, so an
    FCGC exists for some finite mu exactly when this is > 0.
    """
    out = math.inf
    for P, Q in ((A, B), (B, A)):
        n = P[:3, 2]
        cosang = float(np.clip(n @ Q[:3, 2], -1.0, 1.0))
        out = min(out, float(n @ (Q[:3, 3] - P[:3, 3])) - a * math.sqrt(max(0.0, 1.0 - cosang * cosang)))
    return out


_PARALLEL_COS = 1.0 - 1e-9
"""Palm normals with ``n1 . n2 <= -_PARALLEL_COS`` (within about 4.5e-5 rad of antiparallel) get
the closed-form first guess of :func:`required_friction`."""


def _parallel_friction(A: np.ndarray, B: np.ndarray, a: float) -> float | None:
    """``(2a + |delta|) / w`` for palms facing each other ``w`` apart with lateral offset ``delta``
    (None if they are not nearly antiparallel or not in front of each other)."""
    n = A[:3, 2]
    if float(n @ B[:3, 2]) > -_PARALLEL_COS:
        return None
    d = B[:3, 3] - A[:3, 3]
    w = float(n @ d)
    if w <= 0.0:
        return None
    perp = d - w * n  # not sqrt(|d|^2 - w^2): that loses half the digits of a small offset
    return (2.0 * a + math.sqrt(float(perp @ perp))) / w


def required_friction(T1: object, T2: object, palm_radius: float, *, grasp: str = "outside-in") -> float:
    """Smallest friction coefficient for which the palms are in an FCGC.

    FCGC is monotone in mu (every palm cone grows with mu: all pass through the palm's
    rim and widen), so the configuration holds for every mu above the returned mu*.
    The answer is a bracket ``[lo, hi]`` with ``hi / lo - 1 <= 1e-9`` (:data:`FRICTION_RTOL`)
    on the exact verdict ``closure_margin > 0``: ``lo`` not an FCGC, ``hi`` an FCGC, and
    ``hi`` is returned. Where the palms are (nearly) parallel, facing each other ``w``
    apart with lateral offset ``delta``, the margin is ``(mu w - 2a - |delta|) / sqrt(1 + mu^2)``
    (:func:`planner.candidates.face_pair_bound` with the offset), so ``mu* = (2a + |delta|) / w``:
    that closed form is tried first and kept if the exact verdict confirms the bracket
    around it (two margin evaluations instead of about forty); otherwise, and for any other
    pose, bracketing by doubling from 1, then bisection in log(mu).

    Args:
        T1: Pose of palm 1 (4x4). T2: Pose of palm 2 (4x4).
        palm_radius: Palm radius ``a`` [m], > 0.
        grasp: ``"outside-in"`` or ``"inside-out"``.

    Returns:
        mu* (> 0), or ``math.inf`` when no friction suffices: a palm's rim is not strictly
        in front of the other palm's plane (the mu -> inf limit), or mu* > 1e12.

    Raises:
        InputError: As :func:`closure_margin`.
    """
    A, B = effective_poses(T1, T2, grasp)
    a = as_length(palm_radius, "palm_radius")
    if _front_clearance(A, B, a) <= 0.0:
        return math.inf

    def ok(mu: float) -> bool:
        (m21, _), (m12, _) = _margins_pair(A, B, a, mu)
        return min(m21, m12) > 0.0

    guess = _parallel_friction(A, B, a)
    if guess is not None:
        # the exact verdict at the boundary is decided to ~1e-10 relative: a bracket a little above
        lo = guess * (1.0 - 0.1 * FRICTION_RTOL)
        hi = lo * (1.0 + FRICTION_RTOL)
        if ok(hi) and not ok(lo):
            return hi
    lo, hi = 1.0, 1.0
    if ok(1.0):
        lo = 0.5
        while ok(lo):
            hi, lo = lo, lo * 0.5
            if lo < 1e-300:  # cannot happen for two disks (the cones shrink to rays), but never loop
                return 0.0
    else:
        hi = 2.0
        while not ok(hi):
            lo, hi = hi, hi * 2.0
            if hi > FRICTION_MAX:
                return math.inf
    while hi / lo - 1.0 > FRICTION_RTOL:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi
