"""The Hessian of the grasp NLP's Lagrangian and the Jacobian of its rows, the clearance rows through the poses of
the links, their Hessian evaluated near each row's minimum only.

A clearance row is the smooth minimum of its terms ``d_i`` (:func:`planner.clearance.softmin`)::

    s = -log(sum_i exp(-k d_i)) / k,      w_i = exp(-k d_i) / sum_j exp(-k d_j)
    grad s = sum_i w_i grad d_i = gbar
    hess s = sum_i w_i hess d_i - k (sum_i w_i grad d_i grad d_i^T - gbar gbar^T)

The terms are written in the world poses ``z`` of the links that carry spheres and of the palms (12 numbers
each), ``z = z(theta)`` the forward kinematics. With ``J = dz/dtheta``::

    hess d_i = J^T hess_z d_i J + sum_k (grad_z d_i)_k hess z_k

so the kinematics and its Jacobian are evaluated once per Hessian, and its curvature once for all rows, weighted
by ``sum_r lam_r sum_i w_i grad_z d_i`` (:meth:`RowCurvature.lagrangian_hessian`). Each group's share is taken
along ``z + J delta``, differentiated in ``delta`` at 0: no kinematics is repeated per group.

A term ``delta`` above the row's minimum has ``w_i <= exp(-k delta)``: at the default
``k = 1000 / m`` a sphere pair 4 cm farther apart than the closest one weighs less than
``exp(-40) = 4e-18``, and its share of the Hessian is below rounding. The terms are grouped by
the poses they depend on (a sphere pair between two links: those two links' poses), each
group's share ``(sum w_i J^T hess_z d_i J - k sum w_i grad d_i grad d_i^T, sum w_i grad d_i, sum w_i grad_z d_i)``
is its own SX function, and a casadi switch evaluates a group only when its closest term lies within
:data:`PRUNE_GAP` ``/ k`` of the row's minimum (else it passes the sums on; the weights of every term still
count in ``w``). On ``dual_ur5`` the full Hessian is about 785k SX instructions, nearly all of them in
the 1681 sphere-pair terms of ``clear_arms``, ``clear_self`` and ``clear_body``. How many groups a
posture leaves to evaluate: :meth:`RowCurvature.evaluated_groups`
(:meth:`planner.nlp.GraspNLP.pruned_groups`); at dual_panda's rest posture 3 of the 45 groups of
``clear_arms`` and 2 of the 22 of ``clear_self``.

The rest of the Lagrangian (objective, contact and closure rows, the clearance rows with few
terms) keeps casadi's own exact Hessian. No casadi Callback, no Python in the solve: the result
is one MX Function IPOPT calls as ``hess_lag``.

The rows' Jacobian (IPOPT's ``jac_g``, :func:`pruned_constraint_jacobian`) is ``J^T grad_z s`` per row: one
reverse sweep of the row's smooth minimum over its terms in ``z`` (every term, nothing left out), the rest
casadi's own Jacobian. ``python -m planner.benchmarks.solver_options --robot dual_ur5 --problems 60 --limit 400``
compares both with casadi's own derivatives of every term ("exact clearance Hessian", "exact clearance Jacobian").
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .clearance import softmin

if TYPE_CHECKING:
    from .grasp_rows import GraspRows

__all__ = ["PRUNE_GAP", "PRUNE_MIN_TERMS", "RowCurvature", "pruned_constraint_jacobian", "pruned_lagrangian_hessian"]

PRUNE_GAP = 40.0
"""A group of terms is skipped when its closest term is more than ``PRUNE_GAP / k`` above the
row's minimum (its weights are below ``exp(-PRUNE_GAP)`` of the largest)."""

PRUNE_MIN_TERMS = 16
"""Rows with fewer terms keep casadi's exact Hessian (pruning them saves nothing)."""


def _groups(terms: Sequence[ca.SX], z: ca.SX,
            blocks: Sequence[Sequence[int]]) -> list[tuple[tuple[int, ...], list[int]]]:
    """The terms grouped by the blocks of ``z`` they depend on (the poses of two links: one group); each group
    as (the indices of ``z`` in its blocks, its terms' indices)."""
    block_of = np.full(z.numel(), -1)
    for b, entries in enumerate(blocks):
        block_of[list(entries)] = b
    by_blocks: dict[tuple[int, ...], list[int]] = {}
    for i, term in enumerate(terms):
        used = {int(block_of[j]) for j in np.flatnonzero(ca.which_depends(term, z, 1, False))}
        by_blocks.setdefault(tuple(sorted(used)), []).append(i)
    return [(tuple(int(j) for b in used for j in blocks[b]), members) for used, members in sorted(by_blocks.items())]


def _embedding(joints: Sequence[int], n: int) -> ca.DM:
    """The (|joints|, n) matrix that picks ``joints`` of an n-vector (its transpose places them back)."""
    return ca.DM(ca.Sparsity.triplet(len(joints), n, list(range(len(joints))), list(joints)), 1.0)


def _positions(x: ca.SX, theta: ca.SX) -> list[int]:
    """Where ``theta``'s symbols sit in the vector ``x``."""
    return [int(i) for i in np.flatnonzero(ca.which_depends(x, theta, 1, True))]


def _group_function(name: str, terms: Sequence[ca.SX], members: Sequence[int], entries: Sequence[int], z: ca.SX,
                    params: ca.SX, jacobian: ca.Sparsity, k: float) -> ca.Function:
    """``(z, J, p, w, sums) -> sums + [vec(sum_i w_i J^T hess_z d_i J - k sum_i w_i grad d_i grad d_i^T);
    sum_i w_i grad d_i; sum_i w_i grad_z d_i]`` over one group's ``members`` of a row's ``terms`` (``w`` the row's
    weights, ``J`` z's Jacobian in ``theta``, of sparsity ``jacobian``; the gradients in ``theta`` unless marked
    ``z``; the three parts dense, nv x nv, nv and z's size, stacked in one vector so that a chain of groups
    passes one sum on): one link in that chain (a skipped group passes ``sums`` on, :func:`_pass_on`).

    The terms (of ``z[entries]`` only) are taken along ``z + J delta`` and differentiated in ``delta`` at 0,
    so no forward kinematics is repeated per group; ``z``'s own curvature, ``sum_k (grad_z)_k hess z_k``,
    enters once for all groups (:meth:`RowCurvature.lagrangian_hessian`)."""
    nv = jacobian.size2()
    J = ca.SX.sym("J", jacobian)
    block = J[list(entries), :]
    joints = sorted({int(c) for c in block.sparsity().get_col()})
    block = block[:, joints]
    d = ca.vertcat(*[terms[i] for i in members])
    w = ca.SX.sym("w", len(terms))
    wg = w[list(members)]
    zs = ca.vertcat(*[z[j] for j in entries])
    delta = ca.SX.sym("delta", len(joints))
    along = ca.substitute(d, zs, zs + ca.mtimes(block, delta))
    H = ca.hessian(ca.dot(wg, along), delta)[0]
    Jd = ca.jacobian(along, delta)  # (n_g, |joints|)
    H, Jd = ca.substitute([H, Jd], [delta], [ca.SX.zeros(len(joints))])
    gw = ca.mtimes(Jd.T, wg)
    GG = ca.mtimes(Jd.T, ca.mtimes(ca.diag(wg), Jd))
    gz = ca.gradient(ca.dot(wg, d), z)
    rows = _embedding(joints, nv)
    sums = ca.SX.sym("sums", nv * nv + nv + z.numel())
    part = ca.vertcat(ca.vec(ca.densify(ca.mtimes(rows.T, ca.mtimes(H - k * GG, rows)))),
                      ca.densify(ca.mtimes(rows.T, gw)), ca.densify(gz))
    return ca.Function(name, [z, J, params, w, sums], [sums + part], ["z", "J", "p", "w", "sums"], ["sums_out"])


def _pass_on(f: ca.Function, index: int) -> ca.Function:
    """A Function of ``f``'s inputs that returns its input ``index`` (a skipped link of a chain)."""
    inputs = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return ca.Function(f"{f.name()}_skip", inputs, [inputs[index]])


class RowCurvature:
    """The pruned Hessian of the smooth-minimum rows (each row's groups of terms, each behind a switch) and their
    gradients, built once per NLP and shared by its hard and elastic forms.

    The terms are functions of intermediates ``z(theta)`` (the poses of the links that carry spheres): each group
    takes ``z`` and its Jacobian, computed once for every row, and ``z``'s own curvature enters once, weighted by
    every row's slope in ``z``.

    Args:
        theta: The joint angles (SX symbols).
        params: The NLP's parameters.
        rows: Row index -> that row's terms (SX expressions of ``z`` and ``params``); rows with
            fewer than :data:`PRUNE_MIN_TERMS` terms are left to the exact Hessian.
        sharpness: The softmin's ``k`` [1/m].
        name: Prefix of the Functions' names.
        intermediates: ``(z, z_of_theta, blocks)``: the SX symbols ``z`` the terms are written in, their values
            as SX expressions of ``theta`` (and ``params``), and a partition of ``z``'s indices into blocks (a
            pose's 12 entries); the terms on the same blocks form a group. None: the terms are expressions of
            ``theta`` itself, each joint a block.
    """

    def __init__(self, theta: ca.SX, params: ca.SX, rows: Mapping[int, Sequence[ca.SX]], sharpness: float,
                 name: str = "clearance",
                 intermediates: tuple[ca.SX, ca.SX, Sequence[Sequence[int]]] | None = None) -> None:
        self.k = float(sharpness)
        self.nv = theta.numel()
        z, z_of_theta, blocks = intermediates or (theta, theta, [[j] for j in range(theta.numel())])
        self.rows = {r: terms for r, terms in rows.items() if len(terms) >= PRUNE_MIN_TERMS}
        self._z_sym, self._params, self._name = z, params, name
        self._nz = z.numel()
        self._z = ca.Function(f"{name}_z", [theta, params], [z_of_theta, ca.jacobian(z_of_theta, theta)],
                              ["theta", "p"], ["z", "J"])
        lam = ca.SX.sym("lam", self._nz)
        self._z_curvature = ca.Function(f"{name}_z_curvature", [theta, params, lam],
                                        [ca.hessian(ca.dot(lam, z_of_theta), theta)[0]])  # sum_k lam_k hess z_k
        self._values, self._members, self._flags, self._slope = {}, {}, {}, {}
        for r, terms in self.rows.items():
            self._values[r] = ca.Function(f"{name}_terms_{r}", [z, params], [ca.vertcat(*terms)])
            self._members[r] = _groups(terms, z, blocks)
            d = ca.SX.sym("d", len(terms))
            m = ca.mmin(d)
            far = [ca.mmin(d[members]) - m > PRUNE_GAP / self.k for _, members in self._members[r]]
            self._flags[r] = ca.Function(f"{name}_far_{r}", [d], [ca.vertcat(*far)])  # 1: a group to skip
            value = softmin(ca.vertcat(*terms), self.k)
            self._slope[r] = ca.Function(f"{name}_slope_{r}", [z, params], [value, ca.gradient(value, z)])
        self._links: dict[int, list] = {}  # built on first use: the Hessian may go unused
        self._lock = threading.Lock()

    def _chain(self, r: int) -> list[tuple[int, ca.Function]]:
        """Row ``r``'s groups that depend on ``theta``, each ``(its index, its link)``: a switch between its
        function (:func:`_group_function`) and passing the sums on (a flag of 1: the group is far above the
        row's minimum)."""
        if r not in self._links:
            terms, jacobian = self.rows[r], self._z.sparsity_out(1)
            links = []
            for n, (entries, members) in enumerate(self._members[r]):
                if not entries:
                    continue  # terms of the parameters alone: no slope, no curvature
                label = f"{self._name}_row{r}_hessian{n}"
                f = _group_function(label, terms, members, entries, self._z_sym, self._params, jacobian, self.k)
                links.append((n, ca.Function.conditional(f"{label}_switch", [f], _pass_on(f, 4))))
            self._links[r] = links
        return self._links[r]

    def evaluated_groups(self, theta: np.ndarray, params: np.ndarray) -> dict[int, tuple[int, int]]:
        """Row index -> (groups the Hessian evaluates at ``theta``, groups): how much the pruning saves there."""
        with self._lock:  # (a diagnostic: its own Functions, called from any thread)
            z = self._z(theta, params)[0]
            far = {r: np.asarray(self._flags[r](self._values[r](z, params))).ravel() for r in self.rows}
        return {r: (int(np.sum(f < 0.5)), len(self._members[r])) for r, f in far.items()}

    def _weights(self, r: int, z: ca.MX, params: ca.MX) -> tuple[ca.MX, ca.MX]:
        """Row ``r``'s skip flags per group and the softmin's weights ``w``."""
        d = self._values[r](z, params)
        e = ca.exp(-self.k * (d - ca.mmin(d)))
        return self._flags[r](d), e / ca.sum1(e)

    def slopes(self, theta: ca.MX, params: ca.MX) -> dict[int, tuple[ca.MX, ca.MX]]:
        """Row index -> (the row's smooth minimum at ``theta``, its gradient (nv, 1)): ``J^T grad_z softmin``,
        one reverse sweep over the row's terms in ``z`` (no forward kinematics per term, nothing pruned)."""
        z, J = self._z(theta, params)
        out = {}
        for r in self.rows:
            value, gz = self._slope[r](z, params)
            out[r] = value, ca.mtimes(J.T, gz)
        return out

    def lagrangian_hessian(self, theta: ca.MX, params: ca.MX, multipliers: Mapping[int, ca.MX]) -> ca.MX:
        """(nv, nv) ``sum_r multipliers[r] hess softmin_r`` at ``theta`` (see the module docstring)."""
        z, J = self._z(theta, params)
        nv = self.nv
        total, lam = ca.MX.zeros(nv, nv), ca.MX.zeros(self._nz, 1)
        for r in self.rows:
            far, w = self._weights(r, z, params)
            sums = ca.MX.zeros(nv * nv + nv + self._nz, 1)
            for n, link in self._chain(r):
                sums = link(far[n], z, J, params, w, sums)
            h, g, gz = ca.reshape(sums[:nv * nv], nv, nv), sums[nv * nv:nv * nv + nv], sums[nv * nv + nv:]
            total = total + multipliers[r] * (h + self.k * ca.mtimes(g, g.T))
            lam = lam + multipliers[r] * gz
        return total + self._z_curvature(theta, params, lam)


def pruned_lagrangian_hessian(x: ca.SX, params: ca.SX, objective: ca.SX, g: ca.SX, theta: ca.SX,
                              curvature: RowCurvature, name: str = "hess_lag",
                              grasp: GraspRows | None = None) -> ca.Function:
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
        grasp: The grasp rows (:class:`planner.grasp_rows.GraspRows`, of ``theta``) when they are ``g``'s first
            rows, each linear in the variables of ``x`` other than ``theta``: their Hessian through the kinematic
            chain. None: casadi's own, as for the other rows.

    Returns:
        ``(x, p, lam_f, lam_g) -> triu(hess_x(lam_f f + lam_g^T g))``, casadi's ``hess_lag`` signature.
    """
    nx, ng = x.numel(), g.numel()
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    first = 0 if grasp is None else grasp.size
    keep = [r for r in range(first, ng) if r not in curvature.rows]
    lagrangian = lam_f * objective + ca.dot(lam_g[keep], g[keep])
    theta_at = _positions(x, theta)
    place = _embedding(theta_at, nx)
    hessian = ca.hessian(lagrangian, x)[0]
    if grasp is not None:
        hessian = hessian + ca.mtimes(place.T, ca.mtimes(grasp.lagrangian_hessian(lam_g[:first]), place))
    base = ca.Function(f"{name}_base", [x, params, lam_f, lam_g], [ca.triu(ca.sparsify(hessian))])

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", params.numel())
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    H = base(X, P, LF, LG)
    if curvature.rows:
        rows = curvature.lagrangian_hessian(X[theta_at], P, {r: LG[r] for r in curvature.rows})
        H = H + ca.triu(ca.mtimes(place.T, ca.mtimes(rows, place)))
    return ca.Function(name, [X, P, LF, LG], [H], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def pruned_constraint_jacobian(x: ca.SX, params: ca.SX, g: ca.SX, theta: ca.SX, curvature: RowCurvature,
                               name: str = "jac_g", grasp: GraspRows | None = None) -> ca.Function:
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
        grasp: The grasp rows (:class:`planner.grasp_rows.GraspRows`) when they are ``g``'s first rows, as in
            :func:`pruned_lagrangian_hessian`: their Jacobian in ``theta`` through the kinematic chain.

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
    first = 0 if grasp is None else grasp.size  # (keep starts with the grasp rows: they are g's first)
    jac_rest = ca.jacobian(ca.vertcat(*[g[r] for r in keep[first:]]), x)
    if grasp is not None:
        jac_rest = ca.vertcat(ca.mtimes(grasp.jacobian(), _embedding(theta_at, nx))
                              + ca.mtimes(ca.jacobian(g[:first], others), _embedding(other_at, nx)), jac_rest)
    base = ca.Function(f"{name}_base", [x, params], [g_rest, ca.sparsify(jac_rest)])

    X, P = ca.MX.sym("x", nx), ca.MX.sym("p", params.numel())
    g_keep, jac_keep = base(X, P)
    values, slopes = [], []
    by_row = curvature.slopes(X[theta_at], P) if pruned else {}
    for r in pruned:
        value, gw = by_row[r]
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

