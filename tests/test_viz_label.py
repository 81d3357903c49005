"""Tests of planner.viz.label: fitting text to the label and the label's errors (the label as drawn
in a scene is checked in test_viz_grasp.py)."""

from __future__ import annotations

import pytest

from planner import viz
from planner.exceptions import InputError


def test_fit_cuts_without_reading_the_text():
    assert viz.fit("no candidate passed verification: left on +y") == "no candidate passed verification: left on +y"
    assert viz.fit("  a; b ") == "a; b"
    long = viz.fit("x" * 100, limit=20)
    assert long == "x" * 17 + "..." and len(long) == 20


def test_draw_label_errors(rec):
    vis, _ = rec
    with pytest.raises(InputError, match="text"):
        viz.draw_label(vis, "  ", [0, 0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="position"):
        viz.draw_label(vis, "x", [0, 0], colour=viz.RED)
    with pytest.raises(InputError, match="width_m"):
        viz.draw_label(vis, "x", [0, 0, 0], colour=viz.RED, width_m=0)
