"""The Hessian of the grasp NLP's Lagrangian, its clearance rows evaluated near their minimum only.

A clearance row is the smooth minimum of its terms ``d_i`` (:func:`planner.clearance.softmin`)::

    s = -log(sum_i exp(-k d_i)) / k,      w_i = exp(-k d_i) / sum_j exp(-k d_j)
    grad s = sum_i w_i grad d_i = gbar
    hess s = sum_i w_i hess d_i - k (sum_i w_i grad d_i grad d_i^T - gbar gbar^T)

A term ``delta`` above the row's minimum has ``w_i <= exp(-k delta)``: at the default
``k = 1000 / m`` a sphere pair 4 cm farther apart than the closest one weighs less than
``exp(-40) = 4e-18``, and its share of the Hessian is below rounding. The terms are grouped by
the joints they depend on (a sphere pair between two links: the joints of both chains), each
group's share ``(sum w_i hess d_i, sum w_i grad d_i, sum w_i grad d_i grad d_i^T)`` is its own
SX function, and a casadi switch evaluates a group only when its closest term lies within
:data:`PRUNE_GAP` ``/ k`` of the row's minimum (the weights of every term still count in
``w``). On ``dual_ur5`` the full Hessian is about 785k SX instructions, nearly all of them in
the 1681 sphere-pair terms of ``clear_arms``, ``clear_self`` and ``clear_body``. How many groups a
posture leaves to evaluate: :meth:`RowCurvature.evaluated_groups`
(:meth:`planner.nlp.GraspNLP.pruned_groups`); at dual_panda's rest posture 3 of the 45 groups of
``clear_arms`` but 4 of the 6 (large) groups of ``clear_self``.

The rest of the Lagrangian (objective, contact and closure rows, the clearance rows with few
terms) keeps casadi's own exact Hessian. No casadi Callback, no Python in the solve: the result
is one MX Function IPOPT calls as ``hess_lag``.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

__all__ = ["PRUNE_GAP", "PRUNE_MIN_TERMS", "RowCurvature", "pruned_lagrangian_hessian"]

PRUNE_GAP = 40.0
"""A group of terms is skipped when its closest term is more than ``PRUNE_GAP / k`` above the
row's minimum (its weights are below ``exp(-PRUNE_GAP)`` of the largest)."""

PRUNE_MIN_TERMS = 16
"""Rows with fewer terms keep casadi's exact Hessian (pruning them saves nothing)."""


def _groups(terms: Sequence[ca.SX], theta: ca.SX) -> list[tuple[tuple[int, ...], list[int]]]:
    """The terms grouped by the joints (indices into ``theta``) they depend on."""
    by_joints: dict[tuple[int, ...], list[int]] = {}
    for i, term in enumerate(terms):
        joints = tuple(int(j) for j in np.flatnonzero(ca.which_depends(term, theta, 1, False)))
        by_joints.setdefault(joints, []).append(i)
    return sorted(by_joints.items())


def _group_function(name: str, terms: Sequence[ca.SX], joints: tuple[int, ...], theta: ca.SX,
                    params: ca.SX) -> ca.Function:
    """``(theta, p, w) -> (sum w_i hess d_i, sum w_i grad d_i, sum w_i grad d_i grad d_i^T)`` of one group,
    over all of ``theta`` (nonzero on ``joints`` only)."""
    d = ca.vertcat(*terms)
    w = ca.SX.sym("w", d.numel())
    sub = ca.vertcat(*[theta[j] for j in joints])
    J = ca.jacobian(d, sub)  # (n_g, |joints|)
    H = ca.hessian(ca.dot(w, d), sub)[0]
    gw = ca.mtimes(J.T, w)
    GG = ca.mtimes(J.T, ca.mtimes(ca.diag(w), J))
    n = theta.numel()
    rows = ca.DM(ca.Sparsity.triplet(len(joints), n, list(range(len(joints))), list(joints)), 1.0)  # embed
    return ca.Function(name, [theta, params, w],
                       [ca.mtimes(rows.T, ca.mtimes(H, rows)), ca.mtimes(rows.T, gw),
                        ca.mtimes(rows.T, ca.mtimes(GG, rows))], ["theta", "p", "w"], ["hw", "gw", "gg"])


class RowCurvature:
    """The pruned Hessian of each smooth-minimum row, built once per NLP and shared by its hard and
    elastic forms.

    Args:
        theta: The joint angles (SX symbols): what the terms depend on.
        params: The NLP's parameters.
        rows: Row index -> that row's terms (SX expressions of ``theta`` and ``params``); rows with
            fewer than :data:`PRUNE_MIN_TERMS` terms are left to the exact Hessian.
        sharpness: The softmin's ``k`` [1/m].
        name: Prefix of the Functions' names.
    """

    def __init__(self, theta: ca.SX, params: ca.SX, rows: Mapping[int, Sequence[ca.SX]], sharpness: float,
                 name: str = "clearance") -> None:
        self.k = float(sharpness)
        self.nv = theta.numel()
        self.rows = {r: terms for r, terms in rows.items() if len(terms) >= PRUNE_MIN_TERMS}
        self._values, self._groups, far = {}, {}, []
        for r, terms in self.rows.items():
            self._values[r] = ca.Function(f"{name}_terms_{r}", [theta, params], [ca.vertcat(*terms)])
            groups = []
            for n, (joints, members) in enumerate(_groups(terms, theta)):
                f = _group_function(f"{name}_row{r}_group{n}", [terms[i] for i in members], joints, theta, params)
                skip = ca.Function(f"{f.name()}_skip", [theta, params, ca.SX.sym("w", len(members))],
                                   [ca.SX(f.sparsity_out(i), 0.0) for i in range(3)])  # (ca.SX(sp) is all ones)
                groups.append((members, ca.Function.conditional(f"{f.name()}_switch", [f], skip)))
            self._groups[r] = groups
            d = ca.vertcat(*terms)
            m = ca.mmin(d)
            far.append(ca.vertcat(*[self._far(d, m, members) for members, _ in groups]))
        self._far_groups = ca.Function(f"{name}_far_groups", [theta, params], far)  # (for evaluated_groups)
        self._lock = threading.Lock()

    def _far(self, d, m, members: list[int]):
        """1 where the group ``members`` of the row's terms ``d`` (their minimum ``m``) is skipped (the
        switch's default branch), else 0."""
        return ca.mmin(d[members]) - m > PRUNE_GAP / self.k

    def evaluated_groups(self, theta: np.ndarray, params: np.ndarray) -> dict[int, tuple[int, int]]:
        """Row index -> (groups the Hessian evaluates at ``theta``, groups): how much the pruning saves there."""
        if not self.rows:
            return {}
        with self._lock:  # (a diagnostic: its own Function, called from any thread)
            far = self._far_groups(theta, params)
        far = [far] if len(self.rows) == 1 else far
        return {r: (int(np.sum(np.asarray(f) < 0.5)), len(self._groups[r]))
                for r, f in zip(self.rows, far, strict=True)}

    def hessian(self, r: int, theta: ca.MX, params: ca.MX) -> ca.MX:
        """(nv, nv) the Hessian of row ``r``'s smooth minimum at ``theta`` (see the module docstring)."""
        k = self.k
        d = self._values[r](theta, params)
        m = ca.mmin(d)
        e = ca.exp(-k * (d - m))
        w = e / ca.sum1(e)
        hw, gw, gg = ca.MX(self.nv, self.nv), ca.MX(self.nv, 1), ca.MX(self.nv, self.nv)
        for members, switch in self._groups[r]:
            out = switch(self._far(d, m, members), theta, params, w[members])
            hw, gw, gg = hw + out[0], gw + out[1], gg + out[2]
        return hw - k * (gg - ca.mtimes(gw, gw.T))


def pruned_lagrangian_hessian(x: ca.SX, params: ca.SX, objective: ca.SX, g: ca.SX, theta: ca.SX,
                              curvature: RowCurvature, name: str = "hess_lag") -> ca.Function:
    """The ``hess_lag`` Function of an NLP whose rows ``curvature.rows`` are smooth minima of their terms.

    Args:
        x: The NLP's decision variables (SX symbols); ``theta`` among them.
        params: The NLP's parameters.
        objective: Its objective ``f``.
        g: Its rows; ``g[r]`` for ``r`` in ``curvature.rows`` is ``softmin(curvature.rows[r])`` plus terms
            linear in ``x`` (an elastic slack).
        theta: The joint angles.
        curvature: The rows' pruned Hessians (:class:`RowCurvature`, built with ``theta`` and ``params``).
        name: The Function's name.

    Returns:
        ``(x, p, lam_f, lam_g) -> triu(hess_x(lam_f f + lam_g^T g))``, casadi's ``hess_lag`` signature.
    """
    nx, ng, nv = x.numel(), g.numel(), theta.numel()
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    keep = [r for r in range(ng) if r not in curvature.rows]
    lagrangian = lam_f * objective + ca.dot(lam_g[keep], g[keep])
    base = ca.Function(f"{name}_base", [x, params, lam_f, lam_g], [ca.triu(ca.hessian(lagrangian, x)[0])])

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", params.numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    theta_at = [int(i) for i in np.flatnonzero(ca.which_depends(x, theta, 1, True))]  # theta's place in x
    place = ca.DM(ca.Sparsity.triplet(nv, nx, list(range(nv)), theta_at), 1.0)
    H = base(X, P, LF, LG)
    for r in curvature.rows:
        H = H + LG[r] * ca.triu(ca.mtimes(place.T, ca.mtimes(curvature.hessian(r, X[theta_at], P), place)))
    return ca.Function(name, [X, P, LF, LG], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
