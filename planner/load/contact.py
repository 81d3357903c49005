"""The contact model of a flat disk palm on a box face, as linear constraints.

A palm of contact radius ``a`` lies flat on a face (the plan's posture puts it there, the
whole disk on the face). The contact transmits to the object any wrench that a
non-negative normal pressure over the disk, with Coulomb friction ``mu`` at every point,
can produce. A point contact's wrench ``(f, (p - c) x f)`` is linear in the point ``p``,
so the wrench of a force at an interior point is a convex combination of the wrenches of
the same force at rim points: **the disk transmits exactly the wrenches its rim circle
transmits**. This includes the torsional friction about the normal, up to ``mu N a``.

The model used here is a conservative approximation of that set:

- ``K`` rim points ``p_k = c + a (cos phi_k t1 + sin phi_k t2)`` (the vertices of the
  inscribed ``K``-gon: inside the disk);
- at each point the exact Coulomb cone ``|f_t| <= mu f_n``, a second-order cone (so the
  statics are an SOCP: :mod:`planner.load.statics`);
- the normal loads affine over the palm, ``f_n,k = alpha + beta . (p_k - c) / a >= 0``
  (``alpha, beta1, beta2`` free per palm): the pressure a rigid palm pressed into an
  elastic face (or a compliant pad, or MuJoCo's soft contacts) actually delivers. A free
  normal load per point would let the statics rely on pressure concentrated on a few rim
  points, which no real contact gives; the issue measured the simulation needing 1.3-1.7x
  such a "free" minimum squeeze when the centre of mass is off the grasp axis.

Every force this model admits is one a disk contact can transmit, so a squeeze it finds
sufficient is sufficient for rigid bodies. A compliant contact is not free to choose how the
two palms share the tangential load: it shares it by stiffness (alike for alike palms),
not by capacity as the rigid statics may, so a palm with less normal force can slip first.
The model therefore counts on ``mu / friction_margin`` (default 1.1): in MuJoCo
(:mod:`planner.sim`) every built-in plan holds its load at the squeeze computed so, while
at the rigid minimum (``friction_margin=1``) ``baxter_rotated`` rotated 2.9 degrees and
needed 1.02-1.1x of it. Variables ``x`` of one palm: ``[alpha, beta1, beta2, f_t1,0, f_t2,0, ... f_t2,K-1]``
(with free pressure, the ``K`` normal loads in place of ``alpha, beta``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..validation import as_integer, as_number

__all__ = ["ContactModel", "PalmContacts", "palm_contacts"]


@dataclass(frozen=True)
class ContactModel:
    """How a palm contact is discretised (see the module docstring).

    Attributes:
        rim_points: ``K``, the rim points per palm (>= 3). The inscribed ``K``-gon reaches
            ``cos(pi/K)`` of the disk's tipping moment (98 % at 16); the torsional friction
            ``mu N a`` it reaches in full.
        affine_pressure: Normal loads affine over the palm (True, the default) or free per
            rim point (False: the rigid-body set, less conservative).
        friction_margin: The statics count on ``mu / friction_margin`` (>= 1; 1: the rigid-body
            minimum, which a compliant contact may need up to 10 % more than).
    """

    rim_points: int = 16
    affine_pressure: bool = True
    friction_margin: float = 1.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "rim_points", as_integer(self.rim_points, "rim_points", minimum=3))
        object.__setattr__(self, "friction_margin", as_number(self.friction_margin, "friction_margin",
                                                              within=(1.0, math.inf)))


@dataclass(frozen=True, eq=False)
class PalmContacts:
    """The linear map from one palm's contact variables to its forces and wrench.

    Attributes:
        normal: (3,) palm normal in the world frame (towards the object).
        centre: (3,) palm centre in the world frame [m].
        rotation: (3, 3) the palm's axes in the world.
        normal_rows: (K, n) ``f_n = normal_rows @ x``, the normal load of each rim point [N].
        cone_rows: (K, 3, n) ``(mu f_n, f_t1, f_t2)`` of each rim point, which must lie in the
            second-order cone ``|(f_t1, f_t2)| <= mu f_n``.
        lower: (n,) lower bounds of the variables.
        upper: (n,) upper bounds of the variables.
        local_points: (K, 3) the rim points in the palm's own axes, about its centre [m].
        local_force_rows: (K, 3, n) the force of each rim point on the object, the palm's own axes [N].
        local_wrench_rows: (6, n) the palm's wrench on the object ``(f, m)`` about its centre, its own axes: the
            same for every pose of a palm of this radius, friction and model (the same array), and sparse where
            :attr:`wrench_rows` is dense (the statics' programs take it as their rows).

    ``points``, ``force_rows`` and ``wrench_rows`` are the same in the world frame, computed when first read (the
    statics' programs read none of them).
    """

    normal: np.ndarray
    centre: np.ndarray
    rotation: np.ndarray
    normal_rows: np.ndarray
    cone_rows: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    local_points: np.ndarray
    local_force_rows: np.ndarray
    local_wrench_rows: np.ndarray

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.lower.size

    @functools.cached_property
    def points(self) -> np.ndarray:
        """(K, 3) rim points in the world frame [m]."""
        return self.centre + self.local_points @ self.rotation.T

    @functools.cached_property
    def force_rows(self) -> np.ndarray:
        """(K, 3, n) the force of each rim point on the object, world axes [N]: ``R f`` of each point."""
        return np.matmul(self.rotation, self.local_force_rows)

    @functools.cached_property
    def wrench_rows(self) -> np.ndarray:
        """(6, n) the palm's wrench on the object ``(f, m)`` about its centre, world axes [N, N m]: a force ``R f``
        at the point ``c + R r`` has the moment ``R (r x f)`` about ``c``."""
        R = self.rotation
        return np.vstack([R @ self.local_wrench_rows[:3], R @ self.local_wrench_rows[3:]])

    def squeeze_row(self) -> np.ndarray:
        """(n,) the palm's total normal force ``N = sum_k f_n,k`` [N] as a row."""
        return self.normal_rows.sum(axis=0)


def palm_contacts(T_world_palm: np.ndarray, radius_m: float, mu: float, model: ContactModel) -> PalmContacts:
    """The contact variables of one palm at ``T_world_palm`` (see the module docstring).

    The maps are the palm frame's (:func:`_local`, computed once per radius, friction and model) turned into
    the world: a force ``R f`` at the point ``c + R r`` has the moment ``R (r x f)`` about ``c``.

    Args:
        T_world_palm: 4x4 palm pose (z: the palm normal, towards the object).
        radius_m: Contact radius ``a`` [m].
        mu: Friction coefficient.
        model: The discretisation.
    """
    T = np.asarray(T_world_palm, dtype=float)
    R = T[:3, :3].copy()
    local = _local(float(radius_m), float(mu), model)
    return PalmContacts(normal=R[:, 2].copy(), centre=T[:3, 3].copy(), rotation=R, normal_rows=local.normal_rows,
                        cone_rows=local.cone_rows, lower=local.lower, upper=local.upper,
                        local_points=local.local_points, local_force_rows=local.local_force_rows,
                        local_wrench_rows=local.local_wrench_rows)


@functools.lru_cache(maxsize=32)
def _local(radius_m: float, mu: float, model: ContactModel) -> PalmContacts:
    """:func:`palm_contacts` of a palm at the origin with the world's axes (its arrays are shared by every
    palm of this radius, friction and model: read-only)."""
    K = model.rim_points
    phi = 2.0 * np.pi * np.arange(K) / K
    points = radius_m * np.column_stack([np.cos(phi), np.sin(phi), np.zeros(K)])
    lead = 3 if model.affine_pressure else K  # (alpha, beta1, beta2) or one normal load per point
    n_var = lead + 2 * K
    normal_rows = np.zeros((K, n_var))
    if model.affine_pressure:
        normal_rows[:, 0], normal_rows[:, 1], normal_rows[:, 2] = 1.0, np.cos(phi), np.sin(phi)
        lower = np.full(n_var, -np.inf)
    else:
        normal_rows[:, :K] = np.eye(K)
        lower = np.r_[np.zeros(K), np.full(2 * K, -np.inf)]
    tangent_rows = np.zeros((K, 2, n_var))  # (f.t1, f.t2) of each point
    for k in range(K):
        tangent_rows[k, 0, lead + 2 * k] = tangent_rows[k, 1, lead + 2 * k + 1] = 1.0
    force_rows = np.stack([tangent_rows[:, 0], tangent_rows[:, 1], normal_rows], axis=1)  # (t1, t2, n) = x, y, z
    cone_rows = np.concatenate([(mu / model.friction_margin) * normal_rows[:, None, :], tangent_rows], axis=1)
    moment_rows = np.einsum("kij,kjn->in", _cross_matrices(points), force_rows)
    wrench_rows = np.vstack([force_rows.sum(axis=0), moment_rows])
    out = PalmContacts(normal=np.array([0.0, 0.0, 1.0]), centre=np.zeros(3), rotation=np.eye(3),
                       normal_rows=normal_rows, cone_rows=cone_rows, lower=lower, upper=np.full(n_var, np.inf),
                       local_points=points, local_force_rows=force_rows, local_wrench_rows=wrench_rows)
    for array in (out.normal, out.centre, out.rotation, out.normal_rows, out.cone_rows, out.lower, out.upper,
                  out.local_points, out.local_force_rows, out.local_wrench_rows):
        array.flags.writeable = False
    return out


def _cross_matrices(v: np.ndarray) -> np.ndarray:
    """(K, 3, 3) matrices ``[v_k]x`` with ``[v]x f = v x f``."""
    out = np.zeros((v.shape[0], 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out
