"""Driving the system Chromium headless through playwright, for the viewer tests.

Never downloads a browser: it runs ``/usr/bin/chromium`` (Debian's package) with a fresh
profile. When Chromium or playwright is missing the tests are skipped, except when the
environment variable ``CI`` is set, where they fail.
"""

from __future__ import annotations

import io
import os
import shutil
import time
from urllib.parse import urlparse

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 800, "height": 600}


def require_browser() -> None:
    """Skip (or fail under CI) when Chromium or playwright is missing."""
    problems = []
    if not (os.path.exists(CHROMIUM) and os.access(CHROMIUM, os.X_OK)) and shutil.which("chromium") is None:
        problems.append(f"{CHROMIUM} not found (Debian package 'chromium')")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        problems.append("the 'playwright' Python package is not installed")
    if problems:
        reason = "; ".join(problems)
        if os.environ.get("CI"):
            pytest.fail(f"browser tests cannot run under CI: {reason}")
        pytest.skip(f"browser tests skipped: {reason}")


# Reads, for each path under the scene root, the node's world matrix (column-major, in
# three.js's y-up world), the type of its "<object>" and that object's geometry parameters
# and material colour. Returns null for paths not in the tree (without creating them, which
# scene_tree.find would do).
SCENE_JS = """(paths) => {
  const v = window.viewer;
  if (!v || !v.scene_tree) return null;
  v.scene.updateMatrixWorld(true);
  const out = {__scene__: Array.from(v.scene.matrixWorld.elements)};
  const count_meshes = (obj) => { let c = 0; obj.traverse(x => { if (x.isMesh) c++; }); return c; };
  for (const p of paths) {
    let n = v.scene_tree;
    for (const k of p.split('/')) { n = n && n.children[k]; }
    if (!n) { out[p] = null; continue; }
    const o = n.children['<object>'];
    const obj = o ? o.object : null;
    out[p] = {world: Array.from(n.object.matrixWorld.elements),
              type: obj ? obj.type : null,
              geometry: obj && obj.geometry && obj.geometry.parameters ? obj.geometry.parameters : null,
              colour: obj && obj.material && obj.material.color ? obj.material.color.getHex() : null,
              meshes: obj ? count_meshes(obj) : 0};
  }
  return out;
}"""


def read_scene(page, paths, *, timeout_s: float = 20.0, ready=None, objects: bool = True) -> dict:
    """Poll the page until every path has an object (only the node, with ``objects=False``;
    and ``ready(result)`` holds), then return ``{path: {"T": 4x4 pose in the z-up world,
    "type", "geometry", "colour"}}``."""
    deadline = time.monotonic() + timeout_s
    while True:
        raw = page.evaluate(SCENE_JS, list(paths))
        ok = raw is not None and all(raw.get(p) and (raw[p]["type"] or not objects) for p in paths)
        if ok:
            S = np.array(raw["__scene__"]).reshape(4, 4).T  # the scene's z-up -> y-up rotation
            out = {}
            for p in paths:
                W = np.array(raw[p]["world"]).reshape(4, 4).T
                out[p] = {**raw[p], "T": np.linalg.inv(S) @ W}
            if ready is None or ready(out):
                return out
        if time.monotonic() > deadline:
            missing = [p for p in paths if not (raw and raw.get(p) and raw[p]["type"])]
            raise AssertionError(f"scene not complete after {timeout_s} s; missing objects: {missing}")
        time.sleep(0.2)


class RequestLog:
    """Every request and websocket a page makes."""

    def __init__(self, page) -> None:
        self.urls: list[str] = []
        page.on("request", lambda r: self.urls.append(r.url))
        page.on("websocket", lambda ws: self.urls.append(ws.url))

    def outside(self, allowed_hosts=("127.0.0.1",), allowed_schemes=("file", "data", "blob")) -> list[str]:
        bad = []
        for url in self.urls:
            u = urlparse(url)
            if u.scheme in allowed_schemes:
                continue
            if u.scheme in ("http", "https", "ws", "wss") and u.hostname in allowed_hosts:
                continue
            bad.append(url)
        return bad


def changed_pixels(png_a: bytes, png_b: bytes, threshold: int = 24) -> int:
    """Pixels whose colour differs by more than ``threshold`` (any channel) between two PNGs."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png_a)).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(io.BytesIO(png_b)).convert("RGB"), dtype=int)
    assert a.shape == b.shape
    return int(np.count_nonzero(np.abs(a - b).max(axis=2) > threshold))


def set_visible(page, path: str, visible: bool) -> None:
    """Show or hide a scene node (and its subtree) and wait for a redraw."""
    page.evaluate("""([p, vis]) => { let n = window.viewer.scene_tree;
        for (const k of p.split('/')) n = n.children[k];
        n.object.visible = vis; window.viewer.set_dirty(); }""", [path, visible])
    page.wait_for_timeout(300)
