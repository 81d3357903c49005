"""The verdict label: camera-facing text on a coloured bar, drawn by the page itself.

The text is rendered by the browser on a canvas (meshcat's ``_text`` texture: no font or
file is fetched) and shown on a three.js ``Sprite`` (:func:`planner.viz.primitives.sprite`),
so it always faces the camera and is drawn over the scene.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..exceptions import InputError
from ..validation import as_positive
from .paths import LABEL_PATH
from .primitives import check_vis, finite_point, sprite


def fit(text: str, limit: int = 48) -> str:
    """``text`` cut to at most ``limit`` characters (with "..."): what fits on the scene's label."""
    text = text.strip()
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."


def draw_label(vis: Any, text: str, position: object, *, colour: int, detail: str | None = None,
               width_m: float = 0.5, path: str = LABEL_PATH) -> str:
    """Draw a camera-facing label centred at ``position`` [m] (at ``path``, default :data:`LABEL_PATH`).

    ``text`` is the headline, ``detail`` (optional) a smaller second line
    (``<path>/detail``); both are black text drawn by the page on a canvas (meshcat's
    ``_text`` texture; no font or file is fetched), shrunk to fit the width, on a bar of
    ``colour`` (``<path>/background``). :func:`label_extent` gives the region it covers.

    Raises:
        InputError: Empty text, a bad position or width.
    """
    vis = check_vis(vis)
    if not isinstance(text, str) or not text.strip():
        raise InputError("text", f"expected a non-empty string, got {text!r}")
    p = finite_point(position, "position")
    width_m = as_positive(width_m, "width_m", unit="m")

    def lift(dz: float) -> np.ndarray:
        T = np.eye(4)
        T[2, 3] = dz * width_m
        return T

    node = vis[path]
    node.set_object(sprite({"color": 0xFFFFFF}, {"type": "_text", "text": text, "font_size": 40,
                                                "font_face": "sans-serif"}, (width_m, width_m), 3))
    # Canvas text is drawn with its baseline at the canvas centre: the glyphs of a 40 px
    # (24 px) line are centred about 11/256 (7/256) of the width above the sprite's centre.
    rows = 0.2
    if detail:
        line = vis[f"{path}/detail"]
        line.set_object(sprite({"color": 0xFFFFFF}, {"type": "_text", "text": detail, "font_size": 24,
                                                    "font_face": "sans-serif"}, (width_m, width_m), 3))
        line.set_transform(lift(-0.11))
        rows = 0.3
    bar = vis[f"{path}/background"]
    bar.set_object(sprite({"color": int(colour), "opacity": 0.75}, None, (1.02 * width_m, rows * width_m), 2))
    bar.set_transform(lift(11 / 256 - (0.06 if detail else 0.0)))
    T = np.eye(4)
    T[:3, 3] = p
    node.set_transform(T)
    return path


def label_extent(width_m: float = 0.5, detail: bool = False) -> tuple[float, float]:
    """Half-width and half-height [m] (in the screen plane) around a label's position that
    cover its bar and text, for framing the camera (:func:`draw_label`'s layout)."""
    return 0.51 * width_m, (0.2 if detail else 0.15) * width_m
