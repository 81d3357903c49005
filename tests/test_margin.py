"""Exact closure margin and required friction (planner/margin.py) against independent references.

References: dense rim sampling (inscribed points over-estimate the minimum, points on the
circumscribed polygon under-estimate it: ERRATA), closed forms for coaxial palms, and the
geometric definition of the point margin. Tolerances are stated per test.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fcgc_sampling import near_fcgc_pairs, random_poses
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import InputError, closure_margin, closure_margin_details, required_friction
from planner.geometry.margin import closure_margin_batch, point_margin
from planner.transforms import make_transform, rot_x, rpy_to_matrix

K_BRUTE = 100_000
_T = np.arange(K_BRUTE) * (2.0 * math.pi / K_BRUTE)


def brute_rim_margin(T_cone: np.ndarray, T_rim: np.ndarray, a: float, mu: float, radius: float) -> float:
    """min over ``K_BRUTE`` points of a circle of ``radius`` in palm ``T_rim``'s plane."""
    n = T_cone[:3, 2]
    pts = T_rim[:3, 3] + radius * (np.cos(_T)[:, None] * T_rim[:3, 0] + np.sin(_T)[:, None] * T_rim[:3, 1])
    return float(point_margin(pts, T_cone[:3, 3] + (a / mu) * n, n, mu).min())


def facing(Z: float, x: float = 0.0, tilt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Palm 1 at the origin (normal +z), palm 2 at (x, 0, Z) facing it, tilted about y."""
    return np.eye(4), make_transform(rpy_to_matrix(math.pi, tilt, 0.0), [x, 0.0, Z])


def test_exact_margin_matches_dense_rim_sampling():
    """Within the sampling bounds: circumscribed <= exact <= inscribed, and within 1e-9 a."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for k in range(120):
        a, mu = float(rng.uniform(0.05, 1.0)), float(rng.uniform(0.2, 3.0))
        if k % 2:
            T1, T2 = (x[0] for x in near_fcgc_pairs(rng, 1, a, mu))
        else:
            T1, T2 = random_poses(rng, 2, spread=2.0)
        d = closure_margin_details(T1, T2, a, mu)
        for exact, Tc, Tr in ((d.margin_2_in_1, T1, T2), (d.margin_1_in_2, T2, T1)):
            inscribed = brute_rim_margin(Tc, Tr, a, mu, a)
            circumscribed = brute_rim_margin(Tc, Tr, a, mu, a / math.cos(math.pi / K_BRUTE))
            assert circumscribed - 1e-12 <= exact <= inscribed + 1e-12
            worst = max(worst, (inscribed - exact) / a)
        assert d.margin == min(d.margin_2_in_1, d.margin_1_in_2)
    assert worst <= 1e-9


def test_critical_points_are_rim_points_with_the_margin():
    rng = np.random.default_rng(12)
    T1, T2 = near_fcgc_pairs(rng, 20, 0.2, 0.8)
    for A, B in zip(T1, T2, strict=True):
        d = closure_margin_details(A, B, 0.2, 0.8)
        for p, Tc, Tr, m in ((d.critical_point_2_in_1, A, B, d.margin_2_in_1),
                             (d.critical_point_1_in_2, B, A, d.margin_1_in_2)):
            local = Tr[:3, :3].T @ (p - Tr[:3, 3])
            assert abs(np.hypot(local[0], local[1]) - 0.2) < 1e-12 and abs(local[2]) < 1e-12
            apex = Tc[:3, 3] + (0.2 / 0.8) * Tc[:3, 2]
            assert abs(float(point_margin(p, apex, Tc[:3, 2], 0.8)) - m) < 1e-12
        assert np.array_equal(d.critical_point, d.critical_point_2_in_1 if d.critical_palm == 2
                              else d.critical_point_1_in_2)
        json.dumps(d.to_dict())


def test_batch_and_scalar_paths_agree():
    rng = np.random.default_rng(13)
    T1, T2 = near_fcgc_pairs(rng, 300, 0.3, 1.2)
    batch = closure_margin_batch(T1, T2, 0.3, 1.2)
    single = np.array([closure_margin(A, B, 0.3, 1.2) for A, B in zip(T1, T2, strict=True)])
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)


def test_point_margin_is_distance_to_cone_surface():
    mu = 0.7
    th = math.atan(mu)
    # On the axis at distance L from the apex: distance to the surface L sin(theta).
    assert float(point_margin([0, 0, 3.0], [0, 0, 1.0], [0, 0, 1.0], mu)) == pytest.approx(2.0 * math.sin(th))
    # On the surface: 0; outside, beside the surface: minus the distance.
    surf = np.array([math.sin(th), 0.0, math.cos(th)]) * 2.0
    assert abs(float(point_margin(surf, [0, 0, 0], [0, 0, 1], mu))) < 1e-15
    normal_out = np.array([math.cos(th), 0.0, -math.sin(th)])
    assert float(point_margin(surf + 0.1 * normal_out, [0, 0, 0], [0, 0, 1], mu)) == pytest.approx(-0.1)


@pytest.mark.parametrize("mu", [0.3, 1.0, 2.5])
def test_coaxial_facing_palms_closed_form(mu):
    """Rim at height Z, radius a; apex at b: margin (mu (Z - b) - a) / sqrt(1 + mu^2), 0 at Z = 2b."""
    a = 0.15
    b = a / mu
    for Z in (2.0 * b, 3.0 * b, 10.0 * b, 0.5 * b):
        T1, T2 = facing(Z)
        expected = (mu * (Z - b) - a) / math.sqrt(1.0 + mu * mu)
        assert closure_margin(T1, T2, a, mu) == pytest.approx(expected, abs=1e-12)


def test_inside_out_is_outside_in_with_reversed_normals():
    rng = np.random.default_rng(14)
    T1, T2 = near_fcgc_pairs(rng, 30, 0.2, 0.9)
    flip = make_transform(rot_x(math.pi))
    for A, B in zip(T1, T2, strict=True):
        assert closure_margin(A @ flip, B @ flip, 0.2, 0.9, grasp="inside-out") == pytest.approx(
            closure_margin(A, B, 0.2, 0.9), abs=1e-12)
        assert required_friction(A @ flip, B @ flip, 0.2, grasp="inside-out") == pytest.approx(
            required_friction(A, B, 0.2), rel=1e-8)


def test_required_friction_examples():
    a = 0.1
    # Coaxial facing palms at distance Z: margin 0 when mu (Z - a/mu) = a, i.e. mu* = 2a / Z.
    T1, T2 = facing(0.5)
    assert required_friction(T1, T2, a) == pytest.approx(2 * a / 0.5, rel=1e-8)
    # Palm 2 behind palm 1's plane, or facing away: no friction suffices.
    assert required_friction(*facing(-0.5), a) == math.inf
    assert required_friction(np.eye(4), make_transform(None, [0, 0, 0.5]), a) == math.inf
    # Tilted by 90 degrees close to palm 1: part of palm 2's rim is behind palm 1's plane.
    assert required_friction(*facing(0.05, tilt=math.pi / 2), a) == math.inf


@st.composite
def pair(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    a = draw(st.floats(0.05, 0.5))
    mu = draw(st.floats(0.3, 2.0))
    T1, T2 = near_fcgc_pairs(rng, 1, a, mu)
    G = random_poses(rng, 1, spread=3.0)[0]
    return T1[0], T2[0], a, mu, G


@settings(max_examples=60, deadline=None)
@given(pair())
def test_rigid_motion_invariance_and_swap_symmetry(p):
    T1, T2, a, mu, G = p
    m = closure_margin(T1, T2, a, mu)
    assert closure_margin(G @ T1, G @ T2, a, mu) == pytest.approx(m, abs=1e-9 * max(1.0, abs(m)))
    assert closure_margin(T2, T1, a, mu) == pytest.approx(m, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(pair(), st.floats(1.01, 3.0))
def test_verdict_monotone_in_mu(p, factor):
    T1, T2, a, mu, _ = p
    if closure_margin(T1, T2, a, mu) > 0:
        assert closure_margin(T1, T2, a, mu * factor) > 0
    else:
        assert closure_margin(T1, T2, a, mu / factor) <= 0


@settings(max_examples=40, deadline=None)
@given(pair())
def test_required_friction_consistent_with_the_check(p):
    T1, T2, a, _, _ = p
    mu_star = required_friction(T1, T2, a)
    if math.isinf(mu_star):
        assert closure_margin(T1, T2, a, 1e6) <= 0
    else:
        assert closure_margin(T1, T2, a, mu_star * (1 + 1e-6)) > 0
        assert closure_margin(T1, T2, a, mu_star * (1 - 1e-6)) <= 0


NOT_RIGID = np.diag([1.0, 1.0, 1.0 + 1e-5, 1.0])


BAD_INPUTS = [
    ({"T1": np.full((4, 4), np.nan)}, "T1"),
    ({"T2": np.where(np.eye(4) > 0, np.inf, 0.0)}, "T2"),
    ({"T1": NOT_RIGID}, "T1"),
    ({"T2": np.diag([1.0, 1.0, -1.0, 1.0])}, "T2"),
    ({"T1": np.eye(3)}, "T1"),
    ({"T2": "pose"}, "T2"),
    ({"palm_radius": 0.0}, "palm_radius"),
    ({"palm_radius": -0.1}, "palm_radius"),
    ({"palm_radius": float("nan")}, "palm_radius"),
    ({"mu": 0.0}, "mu"),
    ({"mu": -1.0}, "mu"),
    ({"mu": float("inf")}, "mu"),
    ({"grasp": "outside"}, "grasp"),
    ({"grasp": None}, "grasp"),
]


@pytest.mark.parametrize(("kwargs", "field", "fn"), [
    (k, f, fn) for fn in ("closure_margin", "closure_margin_details", "required_friction")
    for k, f in BAD_INPUTS if not (fn == "required_friction" and f == "mu")])
def test_bad_input_names_the_argument(kwargs, field, fn):
    args = {"T1": np.eye(4), "T2": facing(1.0)[1], "palm_radius": 0.1, "mu": 0.5, "grasp": "outside-in"}
    args.update(kwargs)
    if fn == "required_friction":
        del args["mu"]
    func = {"closure_margin": closure_margin, "closure_margin_details": closure_margin_details,
            "required_friction": required_friction}[fn]
    T1, T2 = args.pop("T1"), args.pop("T2")
    with pytest.raises(InputError) as e:
        func(T1, T2, **args)
    assert e.value.field == field
    if field == "grasp":
        assert "outside-in" in str(e.value) and "inside-out" in str(e.value)


def test_rigid_tolerance_is_1e_6():
    almost = np.eye(4)
    almost[0, 1] = 1e-7
    closure_margin(almost, facing(1.0)[1], 0.1, 0.5)  # accepted
    with pytest.raises(InputError):
        closure_margin(NOT_RIGID, facing(1.0)[1], 0.1, 0.5)


@settings(max_examples=60, deadline=None)
@given(pair())
def test_the_verifications_unchecked_calls_give_the_checked_ones_results(p):
    """The verification skips validating its own inputs (pinocchio's poses, a validated problem's radius and
    friction): ``margin_details_unchecked`` and ``fcgc_verdict_unchecked`` give what ``closure_margin_details`` and
    ``fcgc_verdict`` do, bit for bit, and leave the poses as they were."""
    from planner.geometry.margin import margin_details_unchecked
    from planner.geometry.paper3d import fcgc_verdict, fcgc_verdict_unchecked

    T1, T2, a, mu, G = p
    A, B = G @ T1, G @ T2
    before = A.copy(), B.copy()
    checked, unchecked = closure_margin_details(A, B, a, mu), margin_details_unchecked(A, B, a, mu)
    assert checked.to_dict() == unchecked.to_dict()
    assert fcgc_verdict(A, B, a, mu) == fcgc_verdict_unchecked(A, B, a, mu)
    assert np.array_equal(A, before[0]) and np.array_equal(B, before[1])


def test_the_rim_coefficients_are_the_array_versions_bit_for_bit():
    """``_margins_pair`` computes each rim's coefficients from the two poses as lists of floats (``_coefficients``):
    the same operations as the array version it replaced (:func:`_array_coefficients`, kept here as the reference),
    so the same bits, signed zeros too, on 20 000 random pairs: rotated, square-standing (signed permutations, their
    zeros signed at random) and facing palms (the one's normal the other's reversed, the planner's grasps)."""
    from planner.geometry.margin import _coefficients

    rng = np.random.default_rng(17)
    for k in range(20_000):
        A, B = np.eye(4), np.eye(4)
        A[:3, :3] = _rotation(rng)
        if k % 3 == 1:
            P = np.zeros((3, 3))
            P[np.arange(3), rng.permutation(3)] = rng.choice([-1.0, 1.0], 3)
            P[P == 0.0] = rng.choice([0.0, -0.0], 6)
            A[:3, :3], B[:3, :3] = P, -P if k % 2 else P
        else:
            B[:3, :3] = A[:3, :3] @ np.diag([1.0, -1.0, -1.0]) if k % 3 == 2 else _rotation(rng)
        A[:3, 3], B[:3, 3] = (rng.normal(size=3) * rng.choice([0.0, 0.1, 1.0]) for _ in range(2))
        a, mu = float(rng.uniform(0.01, 0.1)), float(rng.uniform(0.1, 1.5))
        b = a / mu
        arrays = [_array_coefficients(B[:3, 3], B[:3, 0], B[:3, 1], a, A[:3, 3] + b * A[:3, 2], A[:3, 2]),
                  _array_coefficients(A[:3, 3], A[:3, 0], A[:3, 1], a, B[:3, 3] + b * B[:3, 2], B[:3, 2])]
        lists = [_coefficients(B.tolist(), A.tolist(), a, b), _coefficients(A.tolist(), B.tolist(), a, b)]
        assert np.array(arrays).tobytes() == np.array(lists).tobytes()


def _array_coefficients(centre: np.ndarray, u: np.ndarray, v: np.ndarray, radius: float, apex: np.ndarray,
                        axis: np.ndarray) -> tuple[float, ...]:
    """The rim coefficients as the planner computed them before stop 42, from arrays (the reference above)."""
    d0 = (centre - apex).tolist()
    n = axis.tolist()
    uu = (radius * u).tolist()
    vv = (radius * v).tolist()
    g0 = sum(p * q for p, q in zip(d0, n, strict=True))
    g1 = sum(p * q for p, q in zip(uu, n, strict=True))
    g2 = sum(p * q for p, q in zip(vv, n, strict=True))
    P0 = [p - g0 * q for p, q in zip(d0, n, strict=True)]
    P1 = [p - g1 * q for p, q in zip(uu, n, strict=True)]
    P2 = [p - g2 * q for p, q in zip(vv, n, strict=True)]

    def dot(x: list[float], y: list[float]) -> float:
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    return (g0, g1, g2, dot(P0, P0), dot(P1, P1), dot(P2, P2), dot(P0, P1), dot(P0, P2), dot(P1, P2))


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A random rotation (a normalized random quaternion, written out)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
