"""The paper's 3-D FCGC algorithm (section 5.2.3), corrected as in ERRATA.

For one ordered pair "palm j in palm i's cone" (palm i plays the paper's palm 1):

- eqs 40-44: in palm i's frame ``c_j = (X, Y, Z)``; the frame 0 is palm i's frame turned
  about its z axis by ``psi = atan2(Y, X)``, so ``c_j = (r, 0, Z)`` with
  ``r = sqrt(X^2 + Y^2)``; palm j's normal in frame 0 is
  ``z_j = (-sin(beta) cos(alpha), sin(alpha), -cos(beta) cos(alpha))``, i.e.
  ``beta = atan2(-z_jx, -z_jz)`` and ``alpha = asin(z_jy)``.
- inequalities 45: ``Z >= 2b``, ``r < mu Z - a``, ``|beta| < 2 theta``, ``|alpha| < 2 theta``.
- step 5 (eqs 61-78): frame H at the apex ``zeta_i`` turned by
  ``rho = atan2(-sin(alpha), sin(beta) cos(alpha))`` (eq 64 as corrected), frame I turned
  from H about y by ``phi = atan2(K, cos(beta) cos(alpha))``,
  ``K = sin(phi) = sqrt(sin^2(beta) cos^2(alpha) + sin^2(alpha))``; palm j's plane is
  ``z_I = D`` (eq 69) and it cuts the cone in the conic (eq 76)::

      q(x, y) = y^2 + M x^2 + N x - P,    M = 1 - sin^2(phi) (1 + mu^2),
      N = 2 D sin(phi) cos(phi) (1 + mu^2),  P = D^2 (mu^2 - sin^2(phi) (1 + mu^2)).

  Palm j is in the cone when its centre ``(c_x, c_y)`` (eq 73) has ``q < 0`` and its
  distance to the conic (eqs 77-78) is ``>= a``. The distance is found from the Lagrange
  conditions ``x = (2 c_x + lambda N) / (2 (1 - lambda M))``, ``y = c_y / (1 - lambda)``,
  which turn ``q = 0`` into a quartic in ``lambda``; every root and the degenerate
  branches (``lambda = 1``, ``lambda = 1/M``, the vertices ``y = 0``) give candidates that
  are put back onto the conic (solving ``q = 0`` for ``y`` given ``x`` and for ``x`` given
  ``y``) before the nearest is taken. This is exact for ellipses, parabolas and
  hyperbolas (ERRATA).

The corrected algorithm (ERRATA): step 1 takes ``T1`` as palm 1 (equal palms, so
either); step 2 computes the parameters above for both orders; step 3 checks
inequalities 45 in both orders (they are necessary for either); step 4, which is wrong as
printed (eq 79's point ``e`` is on palm 1 only when ``r = 0``), is replaced by step 5 with
the roles swapped (palm 1 in palm 2's cone); step 5 checks palm 2 in palm 1's cone. The
as-printed step 4 is kept (``as_printed=True``) only to document the erratum in tests.
Inside-out grasps are the outside-in test on the palms with reversed normals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .margin import _margins_pair, checked_inputs

try:  # (numpy's private ufunc under np.linalg.eigvals, numpy 1.x and 2.x: :func:`_eigvals`)
    from numpy.linalg._umath_linalg import eigvals as _umath_eigvals
except ImportError:  # pragma: no cover - a numpy without it
    _umath_eigvals = None


@dataclass(frozen=True)
class DirectionParameters:
    """The paper's quantities for "palm j in palm i's cone" (palm i as the paper's palm 1).

    Attributes:
        Z: Height of palm j's centre along palm i's normal [m] (eq 41).
        r: Distance of palm j's centre from palm i's axis [m] (eq 42).
        alpha: Eq 44 [rad].
        beta: Eq 43 [rad].
        psi: Eq 40 [rad].
        inequalities_45: Whether inequalities 45 hold.
        D: Plane offset of eq 69 [m].
        M: Conic coefficient of eq 76 (> 0 ellipse, 0 parabola, < 0 hyperbola).
        N: Conic coefficient of eq 76 [m].
        P: Conic coefficient of eq 76 [m^2].
        centre_q: ``q`` at palm j's centre (eq 76) [m^2]; < 0 inside the cone.
        conic_distance: Distance from palm j's centre to the conic, eqs 77-78 [m].
        inside: Palm j inside palm i's cone by step 5 (``centre_q < 0`` and
            ``conic_distance >= a``).
    """

    Z: float
    r: float
    alpha: float
    beta: float
    psi: float
    inequalities_45: bool
    D: float
    M: float
    N: float
    P: float
    centre_q: float
    conic_distance: float
    inside: bool

    def to_dict(self) -> dict:
        """Plain-JSON form (NaN / inf become None)."""
        return {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class FcgcReport:
    """Result of :func:`check_fcgc`.

    Attributes:
        is_fcgc: The corrected algorithm's verdict.
        failed_step: 3 (inequalities 45), 4 (palm 1 not in palm 2's cone: step 5 with
            the roles swapped), 5 (palm 2 not in palm 1's cone), or None.
        margin: Exact signed closure margin [m] (:func:`planner.margin.closure_margin`).
        palm2_in_palm1: Parameters with palm 1 as the paper's palm 1.
        palm1_in_palm2: Parameters with the roles swapped.
        palm_radius: ``a`` [m].
        mu: Friction coefficient.
        theta: ``atan(mu)`` [rad].
        b: ``a / mu`` [m].
        grasp: ``"outside-in"`` or ``"inside-out"``.
    """

    is_fcgc: bool
    failed_step: int | None
    margin: float
    palm2_in_palm1: DirectionParameters
    palm1_in_palm2: DirectionParameters
    palm_radius: float
    mu: float
    theta: float
    b: float
    grasp: str

    @property
    def Z(self) -> float:  # noqa: N802 (the paper's name)
        """Eq 41 with palm 1 as the paper's palm 1 [m]."""
        return self.palm2_in_palm1.Z

    @property
    def r(self) -> float:
        """Eq 42 with palm 1 as the paper's palm 1 [m]."""
        return self.palm2_in_palm1.r

    @property
    def alpha(self) -> float:
        """Eq 44 with palm 1 as the paper's palm 1 [rad]."""
        return self.palm2_in_palm1.alpha

    @property
    def beta(self) -> float:
        """Eq 43 with palm 1 as the paper's palm 1 [rad]."""
        return self.palm2_in_palm1.beta

    def to_dict(self) -> dict:
        """Plain-JSON form (nested dicts, floats, bools, None)."""
        out = {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)
               if f.name not in ("palm2_in_palm1", "palm1_in_palm2")}
        out["palm2_in_palm1"] = self.palm2_in_palm1.to_dict()
        out["palm1_in_palm2"] = self.palm1_in_palm2.to_dict()
        return out


def _jsonable(v: object) -> object:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def _quadratic_roots(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real roots of ``A x^2 + B x + C = 0`` (NaN where absent); linear when ``A ~ 0``."""
    scale = np.abs(A) + np.abs(B) + np.abs(C)
    linear = np.abs(A) <= 1e-13 * np.where(scale > 0, scale, 1.0)
    disc = B * B - 4.0 * A * C
    sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
    qq = -0.5 * (B + np.where(B >= 0.0, sq, -sq))
    r1 = np.where(linear, -C / np.where(B != 0, B, np.nan), qq / np.where(A != 0, A, np.nan))
    r2 = np.where(linear, np.nan, C / np.where(qq != 0, qq, np.nan))
    return r1, r2


def quartic_coefficients(cx, cy, M, N, P):
    """Ascending coefficients ``(c0..c4)`` of the Lagrange quartic in ``lambda`` (eqs 77-78).

    Substituting ``x = (2 cx + lambda N) / (2 (1 - lambda M))`` and
    ``y = cy / (1 - lambda)`` into ``q = 0`` and multiplying by
    ``4 (1 - lambda)^2 (1 - lambda M)^2`` gives
    ``(1 - lambda)^2 Q(lambda) + 4 cy^2 (1 - lambda M)^2 = 0`` with
    ``Q = 4(M cx^2 + N cx - P) + (2 N^2 + 8 P M) lambda - (M N^2 + 4 P M^2) lambda^2``.
    Works on floats and on arrays.
    """
    q0 = 4.0 * (M * cx * cx + N * cx - P)
    q1 = 2.0 * N * N + 8.0 * P * M
    q2 = -(M * N * N + 4.0 * P * M * M)
    y4 = 4.0 * cy * cy
    return (q0 + y4, q1 - 2.0 * q0 - 2.0 * y4 * M, q2 - 2.0 * q1 + q0 + y4 * M * M, q1 - 2.0 * q2, q2)


def conic_distance(cx: np.ndarray, cy: np.ndarray, M: np.ndarray, N: np.ndarray, P: np.ndarray
                   ) -> np.ndarray:
    """Distance from ``(cx, cy)`` to the conic ``y^2 + M x^2 + N x - P = 0`` (eqs 77-78).

    Vectorized over rows (shape (B,)); ``inf`` where no candidate lies on the conic.
    """
    coef = quartic_coefficients(cx, cy, M, N, P)
    coef = np.stack(coef, axis=1)  # ascending powers of lambda, (B, 5)
    size = np.max(np.abs(coef), axis=1, keepdims=True)
    coef = coef / np.where(size > 0, size, 1.0)
    coef[:, 4] = np.where(np.all(coef == 0, axis=1), 1.0, coef[:, 4])
    for _ in range(4):  # degree drops: multiply by lambda (adds a harmless root lambda = 0)
        small = np.abs(coef[:, 4]) < 1e-12
        coef = np.where(small[:, None], np.concatenate([np.zeros_like(coef[:, :1]), coef[:, :4]], axis=1),
                        coef)
    comp = np.zeros((cx.shape[0], 4, 4))
    comp[:, 0, :] = -coef[:, 3::-1] / coef[:, 4:5]
    comp[:, [1, 2, 3], [0, 1, 2]] = 1.0
    lam = np.linalg.eigvals(comp).real  # complex roots: real part as an extra (harmless) candidate
    cxc, cyc = cx[:, None], cy[:, None]
    Mc, Nc, Pc = M[:, None], N[:, None], P[:, None]
    xl = (2.0 * cxc + lam * Nc) / (2.0 * (1.0 - lam * Mc))
    yl = cyc / (1.0 - lam)
    x1 = ((2.0 * cx + N) / (2.0 * (1.0 - M)))[:, None]            # lambda = 1 branch
    y_m = (cy * M / (M - 1.0))[:, None]                           # lambda = 1/M branch
    xs_given = np.concatenate([xl, x1], axis=1)
    ys_given = np.concatenate([yl, y_m, np.zeros_like(y_m)], axis=1)  # y = 0: the vertices
    xs_given = np.where(np.isfinite(xs_given), xs_given, np.nan)
    ys_given = np.where(np.isfinite(ys_given), ys_given, np.nan)
    g = Pc - Mc * xs_given * xs_given - Nc * xs_given
    yy = np.sqrt(np.where(g >= 0.0, g, np.nan))
    X = [xs_given, xs_given]
    Y = [yy, -yy]
    r1, r2 = _quadratic_roots(np.broadcast_to(Mc, ys_given.shape), np.broadcast_to(Nc, ys_given.shape),
                              ys_given * ys_given - Pc)
    X += [r1, r2]
    Y += [ys_given, ys_given]
    Xa = np.concatenate(X, axis=1)
    Ya = np.concatenate(Y, axis=1)
    dist = np.hypot(Xa - cxc, Ya - cyc)
    dist = np.where(np.isnan(dist), np.inf, dist)
    return np.min(dist, axis=1)


def direction_arrays(Ti: np.ndarray, Tj: np.ndarray, a: float, mu: float | np.ndarray
                     ) -> dict[str, np.ndarray]:
    """The paper's parameters for "palm j in palm i's cone", vectorized over (B, 4, 4) poses.

    Outside-in; returns arrays (B,) named as the fields of :class:`DirectionParameters`.
    """
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (Ti.shape[0],))
    b = a / mu
    theta = np.arctan(mu)
    Ri = Ti[:, :3, :3]
    cj = np.einsum("bki,bk->bi", Ri, Tj[:, :3, 3] - Ti[:, :3, 3])   # R_i^T (c_j - c_i)
    zj = np.einsum("bki,bk->bi", Ri, Tj[:, :3, 2])
    X, Y, Z = cj[:, 0], cj[:, 1], cj[:, 2]
    psi = np.arctan2(Y, X)                                            # eq 40
    r = np.hypot(X, Y)                                                # eq 42
    cp, sp = np.cos(psi), np.sin(psi)
    z0x = cp * zj[:, 0] + sp * zj[:, 1]
    z0y = -sp * zj[:, 0] + cp * zj[:, 1]
    z0z = zj[:, 2]
    beta = np.arctan2(-z0x, -z0z)                                     # eq 43
    alpha = np.arcsin(np.clip(z0y, -1.0, 1.0))                        # eq 44
    ineq = (2.0 * b <= Z) & (r < mu * Z - a) & (np.abs(beta) < 2.0 * theta) & (np.abs(alpha) < 2.0 * theta)
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    rho = np.arctan2(-sa, sb * ca)                                    # eq 64 (corrected)
    K = np.hypot(sb * ca, sa)                                         # sin(phi)
    cphi = cb * ca
    chx = r * np.cos(rho)                                             # eq 66
    chy = -r * np.sin(rho)
    chz = Z - b
    cx = cphi * chx - K * chz                                         # eq 73
    cy = chy
    D = K * chx + cphi * chz                                          # eq 69 (= c_z^I)
    k1 = 1.0 + mu * mu
    M = 1.0 - K * K * k1                                              # eq 76
    N = 2.0 * D * K * cphi * k1
    P = D * D * (mu * mu - K * K * k1)
    q_c = cy * cy + M * cx * cx + N * cx - P
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        dist = conic_distance(cx, cy, M, N, P)
    inside = (q_c < 0.0) & (dist >= a)
    return {"Z": Z, "r": r, "alpha": alpha, "beta": beta, "psi": psi, "inequalities_45": ineq,
            "D": D, "M": M, "N": N, "P": P, "centre_q": q_c, "conic_distance": dist, "inside": inside}


def _printed_step4(d: dict[str, np.ndarray], a: float, mu: float | np.ndarray) -> np.ndarray:
    """Step 4 as printed (eqs 46-60 with e from eq 79 and R from eq 80): wrong, tests only."""
    theta = np.arctan(mu)
    r, Z, alpha, beta = d["r"], d["Z"], d["alpha"], d["beta"]
    c2 = np.stack([r, np.zeros_like(r), Z], axis=1)
    z2 = np.stack([-np.sin(beta) * np.cos(alpha), np.sin(alpha), -np.cos(beta) * np.cos(alpha)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = -c2 / np.linalg.norm(c2, axis=1, keepdims=True)                       # eq 51
        cosR = np.sum(w * z2, axis=1)                                             # eq 80
        v = w - z2 / np.abs(cosR)[:, None]                  # sqrt(1 + tan^2 R) = 1 / |cos R|
        e = a * v / np.linalg.norm(v, axis=1, keepdims=True)                      # eq 79
        h = np.linalg.norm(e - c2, axis=1)                                        # eq 46
        T = np.arcsin(a / (h * np.sqrt(1.0 + mu * mu)))                           # eq 47
        S = theta - T                                                             # eq 49
        p = (e - c2) / h[:, None]                                                 # eq 50 (corrected)
        P = np.arccos(np.clip(np.sum(p * w, axis=1), -1.0, 1.0))                  # eq 52
        R = S - P                                                                 # eq 53
        xA = np.cross(e, w)
        xA = xA / np.linalg.norm(xA, axis=1, keepdims=True)                       # eq 55
        yA = np.cross(w, xA)                                                      # eq 56
        zB = -np.sin(R)[:, None] * yA + np.cos(R)[:, None] * w                    # eq 60
        alpha_extr = np.arcsin(np.clip(zB[:, 1], -1.0, 1.0))
        beta_extr = np.arctan2(-zB[:, 0], -zB[:, 2])
        return (np.abs(alpha) <= np.abs(alpha_extr)) & (np.abs(beta) <= np.abs(beta_extr))


def _companion_roots(coefs: list[tuple[float, ...]]) -> np.ndarray:
    """Real parts of the roots of ascending quartics (one eigvals call for all of them).

    Degree drops are handled as in :func:`conic_distance` (a harmless root 0 is added).
    """
    comp = np.zeros((len(coefs), 4, 4))
    for k, c in enumerate(coefs):
        size = max(abs(v) for v in c) or 1.0
        c = [v / size for v in c]
        if all(v == 0.0 for v in c):
            c[4] = 1.0
        for _ in range(4):
            if abs(c[4]) < 1e-12:
                c = [0.0, *c[:4]]
        comp[k, 0, :] = [-c[3] / c[4], -c[2] / c[4], -c[1] / c[4], -c[0] / c[4]]
        comp[k, 1, 0] = comp[k, 2, 1] = comp[k, 3, 2] = 1.0
    return _eigvals(comp).real


def _eigvals(matrices: np.ndarray) -> np.ndarray:
    """``np.linalg.eigvals`` of a stack of finite real square matrices, complex: numpy's own LAPACK call without
    its wrapper's checks (11 against 27 us for two 4x4 matrices, a one-off timing; the same values bit for bit,
    ``tests/test_paper3d.py``); the wrapper itself where numpy has no such call, or where LAPACK did not converge
    (NaN: the wrapper raises)."""
    if _umath_eigvals is not None and np.isfinite(matrices).all():  # (LAPACK prints its complaint about a NaN)
        with np.errstate(invalid="ignore"):  # (a LAPACK that did not converge: NaN, and the wrapper below)
            values = _umath_eigvals(matrices, signature="d->D")
        if np.isfinite(values).all():
            return values
    return np.linalg.eigvals(matrices)


def _direction_scalar(Ti: np.ndarray, Tj: np.ndarray, a: float, mu: float) -> dict[str, float]:
    """Scalar twin of :func:`direction_arrays` up to the conic (fast path of :func:`check_fcgc`)."""
    b = a / mu
    theta = math.atan(mu)
    R = Ti[:3, :3]
    cj = (R.T @ (Tj[:3, 3] - Ti[:3, 3])).tolist()
    zj = (R.T @ Tj[:3, 2]).tolist()
    X, Y, Z = cj
    psi = math.atan2(Y, X)
    r = math.hypot(X, Y)
    cp, sp = math.cos(psi), math.sin(psi)
    z0x = cp * zj[0] + sp * zj[1]
    z0y = -sp * zj[0] + cp * zj[1]
    beta = math.atan2(-z0x, -zj[2])
    alpha = math.asin(min(1.0, max(-1.0, z0y)))
    ineq = 2.0 * b <= Z and r < mu * Z - a and abs(beta) < 2.0 * theta and abs(alpha) < 2.0 * theta
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    rho = math.atan2(-sa, sb * ca)
    K = math.hypot(sb * ca, sa)
    cphi = cb * ca
    chx, chy, chz = r * math.cos(rho), -r * math.sin(rho), Z - b
    cx = cphi * chx - K * chz
    cy = chy
    D = K * chx + cphi * chz
    k1 = 1.0 + mu * mu
    M = 1.0 - K * K * k1
    N = 2.0 * D * K * cphi * k1
    P = D * D * (mu * mu - K * K * k1)
    q_c = cy * cy + M * cx * cx + N * cx - P
    return {"Z": Z, "r": r, "alpha": alpha, "beta": beta, "psi": psi, "inequalities_45": ineq,
            "D": D, "M": M, "N": N, "P": P, "centre_q": q_c, "_cx": cx, "_cy": cy}


def _conic_distance_scalar(cx: float, cy: float, M: float, N: float, P: float, lams: list[float]) -> float:
    """Scalar twin of :func:`conic_distance` given the quartic's roots ``lams``."""
    xs, ys = [], [0.0]                        # y = 0: the vertices
    for lam in lams:
        den = 2.0 * (1.0 - lam * M)
        if den != 0.0:
            xs.append((2.0 * cx + lam * N) / den)
        if lam != 1.0:
            ys.append(cy / (1.0 - lam))
    if M != 1.0:
        xs.append((2.0 * cx + N) / (2.0 * (1.0 - M)))   # lambda = 1 branch
        ys.append(cy * M / (M - 1.0))                  # lambda = 1/M branch
    best = math.inf
    for x in xs:                              # put back onto the conic: y from x
        g = P - M * x * x - N * x
        if g >= 0.0 and math.isfinite(g):
            yy = math.sqrt(g)
            best = min(best, math.hypot(x - cx, yy - cy), math.hypot(x - cx, -yy - cy))
    for y in ys:                              # ... and x from y
        C = y * y - P
        if not math.isfinite(C):
            continue
        scale = abs(M) + abs(N) + abs(C)
        if abs(M) <= 1e-13 * scale:
            roots = [-C / N] if N != 0.0 else []
        else:
            disc = N * N - 4.0 * M * C
            if disc < 0.0:
                continue
            qq = -0.5 * (N + math.copysign(math.sqrt(disc), N))
            roots = [qq / M] + ([C / qq] if qq != 0.0 else [])
        for x in roots:
            best = min(best, math.hypot(x - cx, y - cy))
    return best


def algorithm_arrays(T1: np.ndarray, T2: np.ndarray, a: float, mu: float | np.ndarray, *,
                     as_printed: bool = False) -> dict[str, object]:
    """The corrected algorithm on stacks of valid outside-in poses (B, 4, 4).

    Returns ``{"is_fcgc", "failed_step" (0 = none), "d21", "d12"}`` with the direction
    dicts of :func:`direction_arrays`. ``as_printed=True`` uses the paper's step 4 and
    checks inequalities 45 for palm 1's direction only (tests only).
    """
    B = T1.shape[0]
    mu_arr = np.broadcast_to(np.asarray(mu, dtype=float), (B,))
    both = direction_arrays(np.concatenate([T1, T2]), np.concatenate([T2, T1]), a,
                            np.concatenate([mu_arr, mu_arr]))
    d21 = {k: v[:B] for k, v in both.items()}
    d12 = {k: v[B:] for k, v in both.items()}
    if as_printed:
        ok3 = d21["inequalities_45"]
        ok4 = _printed_step4(d21, a, mu_arr)
    else:
        ok3 = d21["inequalities_45"] & d12["inequalities_45"]
        ok4 = d12["inside"]
    ok5 = d21["inside"]
    failed = np.where(~ok3, 3, np.where(~ok4, 4, np.where(~ok5, 5, 0)))
    return {"is_fcgc": failed == 0, "failed_step": failed, "d21": d21, "d12": d12}


def _steps(A: np.ndarray, B: np.ndarray, a: float, mu: float) -> tuple[dict, dict, int]:
    """The corrected algorithm's parameters of both orders (palm 2 in palm 1's cone, then palm 1 in palm 2's: the
    fields of :class:`DirectionParameters`, which :func:`check_fcgc` makes of them) and the step that failed (0:
    none), for validated poses."""
    d21 = _direction_scalar(A, B, a, mu)
    d12 = _direction_scalar(B, A, a, mu)
    lams = _companion_roots([quartic_coefficients(d["_cx"], d["_cy"], d["M"], d["N"], d["P"])
                             for d in (d21, d12)])
    for d, lam in zip((d21, d12), lams, strict=True):
        dist = _conic_distance_scalar(d.pop("_cx"), d.pop("_cy"), d["M"], d["N"], d["P"], lam.tolist())
        d["conic_distance"], d["inside"] = dist, d["centre_q"] < 0.0 and dist >= a
    # Step 3 (both orders), step 4 (replaced: step 5 with the roles swapped), step 5.
    failed = (3 if not (d21["inequalities_45"] and d12["inequalities_45"])
              else 4 if not d12["inside"] else 5 if not d21["inside"] else 0)
    return d21, d12, failed


def fcgc_verdict(T1: object, T2: object, palm_radius: float, mu: float, *,
                 grasp: str = "outside-in") -> tuple[bool, int | None]:
    """The verdict of :func:`check_fcgc` alone, ``(is_fcgc, failed_step)``: the paper's algorithm without the
    exact closure margin the report carries (the verification has that margin from its own check, so it asks
    only for this; half the cost of :func:`check_fcgc`).

    Raises:
        InputError: As :func:`check_fcgc`.
    """
    return fcgc_verdict_unchecked(*checked_inputs(T1, T2, palm_radius, mu, grasp))


def fcgc_verdict_unchecked(A: np.ndarray, B: np.ndarray, palm_radius: float, mu: float) -> tuple[bool, int | None]:
    """:func:`fcgc_verdict` of inputs already valid (:func:`~planner.geometry.margin.margin_details_unchecked`)."""
    failed = _steps(A, B, palm_radius, mu)[2]
    return failed == 0, failed or None


def check_fcgc(T1: object, T2: object, palm_radius: float, mu: float, *,
               grasp: str = "outside-in") -> FcgcReport:
    """The paper's 3-D algorithm (section 5.2.3) with the ERRATA corrections.

    Palm 1 is ``T1``: the paper takes the palm with the smaller cone, and the palms here
    are equal (same radius and friction), so either will do; the corrected algorithm
    checks both orders anyway. For inside-out grasps the parameters are those of the
    palms with reversed normals (the rear cones, eq 24b). Costs about 0.3 ms per call.

    Args:
        T1: Pose of palm 1 (4x4, world frame; z = palm normal towards the object).
        T2: Pose of palm 2 (4x4, same frame).
        palm_radius: Palm radius ``a`` [m], > 0 (both palms).
        mu: Friction coefficient, > 0 (both palms).
        grasp: ``"outside-in"`` (front cones) or ``"inside-out"`` (rear cones).

    Returns:
        :class:`FcgcReport`: the verdict, the failed step, the paper's parameters for
        both orders and the exact closure margin.

    Raises:
        InputError: Bad pose (shape, non-finite, not rigid within 1e-6), ``palm_radius``
            or ``mu`` not > 0, or an unknown ``grasp``.
    """
    A, B, a, mu = checked_inputs(T1, T2, palm_radius, mu, grasp)
    d21, d12, failed = _steps(A, B, a, mu)
    (m21, _), (m12, _) = _margins_pair(A, B, a, mu)
    return FcgcReport(is_fcgc=failed == 0, failed_step=failed or None, margin=min(m21, m12),
                      palm2_in_palm1=DirectionParameters(**d21), palm1_in_palm2=DirectionParameters(**d12),
                      palm_radius=a, mu=mu, theta=math.atan(mu), b=a / mu, grasp=grasp)
