"""Scenes as files: a self-contained HTML page, and a PNG of a page through headless Chromium.

A saved page (:func:`save_html`, :func:`write_html`) embeds the viewer's JavaScript and
every drawing command: it opens from disk with no server and no network. A screenshot
(:func:`screenshot_html`) drives the system Chromium (Debian's package, never downloaded)
through playwright. The pages of a plan or a checked palm pair, as the CLI's ``--html``
writes them, are :func:`planner.viz.scene.save_plan_html` and
:func:`planner.viz.scene.save_check_html`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..exceptions import InputError
from ..validation import clip, describe
from .page import PAGE_SCRIPT
from .primitives import check_vis
from .server import ViewerError, ViewerServer


def check_output_file(path: object, field: str = "path") -> Path:
    """Check that a page can be written to ``path`` before anything is computed (``--html FILE``).

    The folder must exist and be writable, and ``path`` must not be a folder (an existing
    file is overwritten). What only the write itself can tell (a full disk, ``/dev/full``)
    is an :class:`InputError` from :func:`save_html`.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        InputError: ``path`` is not a path, its folder is missing or not writable, or it is
            a folder or an existing file that cannot be written.
    """
    if not isinstance(path, str | os.PathLike) or not os.fspath(path):
        raise InputError(field, f"expected a file path, got {describe(path)}")
    path = Path(path)
    name = clip(str(path))
    if "\0" in str(path):
        raise InputError(field, f"cannot write {name}: a file name cannot hold a NUL character")
    try:
        if path.is_dir():
            raise InputError(field, f"{name} is a folder; give a file name, e.g. {clip(str(path / 'scene.html'))}")
        if not path.parent.is_dir():
            raise InputError(field, f"folder {clip(str(path.parent))!r} does not exist")
        target, mode = (path, os.W_OK) if path.exists() else (path.parent, os.W_OK | os.X_OK)
        writable = os.access(target, mode)
    except (OSError, ValueError) as e:  # a name too long, a NUL byte
        if isinstance(e, InputError):
            raise
        raise InputError(field, f"cannot write {name}: {getattr(e, 'strerror', None) or e}") from e
    if not writable:
        raise InputError(field, f"cannot write {name}: permission denied")
    return path


def save_html(vis: Any, path: str | Path) -> int:
    """Write the visualizer's scene as a self-contained HTML page (meshcat's ``static_html``).

    The page embeds the viewer's JavaScript and every drawing command; it opens from disk
    with no server and no network. :data:`planner.viz.page.PAGE_SCRIPT` is appended
    (it aims the camera at the scene's target and keeps the legend).

    Returns:
        The page size [bytes].

    Raises:
        InputError: ``path`` cannot be written (:func:`check_output_file`), or writing
            it failed (a full disk, an I/O error).
    """
    vis = check_vis(vis)
    path = check_output_file(path)
    html = vis.static_html()
    html = html.replace("</body>", PAGE_SCRIPT + "</body>", 1) if "</body>" in html else html + PAGE_SCRIPT
    data = html.encode("utf-8")
    try:
        path.write_bytes(data)
    except OSError as e:
        raise InputError("path", f"cannot write {clip(str(path))}: {e.strerror or e}") from e
    return len(data)


def write_html(draw: Callable[[Any], object], path: str | Path) -> int:
    """Start a temporary server, ``draw(visualizer)``, save the page to ``path``, stop it.

    For ``--html FILE``: e.g. ``write_html(lambda vis: show_plan(plan, vis), "plan.html")``.

    Raises:
        InputError: ``path`` cannot be written (see :func:`save_html`).

    Returns:
        The page size [bytes].
    """
    path = check_output_file(path)
    with ViewerServer() as server:
        draw(server.visualizer)
        return save_html(server.visualizer, path)


CHROMIUM = "/usr/bin/chromium"
"""The browser :func:`screenshot_html` drives (Debian's package; never downloaded)."""

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync")

_COUNT_OBJECTS_JS = """() => { const v = window.viewer; if (!v || !v.scene_tree) return -1;
  let n = v.scene_tree.children.meshcat; n = n && n.children.palmgrasp; if (!n) return 0;
  let count = 0; const walk = (node) => { for (const [k, c] of Object.entries(node.children)) {
    if (k === '<object>') count++; else walk(c); } }; walk(n); return count; }"""


def screenshot_html(html_path: str | Path, png_path: str | Path, *, width: int = 1200, height: int = 800,
                    timeout_s: float = 180.0, settle_s: float = 2.0, chromium: str = CHROMIUM) -> int:
    """Render a saved page in headless Chromium and write a PNG screenshot.

    Waits until the number of loaded objects under ``palmgrasp`` has been stable for
    ``settle_s`` (Collada meshes are parsed by the page: Baxter's take 15-35 s), then
    captures the viewport. Uses a fresh, temporary browser profile.

    Returns:
        The number of objects loaded.

    Raises:
        InputError: If ``html_path`` does not exist or the folder of ``png_path`` does not.
        ViewerError: If playwright or Chromium is missing, or the page loads nothing
            within ``timeout_s``.
    """
    import tempfile
    import time

    html_path, png_path = Path(html_path), Path(png_path)
    if not html_path.is_file():
        raise InputError("html_path", f"no such file: {str(html_path)!r}")
    if not png_path.parent.is_dir():
        raise InputError("png_path", f"folder {str(png_path.parent)!r} does not exist")
    if not Path(chromium).exists():
        raise ViewerError(f"Chromium not found at {chromium!r} (Debian: apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as e:
        raise ViewerError("screenshots need the 'playwright' package (pip install 'palmgrasp[test]'); "
                          "it drives the system Chromium, no browser download") from e
    with tempfile.TemporaryDirectory(prefix="palmgrasp-chromium-") as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(profile, executable_path=chromium, headless=True,
                                                        args=list(CHROMIUM_FLAGS),
                                                        viewport={"width": width, "height": height})
        try:
            page = context.new_page()
            page.goto(html_path.resolve().as_uri())
            deadline = time.monotonic() + timeout_s
            last, since = -1, time.monotonic()
            while True:
                count = page.evaluate(_COUNT_OBJECTS_JS)
                now = time.monotonic()
                if count != last:
                    last, since = count, now
                elif count > 0 and now - since >= settle_s:
                    break
                if now > deadline:
                    if count > 0:
                        break
                    raise ViewerError(f"the page loaded no palmgrasp objects within {timeout_s:g} s")
                time.sleep(0.25)
            page.wait_for_timeout(500)
            page.screenshot(path=str(png_path))
        finally:
            context.close()
    return last
