"""Random palm configurations for the FCGC tests (fixed seeds are chosen by the callers).

The samplers draw configurations near the FCGC boundary, so that both verdicts are
frequent (typically 20-30 % FCGCs), then move both palms by a common random rigid motion.
"""

from __future__ import annotations

import numpy as np


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly random rotation matrices, shape (n, 3, 3) (unit quaternions)."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def random_poses(rng: np.random.Generator, n: int, spread: float = 1.0) -> np.ndarray:
    """``n`` random rigid transforms (n, 4, 4), translations ~ N(0, spread^2) [m]."""
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = random_rotations(rng, n)
    T[:, :3, 3] = rng.normal(scale=spread, size=(n, 3))
    return T


def paper_pose(r: np.ndarray, Z: np.ndarray, alpha: np.ndarray, beta: np.ndarray, psi: np.ndarray,
               spin: np.ndarray) -> np.ndarray:
    """Pose of palm 2 in palm 1's frame from the paper's parameters (eqs 40-44), (n, 4, 4).

    ``spin`` turns palm 2 about its own normal (irrelevant for a disk).
    """
    n = r.shape[0]
    z0 = np.stack([-np.sin(beta) * np.cos(alpha), np.sin(alpha), -np.cos(beta) * np.cos(alpha)], 1)
    c0 = np.stack([r, np.zeros(n), Z], 1)
    cp, sp = np.cos(psi), np.sin(psi)
    Rpsi = np.zeros((n, 3, 3))
    Rpsi[:, 0, 0], Rpsi[:, 0, 1], Rpsi[:, 1, 0], Rpsi[:, 1, 1], Rpsi[:, 2, 2] = cp, -sp, sp, cp, 1.0
    z2 = np.einsum("bij,bj->bi", Rpsi, z0)
    c2 = np.einsum("bij,bj->bi", Rpsi, c0)
    helper = np.where(np.abs(z2[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    x2 = helper - np.sum(helper * z2, 1, keepdims=True) * z2
    x2 /= np.linalg.norm(x2, axis=1, keepdims=True)
    y2 = np.cross(z2, x2)
    cs, ss = np.cos(spin)[:, None], np.sin(spin)[:, None]
    x2, y2 = cs * x2 + ss * y2, -ss * x2 + cs * y2
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x2, y2, z2, c2
    return T


def near_fcgc_pairs(rng: np.random.Generator, n: int, a: float, mu: float, *, wide: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(T1, T2)`` stacks of ``n`` palm pairs, many of them near the FCGC boundary.

    ``wide=True`` also draws configurations that violate inequalities 45 (for the tests
    that they are necessary).
    """
    b, th = a / mu, np.arctan(mu)
    if wide:
        Z = rng.uniform(0.0, 10.0 * b + 4.0 * a, n)
        r = rng.uniform(0.0, 1.0, n) * (mu * Z + a)
        alpha = rng.uniform(-2.5 * th, 2.5 * th, n)
        beta = rng.uniform(-2.5 * th, 2.5 * th, n)
    else:
        Z = rng.uniform(2.0 * b, 8.0 * b + 4.0 * a, n)
        r = rng.uniform(0.0, 1.0, n) * np.maximum(mu * Z - a, 0.0)
        alpha = rng.uniform(-th, th, n)
        beta = np.arctan2(r, Z) * rng.choice([-1.0, 1.0], n) + rng.uniform(-th, th, n)
    T2_in_1 = paper_pose(r, Z, alpha, beta, rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n))
    G = random_poses(rng, n)
    return G, G @ T2_in_1
