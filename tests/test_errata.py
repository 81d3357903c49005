"""ERRATA.md's numbers are what the code measures: each row of its table recomputed from the same seeds.

The samplers and seeds are those of tests/test_paper2d.py and tests/test_paper3d.py (which
assert the qualitative facts: most true FCGCs rejected as printed, 0 disagreements once
corrected); this file pins the figures the errata document prints.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from fcgc_sampling import near_fcgc_pairs
from test_paper2d import near_boundary

from planner.geometry.margin import closure_margin_batch
from planner.geometry.paper2d import algorithm_2d_arrays, margin_2d_arrays
from planner.geometry.paper3d import algorithm_arrays

ERRATA = Path(__file__).resolve().parents[1] / "ERRATA.md"
MUS = (0.3, 0.5, 1.0, 2.0)


def table() -> dict[str, dict[float, str]]:
    """``{key: {mu: cell}}`` of the table in ERRATA.md (cells as printed, "-" where not measured)."""
    rows = {}
    for line in ERRATA.read_text().splitlines():
        m = re.match(r"\| `(\w+)` \|[^|]*\|(.*)\|[^|]*\|$", line)
        if m:
            cells = [c.strip() for c in m.group(2).split("|")]
            rows[m.group(1)] = dict(zip(MUS, cells, strict=True))
    return rows


TABLE = table()


def percent(x: float) -> str:
    return f"{100 * x:.1f} %"


def test_the_table_is_there():
    assert set(TABLE) == {"printed_2d_rejects", "eq35_rejects", "printed_3d_rejects", "printed_3d_false",
                          "printed_3d_worst"}


@pytest.mark.parametrize("mu", MUS)
def test_2d_rows(mu):
    rng = np.random.default_rng(23)
    x, y, beta = near_boundary(rng, 50_000, mu)
    exact = margin_2d_arrays(x, y, beta, 1.0, mu) > 0
    printed = algorithm_2d_arrays(x, y, beta, 1.0, mu, as_printed=True)["is_fcgc"]
    assert percent(np.count_nonzero(exact & ~printed) / np.count_nonzero(exact)) == TABLE["printed_2d_rejects"][mu]
    rng = np.random.default_rng(24)
    x, y, beta = near_boundary(rng, 50_000, mu)
    exact = margin_2d_arrays(x, y, beta, 1.0, mu) > 0
    eq35 = np.abs(x) <= y * np.sin(np.abs(beta)) / (1.0 + np.cos(beta))
    assert percent(np.count_nonzero(exact & ~eq35) / np.count_nonzero(exact)) == TABLE["eq35_rejects"][mu]


@pytest.mark.parametrize("mu", MUS)
def test_3d_rows(mu):
    if mu == 0.3:
        assert {TABLE[k][mu] for k in ("printed_3d_rejects", "printed_3d_false", "printed_3d_worst")} == {"-"}
        return
    a = 0.3
    rng = np.random.default_rng(32)
    T1, T2 = near_fcgc_pairs(rng, 12_000, a, mu)
    m = closure_margin_batch(T1, T2, a, mu)
    exact, keep = m > 0, np.abs(m) > 1e-9
    printed = algorithm_arrays(T1, T2, a, mu, as_printed=True)["is_fcgc"]
    assert percent(np.count_nonzero(exact & ~printed) / np.count_nonzero(exact)) == TABLE["printed_3d_rejects"][mu]
    assert str(np.count_nonzero(~exact & printed & keep)) == TABLE["printed_3d_false"][mu]
    assert f"{float(m[exact & ~printed].max()) / a:.2f}" == TABLE["printed_3d_worst"][mu]


def test_rim_sampling_bounds():
    text = ERRATA.read_text()
    k = 16
    assert f"at most `a (1 - cos(pi / K))` ({1 - math.cos(math.pi / k):.4f} a for" in text
    assert f"by at most `a (1 / cos(pi / K) - 1)` ({1 / math.cos(math.pi / k) - 1:.4f} a for K = 16)" in text
