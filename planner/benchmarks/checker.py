"""Benchmark: the FCGC checker per call, against brute-force baselines in the same process.

Run ``python -m planner.benchmarks.checker`` (``--configs``/``--repeat`` to change the
sampling). On ``--configs`` random palm pairs near the FCGC boundary (fixed seed) it
prints the median time per call [us] of:

- :func:`planner.closure_margin` (validated, exact to 1e-9 a);
- :func:`planner.check_fcgc` (the corrected paper algorithm plus the exact margin);
- :func:`planner.required_friction` (bracket + bisection to relative 1e-9);
- :func:`planner.geometry.margin.closure_margin_batch` per configuration (vectorized, no validation);
- baseline 1: dense rim sampling at 100 000 points per rim with numpy (what "exact by
  sampling" would cost; still only accurate to ~5e-10 a);
- baseline 2: a naive Python loop over 1 000 rim points per rim (accurate to ~5e-6 a);

with the ratios of each baseline to ``closure_margin``, and the largest difference
between the exact and the 100 000-point margins (must be <= 1e-9 a).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from planner import check_fcgc, closure_margin, required_friction
from planner.geometry.margin import closure_margin_batch, point_margin

A = 0.1    # palm radius [m]
MU = 0.8   # friction coefficient


def _pairs(n: int, seed: int = 7) -> list[tuple[np.ndarray, np.ndarray]]:
    """Palm pairs facing each other near the FCGC boundary, in random world poses."""
    rng = np.random.default_rng(seed)
    out = []
    b, th = A / MU, math.atan(MU)
    for _ in range(n):
        Z = rng.uniform(2 * b, 8 * b)
        r = rng.uniform(0, MU * Z - A)
        psi, tilt_a, tilt_b = rng.uniform(-math.pi, math.pi), rng.uniform(-th, th), rng.uniform(-th, th)
        R2 = _rot([1, 0, 0], math.pi + tilt_a) @ _rot([0, 1, 0], tilt_b)
        T2 = np.eye(4)
        T2[:3, :3] = R2
        T2[:3, 3] = [r * math.cos(psi), r * math.sin(psi), Z]
        G = np.eye(4)
        G[:3, :3] = _rot(rng.normal(size=3), rng.uniform(0, math.pi))
        G[:3, 3] = rng.normal(size=3)
        out.append((G, G @ T2))
    return out


def _rot(axis: object, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _dense_margin(T1: np.ndarray, T2: np.ndarray, samples: int) -> float:
    t = np.arange(samples) * (2 * math.pi / samples)
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    out = math.inf
    for P, Q in ((T1, T2), (T2, T1)):
        n = P[:3, 2]
        rim = Q[:3, 3] + A * (c * Q[:3, 0] + s * Q[:3, 1])
        out = min(out, float(point_margin(rim, P[:3, 3] + (A / MU) * n, n, MU).min()))
    return out


def _loop_margin(T1: np.ndarray, T2: np.ndarray, samples: int = 1000) -> float:
    out = math.inf
    k1 = math.sqrt(1 + MU * MU)
    for P, Q in ((T1, T2), (T2, T1)):
        n = P[:3, 2].tolist()
        apex = (P[:3, 3] + (A / MU) * P[:3, 2]).tolist()
        c0, u, v = Q[:3, 3].tolist(), Q[:3, 0].tolist(), Q[:3, 1].tolist()
        for k in range(samples):
            t = 2 * math.pi * k / samples
            d = [c0[i] + A * (math.cos(t) * u[i] + math.sin(t) * v[i]) - apex[i] for i in range(3)]
            dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2]
            perp = math.sqrt(max(0.0, d[0] ** 2 + d[1] ** 2 + d[2] ** 2 - dn * dn))
            out = min(out, (MU * dn - perp) / k1)
    return out


def _median_us(fn, pairs, repeat: int) -> float:
    per_call = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for T1, T2 in pairs:
            fn(T1, T2)
        per_call.append((time.perf_counter() - t0) / len(pairs) * 1e6)
    return statistics.median(per_call)


def main(argv: list[str] | None = None) -> None:
    """Print the medians and ratios."""
    parser = argparse.ArgumentParser(description="Benchmark of the FCGC checker")
    parser.add_argument("--configs", type=int, default=200, help="random palm pairs (default 200)")
    parser.add_argument("--repeat", type=int, default=5, help="timing repeats; the median is shown")
    args = parser.parse_args(argv)
    pairs = _pairs(args.configs)
    few = pairs[: max(10, args.configs // 10)]
    T1s = np.stack([p[0] for p in pairs])
    T2s = np.stack([p[1] for p in pairs])

    t_margin = _median_us(lambda P, Q: closure_margin(P, Q, A, MU), pairs, args.repeat)
    t_check = _median_us(lambda P, Q: check_fcgc(P, Q, A, MU), pairs, args.repeat)
    t_mustar = _median_us(lambda P, Q: required_friction(P, Q, A), few, max(1, args.repeat // 2))
    batch = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        closure_margin_batch(T1s, T2s, A, MU)
        batch.append((time.perf_counter() - t0) / len(pairs) * 1e6)
    t_batch = statistics.median(batch)
    t_dense = _median_us(lambda P, Q: _dense_margin(P, Q, 100_000), few, max(1, args.repeat // 2))
    t_loop = _median_us(_loop_margin, few, max(1, args.repeat // 2))
    worst = max(abs(closure_margin(P, Q, A, MU) - _dense_margin(P, Q, 100_000)) for P, Q in few) / A
    fcgc = sum(closure_margin(P, Q, A, MU) > 0 for P, Q in pairs)

    print(f"FCGC checker benchmark: {len(pairs)} palm pairs near the boundary ({fcgc} FCGCs), "
          f"a = {A} m, mu = {MU}; medians of {args.repeat} repeats [us per call]")
    print(f"  closure_margin                     {t_margin:10.1f}")
    print(f"  check_fcgc (algorithm + margin)    {t_check:10.1f}")
    print(f"  required_friction                  {t_mustar:10.1f}")
    print(f"  closure_margin_batch, per config   {t_batch:10.1f}")
    print(f"  baseline: numpy, 100k rim points   {t_dense:10.1f}   ({t_dense / t_margin:.0f}x closure_margin)")
    print(f"  baseline: Python loop, 1k points   {t_loop:10.1f}   ({t_loop / t_margin:.0f}x closure_margin)")
    print(f"  max |exact - 100k-point margin| / a = {worst:.2e}")


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
