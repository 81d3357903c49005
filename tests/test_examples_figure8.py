"""examples/paper_figure8.py runs and writes a PNG; its curves bound the algorithm's region."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_figure8.py"


def load_example():
    spec = importlib.util.spec_from_file_location("paper_figure8", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_writes_a_png(tmp_path, capsys):
    out = tmp_path / "fig8.png"
    assert load_example().main(["--out", str(out)]) == str(out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert f"wrote {out}" in capsys.readouterr().out


def test_slack_sign_is_the_algorithm_verdict():
    """The plotted zero level is the boundary of what the corrected algorithm accepts."""
    from planner.geometry.paper2d import algorithm_2d_arrays

    ex = load_example()
    rng = np.random.default_rng(81)
    for y in ex.HEIGHTS:
        x = rng.uniform(-(y - 1), y - 1, 20_000)
        beta = rng.uniform(-math.pi / 2, math.pi / 2, x.size)
        s = ex.slack(x, y, beta)
        ok = algorithm_2d_arrays(x, y, beta, ex.A, ex.MU)["is_fcgc"]
        away = np.abs(s) > 1e-12
        assert np.array_equal((s >= 0)[away], ok[away])
        assert ok.any() and (~ok).any()
