"""The grasp NLP's contact and closure rows, written in the palms' poses, with their exact first and second
derivatives through the kinematic chain (IPOPT's ``jac_g`` and ``hess_lag`` for :class:`planner.nlp.GraspNLP`).

**The rows** (the math of :mod:`planner.nlp`). Palm ``k`` has world axes ``x_k, y_k, n_k`` and centre ``c_k``.
Its contact rows are linear in them: ``F[:, 2] . (c_k - o)``, ``F[:, 0] . n_k``, ``F[:, 1] . n_k``,
``F[:, 2] . n_k``, ``F[:, 0] . (c_k - o)``, ``F[:, 1] . (c_k - o)`` for its face's frame ``(F, o)``.
The closure rows of the cone of palm ``i`` hold the rim polygon of palm ``j`` (radius ``r = a / cos(pi/K)``,
vertex ``v_k = c_j + r (cos phi_k x_j + sin phi_k y_j)``): with ``u = c_j - apex_i = c_j - c_i - (a/mu) n_i``
the vertex's offset from the apex is ``u + r (cos phi x_j + sin phi y_j)``, and since the axes are orthonormal
the rows depend on the poses through six numbers alone::

    A = u . n_i,   B = x_j . n_i,   C = y_j . n_i,   D = u . x_j,   E = u . y_j,   F = u . u
    d.n       = A + r (cos phi B + sin phi C)
    |d_perp|^2 = F + r^2 + 2 r (cos phi D + sin phi E) - (d.n)^2
    row_k     = (mu d.n - sqrt(|d_perp|^2 + eps^2)) / sqrt(1 + mu^2)

These are the rim-point rows of :mod:`planner.nlp` wherever the axes are orthonormal, so on every posture
(``tests/test_grasp_rows.py`` checks them against the rim points themselves, to 1e-12).

**The derivatives.** With ``J_w = dw/dtheta`` for each pose vector ``w`` (the geometric Jacobian:
``J_c`` its linear part, ``J_e`` the columns ``omega x e``, :class:`planner.kinematics.FrameExpressions`):

- a contact row's gradient is ``J_c^T F[:, k]`` or ``J_n^T F[:, k]``;
- an invariant's is ``J_p^T q + J_q^T p`` for ``p . q`` (``J_u = J_cj - J_ci - (a/mu) J_ni``), and a closure
  row's is ``sum_m (d row / d inv_m) grad inv_m``;
- the Lagrangian ``L = sum_r lam_r row_r`` has, per cone, the Hessian in its invariants ``H_inv`` (6 x 6)
  and its slopes ``l_m = dL/d inv_m``; each invariant ``p . q`` has the Hessian
  ``J_p^T J_q + J_q^T J_p + q . hess p + p . hess q``, so::

      hess L = sum_cones [ Jinv^T H_inv Jinv + M + M^T ] + sum_palms hess(g_c . c + sum_e g_e . e)
      M      = J_u^T (l_A J_n + l_D J_x + l_E J_y + l_F J_u) + J_n^T (l_B J_x + l_C J_y)

  where ``g`` collects every row's and invariant's weight on each pose vector (``dL/dw``, the chain rule
  through ``u``), and the last term is the kinematics' second order contracted with those weights
  (:meth:`planner.kinematics.FrameExpressions.weighted_hessian`, no second derivative of the kinematics
  taken by AD).

On dual_ur5's palms the Hessian takes 12k SX instructions against 45k for casadi's Hessian of the rim-point rows,
the Jacobian 8k against 16k (a one-off count; ``tests/test_grasp_rows.py`` asserts under a third and under two thirds,
and the same values to rounding). Per IPOPT iteration of the
planner's solves without the clearance rows (``python -m planner.benchmarks.solver_options --robot dual_ur5``, its
"casadi's row derivatives" row: casadi's AD of the rows written as here): 0.08 against 0.16 ms in the Hessian,
0.05 against 0.06 ms in the Jacobian. The NLP with clearance rows takes the same derivatives of these rows
(:func:`planner.clearance_hessian.pruned_lagrangian_hessian`'s ``grasp``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca

from .kinematics import FrameExpressions

__all__ = ["GraspRows", "rim_radius"]


def rim_radius(a, rim_points: int):
    """The radius of the ``rim_points``-gon the closure rows hold (circumscribing the palm's rim of radius ``a``)."""
    return a / math.cos(math.pi / rim_points)


def _rim_rows(invariants: ca.SX, mu: ca.SX, a: ca.SX, rim_points: int, eps_m: float) -> ca.SX:
    """The ``rim_points`` closure rows of one cone from its six invariants (without the margin variable)."""
    A, B, C, D, E, F = (invariants[m] for m in range(6))
    r = rim_radius(a, rim_points)
    inv_sq = 1.0 / ca.sqrt(1.0 + mu**2)
    rows = []
    for k in range(rim_points):
        phi = 2.0 * math.pi * k / rim_points
        cos_phi, sin_phi = math.cos(phi), math.sin(phi)
        dn = A + r * (cos_phi * B + sin_phi * C)
        perp_sq = F + r**2 + 2.0 * r * (cos_phi * D + sin_phi * E) - dn**2
        rows.append((mu * dn - ca.sqrt(perp_sq + eps_m**2)) * inv_sq)
    return ca.vertcat(*rows)


class GraspRows:
    """The contact and closure rows of both palms as SX expressions of the joint angles and the parameters,
    with their exact Jacobian and Lagrangian Hessian in the joint angles (see the module docstring).

    Args:
        palms: The two palms' :class:`~planner.kinematics.FrameExpressions` (of one ``theta``).
        faces: The two faces' parameters, SX of 12 each: the frame's rotation (column-major, 9) and origin (3).
        mu: The friction coefficient (SX). a: The palm radius [m] (SX).
        rim_points: Vertices ``K`` of the circumscribed rim polygon.
        eps_m: The smoothing of ``|d_perp|`` [m].

    Attributes:
        contact: The 12 contact rows (6 per palm, in the order of the module docstring), SX column.
        closure: The ``2 K`` closure rows: palm 1's rim in palm 0's cone, then palm 0's in palm 1's.
    """

    def __init__(self, palms: Sequence[FrameExpressions], faces: Sequence[ca.SX], mu: ca.SX, a: ca.SX,
                 rim_points: int, eps_m: float) -> None:
        self._palms, self._mu, self._a = tuple(palms), mu, a
        self._nv = palms[0].J_linear.shape[1]
        self._axis_jacobians = [[palm.axis_jacobian(k) for k in range(3)] for palm in palms]
        contact, self._contact_weights, contact_rows = [], [], []
        for k, (palm, face) in enumerate(zip(palms, faces, strict=True)):
            F, o = ca.reshape(face[:9], 3, 3), face[9:12]
            d, n = palm.p - o, palm.R[2]
            J_c, J_n = palm.J_linear, self._axis_jacobians[k][2]
            for column, on_centre in ((2, True), (0, False), (1, False), (2, False), (0, True), (1, True)):
                f = F[:, column]
                contact.append(ca.dot(f, d) if on_centre else ca.dot(f, n))
                contact_rows.append(ca.mtimes(f.T, J_c if on_centre else J_n))
                self._contact_weights.append((k, on_centre, f))
        self.contact = ca.vertcat(*contact)
        self._contact_jacobian = ca.vertcat(*contact_rows)
        # the rows of one cone as a function of its invariants, with their derivatives there
        invariants = ca.SX.sym("inv", 6)
        lam = ca.SX.sym("lam", rim_points)
        rows = _rim_rows(invariants, mu, a, rim_points, eps_m)
        hessian, gradient = ca.hessian(ca.dot(lam, rows), invariants)
        self._rows_of = ca.Function("rim_rows", [invariants, mu, a, lam],
                                    [rows, ca.jacobian(rows, invariants), gradient, hessian])
        self._K = rim_points
        self._cones = []
        closure, closure_rows = [], []
        kappa = a / mu
        zeros = ca.SX.zeros(rim_points)
        for i, j in ((0, 1), (1, 0)):
            Pi, Pj = palms[i], palms[j]
            n, x, y = Pi.R[2], Pj.R[0], Pj.R[1]
            J_n, J_x, J_y = self._axis_jacobians[i][2], self._axis_jacobians[j][0], self._axis_jacobians[j][1]
            u = Pj.p - Pi.p - kappa * n
            J_u = Pj.J_linear - Pi.J_linear - kappa * J_n
            inv = ca.vertcat(ca.dot(u, n), ca.dot(x, n), ca.dot(y, n), ca.dot(u, x), ca.dot(u, y), ca.dot(u, u))
            J_inv = ca.vertcat(ca.mtimes(u.T, J_n) + ca.mtimes(n.T, J_u), ca.mtimes(x.T, J_n) + ca.mtimes(n.T, J_x),
                               ca.mtimes(y.T, J_n) + ca.mtimes(n.T, J_y), ca.mtimes(x.T, J_u) + ca.mtimes(u.T, J_x),
                               ca.mtimes(y.T, J_u) + ca.mtimes(u.T, J_y), 2.0 * ca.mtimes(u.T, J_u))
            value, slope, _, _ = self._rows_of(inv, mu, a, zeros)
            closure.append(value)
            closure_rows.append(ca.mtimes(slope, J_inv))
            self._cones.append((i, j, inv, J_inv, (u, n, x, y), (J_u, J_n, J_x, J_y)))
        self.closure = ca.vertcat(*closure)
        self._closure_jacobian = ca.vertcat(*closure_rows)

    @property
    def size(self) -> int:
        """The number of rows, ``12 + 2 K``."""
        return self.contact.numel() + self.closure.numel()

    def jacobian(self) -> ca.SX:
        """The Jacobian of ``(contact, closure)`` in the joint angles, ``(12 + 2 K) x nv``, its structural
        zeros dropped."""
        return ca.sparsify(ca.vertcat(self._contact_jacobian, self._closure_jacobian))

    def lagrangian_hessian(self, lam: ca.SX) -> ca.SX:
        """The Hessian in the joint angles (``nv x nv``) of ``lam . (contact, closure)``, its structural zeros
        dropped.

        Args:
            lam: The rows' multipliers, SX of ``12 + 2 K``.
        """
        nv = self._nv
        H = ca.SX(nv, nv)
        weights = [[ca.SX.zeros(3), [ca.SX.zeros(3) for _ in range(3)]] for _ in self._palms]  # dL/dc, dL/dR[k]
        for r, (k, on_centre, f) in enumerate(self._contact_weights):
            if on_centre:
                weights[k][0] = weights[k][0] + lam[r] * f
            else:
                weights[k][1][2] = weights[k][1][2] + lam[r] * f
        kappa = self._a / self._mu
        for c, (i, j, inv, J_inv, (u, n, x, y), (J_u, J_n, J_x, J_y)) in enumerate(self._cones):
            first = self.contact.numel() + c * self._K
            _, _, g, H_inv = self._rows_of(inv, self._mu, self._a, lam[first:first + self._K])
            mA, mB, mC, mD, mE, mF = (g[m] for m in range(6))  # the slopes l_A..l_F
            H = H + ca.mtimes([J_inv.T, H_inv, J_inv])
            M = ca.mtimes(J_u.T, mA * J_n + mD * J_x + mE * J_y + mF * J_u) + ca.mtimes(J_n.T, mB * J_x + mC * J_y)
            H = H + M + M.T
            g_u = mA * n + mD * x + mE * y + 2.0 * mF * u
            weights[j][0] = weights[j][0] + g_u
            weights[i][0] = weights[i][0] - g_u
            weights[i][1][2] = weights[i][1][2] + mA * u + mB * x + mC * y - kappa * g_u
            weights[j][1][0] = weights[j][1][0] + mB * n + mD * u
            weights[j][1][1] = weights[j][1][1] + mC * n + mE * u
        for palm, (g_c, g_R) in zip(self._palms, weights, strict=True):
            H = H + palm.weighted_hessian(g_c, g_R)
        return ca.sparsify(H)

    def functions(self, x: ca.SX, params: ca.SX, objective: ca.SX, s: ca.SX,
                  name: str = "grasp") -> tuple[ca.Function, ca.Function]:
        """IPOPT's ``jac_g`` and ``hess_lag`` Functions of the NLP with variables ``x = (theta, s)`` (``theta`` the
        palms' joint angles, first), parameters ``params``, objective ``objective`` and rows ``g = (contact,
        closure - s)``.

        Returns:
            ``(x, p) -> (g, jac_g_x)`` and ``(x, p, lam_f, lam_g) -> triu(hess_x(lam_f f + lam_g . g))``,
            casadi's signatures; the objective's Hessian is casadi's own.
        """
        nv = self._nv
        g = ca.vertcat(self.contact, self.closure - s)
        d_s = ca.vertcat(ca.SX(self.contact.numel(), 1), -ca.DM.ones(self.closure.numel(), 1))
        jac = ca.horzcat(self.jacobian(), ca.sparsify(d_s))
        jac_g = ca.Function(f"{name}_jac_g", [x, params], [g, jac], ["x", "p"], ["g", "jac_g_x"])
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", self.size)
        H = ca.SX(nv + 1, nv + 1)
        H[:nv, :nv] = self.lagrangian_hessian(lam_g)
        H = H + ca.hessian(lam_f * objective, x)[0]
        hess_lag = ca.Function(f"{name}_hess_lag", [x, params, lam_f, lam_g], [ca.triu(ca.sparsify(H))],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return jac_g, hess_lag
