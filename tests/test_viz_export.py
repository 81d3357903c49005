"""Tests of planner.viz.export: saved pages and screenshots (the pages in Chromium: test_viewer_browser.py)."""

from __future__ import annotations

import pytest

from planner import viz
from planner.exceptions import InputError
from planner.viz import ViewerError


def test_save_html_errors(rec, tmp_path):
    vis, _ = rec
    with pytest.raises(InputError, match="path"):
        viz.save_html(vis, tmp_path / "missing" / "x.html")
    with pytest.raises(InputError, match="path"):
        viz.write_html(lambda v: None, tmp_path / "missing" / "x.html")


def test_screenshot_html_errors(tmp_path):
    with pytest.raises(InputError, match="html_path"):
        viz.screenshot_html(tmp_path / "none.html", tmp_path / "x.png")
    (tmp_path / "a.html").write_text("<html></html>")
    with pytest.raises(InputError, match="png_path"):
        viz.screenshot_html(tmp_path / "a.html", tmp_path / "missing" / "x.png")
    with pytest.raises(ViewerError, match="Chromium not found"):
        viz.screenshot_html(tmp_path / "a.html", tmp_path / "x.png", chromium=str(tmp_path / "no-chromium"))
