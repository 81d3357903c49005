"""The corrected 3-D algorithm of section 5.2.3 (planner/paper3d.py) against the exact margin.

Reference: the exact closure margin (planner/margin.py, itself checked against dense rim
sampling in test_margin.py). Verdicts are compared away from |margin| < 1e-9 m.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fcgc_sampling import near_fcgc_pairs, paper_pose, random_poses
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import InputError, check_fcgc, closure_margin
from planner.geometry.margin import closure_margin_batch
from planner.geometry.paper2d import algorithm_2d_arrays, margin_2d_arrays
from planner.geometry.paper3d import algorithm_arrays, fcgc_verdict
from planner.transforms import make_transform, rot_x, rpy_to_matrix

A = 0.3


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_corrected_algorithm_agrees_with_exact_margin(mu):
    """50 000 random configurations per mu (both verdicts frequent): 0 disagreements."""
    rng = np.random.default_rng(31 + int(10 * mu))
    T1, T2 = near_fcgc_pairs(rng, 52_000, A, mu)
    m = closure_margin_batch(T1, T2, A, mu)
    keep = np.abs(m) > 1e-9
    assert keep.sum() >= 50_000
    exact = m > 0
    assert 0.15 < exact.mean() < 0.85
    got = algorithm_arrays(T1, T2, A, mu)["is_fcgc"]
    assert np.count_nonzero((got != exact) & keep) == 0


def test_step4_as_printed_is_wrong():
    """Erratum: as printed, steps 1-5 reject 26-35 % of true FCGCs (measured here; some with a
    margin of several palm radii) and accept some configurations that are not FCGCs."""
    rejected, false_accepts, worst = [], 0, 0.0
    for mu in (0.5, 1.0, 2.0):
        rng = np.random.default_rng(32)
        T1, T2 = near_fcgc_pairs(rng, 12_000, A, mu)
        m = closure_margin_batch(T1, T2, A, mu)
        exact, keep = m > 0, np.abs(m) > 1e-9
        printed = algorithm_arrays(T1, T2, A, mu, as_printed=True)["is_fcgc"]
        rejected.append(np.count_nonzero(exact & ~printed) / np.count_nonzero(exact))
        false_accepts += np.count_nonzero(~exact & printed & keep)
        worst = max(worst, float(m[exact & ~printed].max()) / A)
    assert min(rejected) > 0.15
    assert false_accepts > 0
    assert worst > 2.0


def test_scalar_check_matches_batch_algorithm():
    rng = np.random.default_rng(33)
    T1, T2 = near_fcgc_pairs(rng, 300, A, 0.8)
    res = algorithm_arrays(T1, T2, A, 0.8)
    m = closure_margin_batch(T1, T2, A, 0.8)
    for i in range(300):
        rep = check_fcgc(T1[i], T2[i], A, 0.8)
        assert rep.is_fcgc == bool(res["is_fcgc"][i])
        assert (rep.failed_step or 0) == int(res["failed_step"][i])
        assert fcgc_verdict(T1[i], T2[i], A, 0.8) == (rep.is_fcgc, rep.failed_step)  # the verification's call
        assert rep.margin == pytest.approx(m[i], abs=1e-12)
        for name, d in (("palm2_in_palm1", res["d21"]), ("palm1_in_palm2", res["d12"])):
            p = getattr(rep, name)
            for key in ("Z", "r", "alpha", "beta", "M", "N", "P", "centre_q"):
                assert getattr(p, key) == pytest.approx(float(d[key][i]), rel=1e-9, abs=1e-12)
            if math.isfinite(p.conic_distance):
                assert p.conic_distance == pytest.approx(float(d["conic_distance"][i]), rel=1e-7, abs=1e-10)


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_inequalities_45_and_tight_bounds_are_necessary(mu):
    """For every true FCGC of a wide sampler: 45a-d hold, and |alpha| < theta,
    beta in (t - theta, t + theta) with t = atan(r / Z) (ERRATA, eq 45d)."""
    rng = np.random.default_rng(34)
    T1, T2 = near_fcgc_pairs(rng, 30_000, A, mu, wide=True)
    exact = closure_margin_batch(T1, T2, A, mu) > 0
    assert exact.sum() > 500
    d = algorithm_arrays(T1, T2, A, mu)["d21"]
    th = math.atan(mu)
    assert np.all(d["inequalities_45"][exact])
    Z, r, alpha, beta = (d[k][exact] for k in ("Z", "r", "alpha", "beta"))
    t = np.arctan2(r, Z)
    assert np.all(np.abs(alpha) < th)
    # beta's sign follows palm 2's tilt towards or away from palm 1's axis: (t - theta, t + theta).
    assert np.all((beta > t - th) & (beta < t + th))


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_at_z_equal_2b_only_alpha_beta_r_zero(mu):
    """Z = 2b: the margin is 0 at alpha = beta = r = 0 and negative everywhere else."""
    rng = np.random.default_rng(35)
    b, th = A / mu, math.atan(mu)
    n = 4000
    r = rng.uniform(0.0, 1.0, n) * (mu * 2 * b - A) * rng.choice([0.0, 1.0], n)
    alpha = rng.uniform(-th, th, n) * rng.choice([0.0, 1.0], n)
    beta = rng.uniform(-th, th, n) * rng.choice([0.0, 1.0], n)
    nonzero = (r > 0) | (alpha != 0) | (beta != 0)
    T2 = paper_pose(r, np.full(n, 2 * b), alpha, beta, rng.uniform(-3, 3, n), rng.uniform(-3, 3, n))
    T1 = np.tile(np.eye(4), (n, 1, 1))
    m = closure_margin_batch(T1, T2, A, mu)
    assert np.all(m[nonzero] < 0)
    assert np.all(np.abs(m[~nonzero]) < 1e-12)
    assert not np.any(algorithm_arrays(T1, T2, A, mu)["is_fcgc"][nonzero])


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_alpha_zero_equals_2d(mu):
    """alpha = 0: the 3-D verdict (algorithm and exact) equals the 2-D one; 3-D beta = -2-D beta."""
    rng = np.random.default_rng(36)
    b, th = A / mu, math.atan(mu)
    n = 20_000
    y = rng.uniform(2.0 * b, 8.0 * b + 4.0 * A, n)
    x = rng.uniform(-1.0, 1.0, n) * (mu * y - A)
    beta2 = rng.uniform(-2.0 * th, 2.0 * th, n)
    T1 = np.tile(np.eye(4), (n, 1, 1))
    T2 = np.tile(np.eye(4), (n, 1, 1))
    # Palm 2 centre (x, 0, y), normal (sin beta2, 0, -cos beta2): the 2-D picture in the x-z plane.
    T2[:, :3, 0] = np.stack([np.cos(beta2), np.zeros(n), np.sin(beta2)], 1)
    T2[:, :3, 1] = np.array([0.0, -1.0, 0.0])
    T2[:, :3, 2] = np.stack([np.sin(beta2), np.zeros(n), -np.cos(beta2)], 1)
    T2[:, :3, 3] = np.stack([x, np.zeros(n), y], 1)
    m2 = margin_2d_arrays(x, y, beta2, A, mu)
    m3 = closure_margin_batch(T1, T2, A, mu)
    keep = np.abs(m2) > 1e-9
    assert 0.15 < (m2 > 0).mean() < 0.85
    assert np.array_equal((m3 > 0)[keep], (m2 > 0)[keep])
    res = algorithm_arrays(T1, T2, A, mu)
    assert np.array_equal(res["is_fcgc"][keep], algorithm_2d_arrays(x, y, beta2, A, mu)["is_fcgc"][keep])
    pos = x > 0
    np.testing.assert_allclose(res["d21"]["beta"][pos], -beta2[pos], atol=1e-12)
    np.testing.assert_allclose(res["d21"]["alpha"], 0.0, atol=1e-12)


def test_inside_out_is_outside_in_with_reversed_normals():
    rng = np.random.default_rng(37)
    T1, T2 = near_fcgc_pairs(rng, 40, A, 1.0)
    flip = make_transform(rot_x(math.pi))
    for P, Q in zip(T1, T2, strict=True):
        out = check_fcgc(P, Q, A, 1.0)
        ins = check_fcgc(P @ flip, Q @ flip, A, 1.0, grasp="inside-out")
        assert ins.is_fcgc == out.is_fcgc and ins.failed_step == out.failed_step
        assert pytest.approx(out.Z, abs=1e-12) == ins.Z and ins.margin == pytest.approx(out.margin, abs=1e-12)
        assert ins.grasp == "inside-out"


def test_report_contents():
    T2 = make_transform(rpy_to_matrix(math.pi + 0.1, 0.05, 0.3), [0.1, 0.05, 3.0])
    rep = check_fcgc(np.eye(4), T2, 0.5, 1.0)
    assert rep.is_fcgc and rep.failed_step is None and rep.margin > 0
    assert rep.Z == 3.0 and rep.r == pytest.approx(math.hypot(0.1, 0.05))
    assert (rep.alpha, rep.beta) == (rep.palm2_in_palm1.alpha, rep.palm2_in_palm1.beta)
    assert rep.palm2_in_palm1.inside and rep.palm1_in_palm2.inside
    assert rep.palm2_in_palm1.conic_distance >= 0.5
    d = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert d["is_fcgc"] is True and d["palm2_in_palm1"]["Z"] == 3.0 and d["failed_step"] is None
    with pytest.raises(AttributeError):
        rep.is_fcgc = False  # frozen


@pytest.mark.parametrize(("T2", "step"), [
    (make_transform(rpy_to_matrix(math.pi, 0, 0), [0.0, 0.0, 0.9]), 3),      # Z < 2b
    (make_transform(rpy_to_matrix(math.pi, 0.6, 0), [0.0, 0.0, 3.0]), 4),    # palm 2 tilted away
    (make_transform(rpy_to_matrix(math.pi, 0.654, 0), [2.3, 0.0, 3.0]), 5),  # beyond cone 1's edge
])
def test_failed_steps(T2, step):
    rep = check_fcgc(np.eye(4), T2, 0.5, 1.0)
    assert rep.failed_step == step and not rep.is_fcgc and rep.margin <= 0


@st.composite
def pair(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    mu = draw(st.floats(0.3, 2.0))
    T1, T2 = near_fcgc_pairs(rng, 1, A, mu)
    return T1[0], T2[0], mu, random_poses(rng, 1, spread=3.0)[0]


@settings(max_examples=80, deadline=None)
@given(pair())
def test_rigid_motion_invariance_and_swap_symmetry(p):
    T1, T2, mu, G = p
    rep = check_fcgc(T1, T2, A, mu)
    if abs(rep.margin) < 1e-9:
        return
    moved = check_fcgc(G @ T1, G @ T2, A, mu)
    assert moved.is_fcgc == rep.is_fcgc
    for key in ("Z", "r", "alpha", "beta"):
        assert getattr(moved, key) == pytest.approx(getattr(rep, key), abs=1e-9)
    swapped = check_fcgc(T2, T1, A, mu)
    assert swapped.is_fcgc == rep.is_fcgc
    assert pytest.approx(rep.palm1_in_palm2.Z, abs=1e-12) == swapped.palm2_in_palm1.Z


@settings(max_examples=60, deadline=None)
@given(pair(), st.floats(1.01, 3.0))
def test_monotone_in_mu(p, factor):
    T1, T2, mu, _ = p
    if check_fcgc(T1, T2, A, mu).is_fcgc and closure_margin(T1, T2, A, mu) > 1e-9:
        assert check_fcgc(T1, T2, A, mu * factor).is_fcgc


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"T1": np.full((4, 4), np.nan)}, "T1"),
    ({"T2": np.diag([1.0, 1.0, 1.0 + 1e-5, 1.0])}, "T2"),
    ({"T1": np.zeros((3, 4))}, "T1"),
    ({"palm_radius": 0.0}, "palm_radius"),
    ({"mu": -0.2}, "mu"),
    ({"grasp": "sideways"}, "grasp"),
])
def test_bad_input(kwargs, field):
    args = {"T1": np.eye(4), "T2": make_transform(rpy_to_matrix(math.pi, 0, 0), [0, 0, 3.0]),
            "palm_radius": 0.5, "mu": 1.0, "grasp": "outside-in"}
    args.update(kwargs)
    with pytest.raises(InputError) as e:
        check_fcgc(args.pop("T1"), args.pop("T2"), **args)
    assert e.value.field == field


def test_the_companion_roots_are_numpys_eigenvalues_bit_for_bit():
    """The paper's step 5 finds the conic's nearest points from a quartic's roots, the eigenvalues of its companion
    matrices (``_companion_roots``): computed by numpy's LAPACK call without its wrapper's checks, they are
    ``np.linalg.eigvals``' values bit for bit (10 000 random stacks of two companion matrices, with real and complex
    roots, and ones with repeated roots); a matrix with a NaN (which the planner never builds) goes to the wrapper,
    which raises as before."""
    from planner.geometry.paper3d import _eigvals

    rng = np.random.default_rng(5)
    for k in range(10_000):
        comp = np.zeros((2, 4, 4))
        comp[:, 0, :] = rng.normal(size=(2, 4)) * rng.choice([1e-3, 1.0, 1e3])
        if k % 10 == 0:
            comp[0, 0, :] = [4.0, -6.0, 4.0, -1.0]  # (x - 1)^4: a repeated root
        comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
        assert _eigvals(comp).tobytes() == np.asarray(np.linalg.eigvals(comp), dtype=complex).tobytes()
    comp[0, 0, 0] = np.nan
    with pytest.raises(np.linalg.LinAlgError):
        _eigvals(comp)
