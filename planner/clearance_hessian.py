"""The Hessian of the grasp NLP's Lagrangian and the Jacobian of its rows, the clearance rows evaluated near
their minimum only.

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

The rows' Jacobian (IPOPT's ``jac_g``, :func:`pruned_constraint_jacobian`) is pruned the same way:
each row's gradient ``sum_i w_i grad d_i`` sums the same groups near its minimum, each group's share
one reverse sweep of ``sum_i w_i d_i`` (not the terms' Jacobian), the rest casadi's own Jacobian.
On dual_ur5's clearance solves it takes 0.36-0.37 ms per iteration against casadi's 0.59-0.62
(``python -m planner.benchmarks.solver_options --robot dual_ur5 --problems 60 --limit 400``: its
Jacobian column, "exact clearance Jacobian" against the planner's row).
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

__all__ = ["PRUNE_GAP", "PRUNE_MIN_TERMS", "RowCurvature", "pruned_constraint_jacobian", "pruned_lagrangian_hessian"]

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


def _embedding(joints: Sequence[int], n: int) -> ca.DM:
    """The (|joints|, n) matrix that picks ``joints`` of an n-vector (its transpose places them back)."""
    return ca.DM(ca.Sparsity.triplet(len(joints), n, list(range(len(joints))), list(joints)), 1.0)


def _positions(x: ca.SX, theta: ca.SX) -> list[int]:
    """Where ``theta``'s symbols sit in the vector ``x``."""
    return [int(i) for i in np.flatnonzero(ca.which_depends(x, theta, 1, True))]


def _gradient_function(name: str, terms: Sequence[ca.SX], joints: tuple[int, ...], theta: ca.SX,
                       params: ca.SX) -> ca.Function:
    """``(theta, p, w) -> sum w_i grad d_i`` of one group, over all of ``theta`` (nonzero on ``joints`` only)."""
    d = ca.vertcat(*terms)
    w = ca.SX.sym("w", d.numel())
    sub = ca.vertcat(*[theta[j] for j in joints])
    gw = ca.gradient(ca.dot(w, d), sub)  # one reverse sweep, not the terms' Jacobian
    return ca.Function(name, [theta, params, w], [ca.mtimes(_embedding(joints, theta.numel()).T, gw)],
                       ["theta", "p", "w"], ["gw"])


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
    rows = _embedding(joints, theta.numel())
    return ca.Function(name, [theta, params, w],
                       [ca.mtimes(rows.T, ca.mtimes(H, rows)), ca.mtimes(rows.T, gw),
                        ca.mtimes(rows.T, ca.mtimes(GG, rows))], ["theta", "p", "w"], ["hw", "gw", "gg"])


def _switch(f: ca.Function) -> ca.Function:
    """``(skip, *f's inputs) -> f(...)`` if ``skip`` is 0, else zeros of ``f``'s output sparsity."""
    skip = ca.Function(f"{f.name()}_skip", [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())],
                       [ca.SX(f.sparsity_out(i), 0.0) for i in range(f.n_out())])  # (ca.SX(sp) is all ones)
    return ca.Function.conditional(f"{f.name()}_switch", [f], skip)


class RowCurvature:
    """The pruned Hessian and gradient of each smooth-minimum row (its groups of terms, each behind a switch),
    built once per NLP and shared by its hard and elastic forms.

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
        self._theta, self._params, self._name = theta, params, name
        self._values, self._members, far = {}, {}, []
        for r, terms in self.rows.items():
            self._values[r] = ca.Function(f"{name}_terms_{r}", [theta, params], [ca.vertcat(*terms)])
            self._members[r] = _groups(terms, theta)
            d = ca.vertcat(*terms)
            m = ca.mmin(d)
            far.append(ca.vertcat(*[self._far(d, m, members) for _, members in self._members[r]]))
        self._far_groups = ca.Function(f"{name}_far_groups", [theta, params], far)  # (for evaluated_groups)
        self._switches: dict[tuple[str, int], list] = {}  # built on first use: a Hessian or a Jacobian may go unused
        self._lock = threading.Lock()

    def _group_switches(self, kind: str, r: int) -> list[tuple[list[int], ca.Function]]:
        """Row ``r``'s groups, each ``(members, switch)`` of its ``kind`` function: "hessian"
        (:func:`_group_function`) or "slope" (:func:`_gradient_function`)."""
        key = (kind, r)
        if key not in self._switches:
            build = _group_function if kind == "hessian" else _gradient_function
            terms = self.rows[r]
            self._switches[key] = [
                (members, _switch(build(f"{self._name}_row{r}_{kind}{n}", [terms[i] for i in members], joints,
                                        self._theta, self._params)))
                for n, (joints, members) in enumerate(self._members[r])]
        return self._switches[key]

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
        return {r: (int(np.sum(np.asarray(f) < 0.5)), len(self._members[r]))
                for r, f in zip(self.rows, far, strict=True)}

    def _weights(self, r: int, theta: ca.MX, params: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
        """Row ``r``'s terms ``d``, their minimum ``m``, the softmin's weights ``w`` and the row's value."""
        d = self._values[r](theta, params)
        m = ca.mmin(d)
        e = ca.exp(-self.k * (d - m))
        total = ca.sum1(e)
        return d, m, e / total, m - ca.log(total) / self.k

    def slope(self, r: int, theta: ca.MX, params: ca.MX) -> tuple[ca.MX, ca.MX]:
        """Row ``r``'s smooth minimum at ``theta`` and its gradient (nv, 1), ``sum_i w_i grad d_i`` over the
        groups near the minimum."""
        d, m, w, value = self._weights(r, theta, params)
        gw = ca.MX(self.nv, 1)
        for members, switch in self._group_switches("slope", r):
            gw = gw + switch(self._far(d, m, members), theta, params, w[members])
        return value, gw

    def hessian(self, r: int, theta: ca.MX, params: ca.MX) -> ca.MX:
        """(nv, nv) the Hessian of row ``r``'s smooth minimum at ``theta`` (see the module docstring)."""
        k = self.k
        d, m, w, _ = self._weights(r, theta, params)
        hw, gw, gg = ca.MX(self.nv, self.nv), ca.MX(self.nv, 1), ca.MX(self.nv, self.nv)
        for members, switch in self._group_switches("hessian", r):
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
    nx, ng = x.numel(), g.numel()
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    keep = [r for r in range(ng) if r not in curvature.rows]
    lagrangian = lam_f * objective + ca.dot(lam_g[keep], g[keep])
    base = ca.Function(f"{name}_base", [x, params, lam_f, lam_g], [ca.triu(ca.hessian(lagrangian, x)[0])])

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", params.numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    theta_at = _positions(x, theta)
    place = _embedding(theta_at, nx)
    H = base(X, P, LF, LG)
    for r in curvature.rows:
        H = H + LG[r] * ca.triu(ca.mtimes(place.T, ca.mtimes(curvature.hessian(r, X[theta_at], P), place)))
    return ca.Function(name, [X, P, LF, LG], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def pruned_constraint_jacobian(x: ca.SX, params: ca.SX, g: ca.SX, theta: ca.SX, curvature: RowCurvature,
                               name: str = "jac_g") -> ca.Function:
    """The ``jac_g`` Function of an NLP whose rows ``curvature.rows`` are smooth minima of their terms: each
    such row's gradient in ``theta`` summed over the groups of terms near its minimum
    (:meth:`RowCurvature.slope`), the rest of the Jacobian casadi's own.

    Args:
        x: The NLP's decision variables (SX symbols); ``theta`` among them.
        params: The NLP's parameters.
        g: Its rows; ``g[r]`` for ``r`` in ``curvature.rows`` is ``softmin(curvature.rows[r])`` plus terms
            linear in the variables of ``x`` other than ``theta`` (an elastic slack).
        theta: The joint angles.
        curvature: The rows' terms and groups (:class:`RowCurvature`, built with ``theta`` and ``params``).
        name: The Function's name.

    Returns:
        ``(x, p) -> (g, jac_g_x)``, casadi's ``jac_g`` signature; ``jac_g_x`` has the sparsity of casadi's
        own Jacobian of ``g``.

    Raises:
        ValueError: A row of ``curvature.rows`` that is not linear in the other variables of ``x``.
    """
    nx, ng = x.numel(), g.numel()
    theta_at = _positions(x, theta)
    other_at = [i for i in range(nx) if i not in theta_at]
    pruned = sorted(curvature.rows)
    keep = [r for r in range(ng) if r not in curvature.rows]
    others = ca.vertcat(*[x[i] for i in other_at])
    linear = ca.jacobian(g[pruned], others)  # the pruned rows' part in the other variables (an elastic slack)
    if ca.depends_on(linear, ca.vertcat(x, params)):
        raise ValueError("a pruned clearance row is not linear in the variables other than theta")
    linear = ca.DM(ca.evalf(linear))
    g_rest = ca.vertcat(*[g[r] for r in keep])
    base = ca.Function(f"{name}_base", [x, params], [g_rest, ca.jacobian(g_rest, x)])

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", params.numel())
    g_keep, jac_keep = base(X, P)
    values, slopes = [], []
    for r in pruned:
        value, gw = curvature.slope(r, X[theta_at], P)
        values.append(value)
        slopes.append(gw.T)
    values, slopes = ca.vertcat(*values), ca.vertcat(*slopes)
    rows_pruned = _embedding(pruned, ng)
    jac_pruned = ca.mtimes(slopes, _embedding(theta_at, nx))
    if other_at:
        values = values + ca.mtimes(linear, X[other_at])
        jac_pruned = jac_pruned + ca.mtimes(linear, _embedding(other_at, nx))
    G, J = ca.mtimes(rows_pruned.T, values), ca.mtimes(rows_pruned.T, jac_pruned)
    if keep:
        rows_keep = _embedding(keep, ng)
        G, J = G + ca.mtimes(rows_keep.T, g_keep), J + ca.mtimes(rows_keep.T, jac_keep)
    J = ca.project(J, ca.jacobian_sparsity(g, x))  # casadi's own structure: the same KKT system for IPOPT
    return ca.Function(name, [X, P], [G, J], ["x", "p"], ["g", "jac_g_x"])

