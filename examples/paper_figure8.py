"""Regenerate Figure 8 of Caraza & Yun (1991): the x-beta boundaries of the 2-D FCGC region.

For each height y of palm 2 above palm 1, the closed curve bounds the (x, beta) pairs that
the corrected 2-D algorithm of section 5.1.5 accepts (a = 1, mu = 1, as in the paper);
the narrower curves belong to the smaller y. The curve is the zero level of the smallest
slack of the algorithm's inequalities (25b-c, 28-29 corrected, 33). The dashed line marks
|beta| = theta, reached for |x| = a (1 + cos theta) once y >= b (2 + (mu^2 + 2)/sqrt(1 + mu^2))
(section 5.1.4).

Run:  python examples/paper_figure8.py [--out paper_figure8.png]   (needs matplotlib: pip install 'palmgrasp[plots]')
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

A = 1.0    # palm half-length [length]
MU = 1.0   # friction coefficient
HEIGHTS = (2.25, 2.5, 3.0, 4.0, 5.0, 7.0, 10.0)  # y values [length], y >= 2b = 2


def slack(x: np.ndarray, y: float, beta: np.ndarray) -> np.ndarray:
    """Smallest slack of the corrected algorithm's inequalities (> 0 exactly where it accepts)."""
    from planner.geometry.paper2d import algorithm_2d_arrays

    r = algorithm_2d_arrays(x, y, beta, A, MU)
    theta = math.atan(MU)
    return np.minimum.reduce([
        beta - r["beta_min"], r["beta_max"] - beta,         # step 4 (eqs 28, 29)
        r["x_max"] - np.abs(x),                             # step 5 (eq 33)
        MU * y - A - np.abs(x), 2.0 * theta - np.abs(beta),  # step 3 (25b, 25c)
    ])


def main(argv: Sequence[str] | None = None) -> str:
    """Draw the figure; returns the path of the PNG written."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper_figure8.png", help="PNG to write (default: %(default)s)")
    args = parser.parse_args(argv)

    from planner.extras import require

    require("matplotlib", "examples/paper_figure8.py").use("Agg")
    import matplotlib.pyplot as plt

    theta = math.atan(MU)
    x_lim = MU * max(HEIGHTS) - A
    x = np.linspace(-x_lim, x_lim, 901)
    beta = np.linspace(-2.0 * theta, 2.0 * theta, 901)
    X, B = np.meshgrid(x, beta)
    fig, ax = plt.subplots(figsize=(7.5, 5.0), dpi=120)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(HEIGHTS)))
    for y, colour in zip(HEIGHTS, colours, strict=True):
        S = slack(X, y, B)
        ax.contour(X, B, S, levels=[0.0], colors=[colour], linewidths=1.6)
        ax.plot([], [], color=colour, label=f"y = {y:g}")
    ax.axhline(theta, color="0.5", ls="--", lw=0.8)
    ax.axhline(-theta, color="0.5", ls="--", lw=0.8)
    ax.text(x_lim * 0.98, theta + 0.03, r"$|\beta| = \theta$", ha="right", color="0.4")
    ax.set_xlabel("x  (palm 2 centre along palm 1)")
    ax.set_ylabel(r"$\beta$ [rad]")
    ax.set_title(r"Figure 8: FCGC boundaries in $(x, \beta)$ for several $y$ ($a = 1$, $\mu = 1$)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(args.out)
    plt.close(fig)
    print(f"wrote {args.out}")
    return args.out


if __name__ == "__main__":
    from planner.extras import MissingExtraError

    try:
        main()
    except MissingExtraError as e:  # one line and status 2, like the palmgrasp commands
        print(f"paper_figure8.py: error: {e}", file=sys.stderr)
        sys.exit(2)
