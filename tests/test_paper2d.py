"""The corrected 2-D algorithm of section 5.1.5 (planner/paper2d.py) and the paper's 2-D claims.

Reference: the exact 2-D test (a segment is in a convex cone exactly when both endpoints
are), itself checked here against separate point-margin calls per endpoint.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from planner import InputError, check_fcgc_2d
from planner.geometry.margin import point_margin
from planner.geometry.paper2d import algorithm_2d_arrays, margin_2d_arrays

A = 1.0


def near_boundary(rng: np.random.Generator, n: int, mu: float) -> tuple[np.ndarray, ...]:
    """x, y, beta inside the box of inequalities 25 (both verdicts frequent)."""
    b, th = A / mu, math.atan(mu)
    y = rng.uniform(2.0 * b, 8.0 * b + 4.0 * A, n)
    x = rng.uniform(-1.0, 1.0, n) * (mu * y - A)
    beta = rng.uniform(-2.0 * th, 2.0 * th, n)
    return x, y, beta


def test_exact_2d_margin_against_point_margins():
    """Independent reference: the four endpoint margins, one call of point_margin each."""
    rng = np.random.default_rng(21)
    mu = 0.8
    for x, y, beta in zip(*near_boundary(rng, 200, mu), strict=True):
        n2 = np.array([math.sin(beta), -math.cos(beta)])
        t2 = np.array([math.cos(beta), math.sin(beta)])
        c2 = np.array([x, y])
        ms = [point_margin(c2 + s * A * t2, [0.0, A / mu], [0.0, 1.0], mu) for s in (-1, 1)]
        ms += [point_margin([s * A, 0.0], c2 + (A / mu) * n2, n2, mu) for s in (-1, 1)]
        assert float(margin_2d_arrays(x, y, beta, A, mu)) == pytest.approx(float(min(ms)), abs=1e-14)


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0, 2.0])
def test_corrected_algorithm_agrees_with_exact_test(mu):
    """>= 100 000 random configurations per mu, away from |margin| < 1e-9: 0 disagreements."""
    rng = np.random.default_rng(22 + int(10 * mu))
    x, y, beta = near_boundary(rng, 120_000, mu)
    m = margin_2d_arrays(x, y, beta, A, mu)
    exact = m > 0
    keep = np.abs(m) > 1e-9
    assert keep.sum() >= 100_000
    assert 0.15 < exact.mean() < 0.85
    got = algorithm_2d_arrays(x, y, beta, A, mu)["is_fcgc"]
    assert np.count_nonzero((got != exact) & keep) == 0


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0, 2.0])
def test_algorithm_as_printed_rejects_most_true_fcgcs(mu):
    """Erratum of eqs 29-30: as printed, 78-87 % of true FCGCs are rejected (measured)."""
    rng = np.random.default_rng(23)
    x, y, beta = near_boundary(rng, 50_000, mu)
    exact = margin_2d_arrays(x, y, beta, A, mu) > 0
    printed = algorithm_2d_arrays(x, y, beta, A, mu, as_printed=True)["is_fcgc"]
    rejected = np.count_nonzero(exact & ~printed) / np.count_nonzero(exact)
    assert rejected > 0.7


def test_eq35_is_not_a_constraint():
    """Erratum: |x| <= y sin|beta| / (1 + cos beta) used as a constraint rejects most FCGCs."""
    rng = np.random.default_rng(24)
    x, y, beta = near_boundary(rng, 50_000, 1.0)
    exact = margin_2d_arrays(x, y, beta, A, 1.0) > 0
    eq35 = np.abs(x) <= y * np.sin(np.abs(beta)) / (1.0 + np.cos(beta))
    assert np.count_nonzero(exact & ~eq35) / np.count_nonzero(exact) > 0.5


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0, 2.0])
def test_inequalities_25_are_necessary(mu):
    """Every true FCGC from a sampler wider than 25 satisfies 25a, 25b (with |x|) and 25c."""
    rng = np.random.default_rng(25)
    b, th = A / mu, math.atan(mu)
    y = rng.uniform(0.0, 10.0 * b + 4.0, 200_000)
    x = rng.uniform(-1.0, 1.0, y.size) * (mu * y + A)
    beta = rng.uniform(-2.5 * th, 2.5 * th, y.size)
    exact = margin_2d_arrays(x, y, beta, A, mu) > 0
    assert exact.sum() > 10_000
    assert np.all(y[exact] >= 2.0 * b)
    assert np.all(np.abs(x[exact]) < mu * y[exact] - A)
    assert np.all(np.abs(beta[exact]) < 2.0 * th)
    assert np.any(~exact & (y >= 2 * b) & (np.abs(x) < mu * y - A) & (np.abs(beta) < 2 * th))


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_eq36_beta_limits_at_x0(mu):
    """beta_max -> theta and -beta_min -> theta as y -> inf at x = 0 (error ~ a/y)."""
    th = math.atan(mu)
    errs = []
    for y in (1e2, 1e4, 1e6):
        r = algorithm_2d_arrays(0.0, y, 0.0, A, mu)
        assert float(r["beta_max"]) == pytest.approx(-float(r["beta_min"]), abs=1e-15)
        errs.append(abs(float(r["beta_max"]) - th))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-5


@pytest.mark.parametrize("mu", [0.5, 1.0, 2.0])
def test_eq38_39_largest_beta_tends_to_two_theta(mu):
    """|beta|max (on the locus x = -y tan(beta/2) of eq 35) grows to 2 theta as y -> inf."""
    th = math.atan(mu)
    b = A / mu
    beta = np.linspace(0.0, 2.0 * th, 400_001)
    found = []
    for y in (1e2 * b, 1e4 * b):
        x = -y * np.tan(beta / 2.0)
        ok = margin_2d_arrays(x, y, beta, A, mu) > 0
        found.append(beta[ok].max())
        # The corrected algorithm finds the same largest |beta| (to the grid).
        alg = algorithm_2d_arrays(x, y, beta, A, mu)["is_fcgc"]
        assert abs(beta[alg].max() - found[-1]) <= 2 * (beta[1] - beta[0])
    assert found[0] < found[1] < 2.0 * th
    assert 2.0 * th - found[1] < 1e-3
    assert math.sin(found[1]) == pytest.approx(2 * mu / (1 + mu * mu), abs=1e-3)


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0, 2.0])
def test_section_514_threshold(mu):
    """|x| = a (1 + cos theta): |beta|max = theta for y >= b (2 + (mu^2 + 2)/sqrt(1 + mu^2)), less below."""
    th = math.atan(mu)
    y_star = (A / mu) * (2.0 + (mu * mu + 2.0) / math.sqrt(1.0 + mu * mu))
    x = -A * (1.0 + math.cos(th))  # x < 0: |beta|max = beta_max (eq 37)
    for f in (1.001, 1.5, 5.0, 50.0):
        y = f * y_star
        assert margin_2d_arrays(x, y, th - 1e-6, A, mu) > 0
        assert margin_2d_arrays(x, y, th + 1e-6, A, mu) <= 0
        assert margin_2d_arrays(-x, y, -th + 1e-6, A, mu) > 0  # x > 0: -beta_min
        assert check_fcgc_2d(x, y, th - 1e-6, A, mu).is_fcgc
        assert not check_fcgc_2d(x, y, th + 1e-6, A, mu).is_fcgc
    beta = np.linspace(th - 0.01, th, 1001)
    for f in (0.99, 0.9, 0.7):
        assert not np.any(margin_2d_arrays(x, f * y_star, beta, A, mu) > 0)


def test_report_fields_and_json():
    r = check_fcgc_2d(0.3, 5.0, 0.1, 1.0, 1.0)
    assert r.is_fcgc and r.failed_step is None and r.margin > 0
    assert r.theta == pytest.approx(math.pi / 4) and r.b == 1.0
    assert r.beta_min <= r.beta <= r.beta_max and abs(r.x) <= r.x_max
    d = json.loads(json.dumps(r.to_dict()))
    assert d["is_fcgc"] is True and d["margin"] == r.margin
    assert check_fcgc_2d(0.0, 1.5, 0.0, 1.0, 1.0).failed_step == 3     # y < 2b
    assert check_fcgc_2d(0.0, 5.0, 0.9, 1.0, 1.0).failed_step == 4     # beta > beta_max
    r5 = check_fcgc_2d(-3.0, 5.0, 0.1, 1.0, 1.0)
    assert r5.failed_step == 5 and r5.margin <= 0


@pytest.mark.parametrize(("args", "field"), [
    ((math.nan, 5.0, 0.0, 1.0, 1.0), "x"),
    ((0.0, math.inf, 0.0, 1.0, 1.0), "y"),
    ((0.0, 5.0, "a", 1.0, 1.0), "beta"),
    ((0.0, 5.0, 0.0, 0.0, 1.0), "half_length"),
    ((0.0, 5.0, 0.0, 1.0, -0.5), "mu"),
])
def test_bad_input(args, field):
    with pytest.raises(InputError) as e:
        check_fcgc_2d(*args)
    assert e.value.field == field
