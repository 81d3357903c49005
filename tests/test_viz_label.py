"""Tests of planner.viz.label: the short reason and the label's errors (the label as drawn
in a scene is checked in test_viz_grasp.py)."""

from __future__ import annotations

import pytest

from planner import viz
from planner.exceptions import InputError


def test_short_reason():
    assert viz.short_reason("no candidate passed verification: left on +y: IPOPT ...") == \
        "no candidate passed verification"
    assert viz.short_reason("a; b") == "a"
    long = viz.short_reason("x" * 100, limit=20)
    assert long == "x" * 17 + "..." and len(long) == 20


def test_draw_label_errors(rec):
    vis, _ = rec
    with pytest.raises(InputError, match="text"):
        viz.draw_label(vis, "  ", [0, 0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="position"):
        viz.draw_label(vis, "x", [0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="width_m"):
        viz.draw_label(vis, "x", [0, 0, 0], colour=viz.RED, width_m=0)
