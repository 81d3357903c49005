"""Collision avoidance used lazily: solve the grasp NLP, add the clearance rows only where its optimum needs them.

The NLP without the clearance rows (the *relaxation*) is solved first. If its optimum
keeps every clearance, it is feasible for the full NLP, whose feasible set is a subset,
and so optimal for it too: no second solve. Otherwise that optimum goes to the
verification first: the spheres are conservative, so a posture they reject may be free on
the real meshes, and then it is a verified grasp at the relaxation's margin (at least
what the full NLP reaches from it) for the price of a collision check instead of a solve
of the full NLP (two to three times the relaxation's cost per iteration: its Hessian is large).
Only if the meshes reject it is the full NLP (exact Hessian) solved from it (the caller
decides whether to ask: :class:`planner.plan.GraspPlanner` first tries its other seeds
without the rows), in its elastic form by default (:meth:`GraspNLP.solve_elastic`: each
clearance row may fall short by a penalized slack, so a seed deep in a collision is not
declared infeasible and the conservative spheres do not reject what the meshes allow).
A relaxation that did not converge is returned as it is.

:func:`solve_lazily` yields the solutions to verify one at a time, each with how
collision avoidance entered it, and solves the next only when asked for it (the caller
stops at the first that verifies); it never rewrites a solver's result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from .box import Face
from .nlp import DEADLINE_STATUS, SLACK_HOLDS_M, GraspNLP, NLPSolution, Stall

if TYPE_CHECKING:
    from .problem import GraspProblem


class ClearanceUse(StrEnum):
    """How collision avoidance entered a solve."""

    OFF = "off"
    """The planner's NLP has no clearance rows (``NLPOptions(clearance=None)``)."""
    INACTIVE = "inactive"
    """The optimum without the rows already keeps every clearance."""
    MESHES = "meshes"
    """The optimum without the rows breaks a sphere clearance; offered to the verification, whose meshes decide."""
    ENFORCED = "enforced"
    """Solved with the clearance rows, and every row holds."""
    ELASTIC = "elastic"
    """Solved with the clearance rows in elastic form (:meth:`planner.nlp.GraspNLP.solve_elastic`), some
    row short of its clearance by a penalized slack: the spheres overlap a little, the meshes decide."""
    NOT_KEPT = "not kept"
    """The clearance NLP failed; the optimum without the rows went to the verification (recorded by plans made
    before :attr:`MESHES` took its place: the relaxed optimum is now offered to the meshes first)."""
    NOT_REACHED = "not reached"
    """The NLP without the rows did not converge, so the rows were never tried."""
    NO_SOLVE = "no solve"
    """No NLP was solved: the face IK put the palms coaxially on their faces (the pair's
    bound, the best it admits) and the meshes verified that posture."""


@dataclass(frozen=True)
class Solved:
    """One solution to verify and how collision avoidance entered it.

    Attributes:
        solution: The solver's result.
        clearance: How the clearance rows entered it.
        detail: For people: why the clearance was not kept or not reached ("" otherwise).
        solves: NLP solves run to produce it (0: no NLP, 1: its own solve).
    """

    solution: NLPSolution
    clearance: ClearanceUse
    detail: str = ""
    solves: int = 1


def solve_lazily(nlp: GraspNLP, relaxation: GraspNLP, problem: GraspProblem, faces: tuple[Face, Face],
                 seed: np.ndarray, *, deadline: float = math.inf, max_iter: int | None = None,
                 enforce: bool = False, margin_bound: float | None = None,
                 relaxed: NLPSolution | None = None, stall: Stall | None = None) -> Iterator[Solved]:
    """Solve ``problem`` on ``faces`` from ``seed``, with the clearance rows of ``nlp`` only if needed.

    A generator: each solution to verify, in order; the next solve runs only when the
    caller asks for the next solution (and not after ``deadline``).

    Args:
        nlp: The NLP with the clearance rows for the problem's obstacle layout (or without
            any, ``options.clearance is None``: then it is solved once, as it is).
        relaxation: The same NLP without the clearance rows.
        problem: The problem.
        faces: The faces of the first and second arm.
        seed: Initial joint vector.
        deadline: ``time.perf_counter()`` value [s] at which every solve stops
            (:meth:`GraspNLP.solve`); no further solve starts after it.
        max_iter: Iteration cap of each solve (None: the NLP options' limit).
        enforce: Solve the NLP with the clearance rows directly from ``seed`` (a seed known
            to keep the clearance, such as the previous plan of a box that moved a little).
        margin_bound: With ``enforce``: the margin [m] of the relaxation's optimum at or from
            ``seed`` (a start the meshes rejected earlier), where the clearance solves may stop
            (:data:`planner.nlp.BOUND_STATUS`). Without ``enforce`` the relaxation's own optimum
            gives it.
        relaxed: Without ``enforce``: the relaxation's solution from ``seed`` with ``max_iter``,
            ``deadline`` and ``stall``, already solved (:mod:`planner.speculation`); None: solved here.
        stall: The stall rule of the solve without the clearance rows (:class:`planner.nlp.Stall`; None:
            none); the solves with the rows do not take it.
    """
    if enforce and nlp.options.clearance is not None:
        yield from _with_rows(nlp, problem, faces, seed, deadline, max_iter, margin_bound)
        return
    if nlp.options.clearance is None:
        if relaxed is None:  # (without the rows the NLP is its own relaxation)
            relaxed = nlp.solve(problem, faces, seed, deadline=deadline, max_iter=max_iter, stall=stall)
        yield Solved(relaxed, ClearanceUse.OFF)
        return
    if relaxed is None:
        relaxed = relaxation.solve(problem, faces, seed, deadline=deadline, max_iter=max_iter, stall=stall)
    if not relaxed.converged:
        yield Solved(relaxed, ClearanceUse.NOT_REACHED, "the relaxation failed")
        return
    if nlp.clearance_satisfied(relaxed.theta, problem, faces):
        yield Solved(relaxed, ClearanceUse.INACTIVE)
        return
    yield Solved(relaxed, ClearanceUse.MESHES, "a sphere clearance row does not hold; the meshes decide")
    if time.perf_counter() >= deadline:
        return
    yield from _with_rows(nlp, problem, faces, relaxed.theta, deadline, max_iter, relaxed.margin_lower_bound)


def _with_rows(nlp: GraspNLP, problem: GraspProblem, faces: tuple[Face, Face], seed: np.ndarray, deadline: float,
               max_iter: int | None, bound: float | None) -> Iterator[Solved]:
    """The solves with the clearance rows from ``seed``: the elastic one where the NLP has that form,
    then, if the caller asks for more (the meshes rejected it), the hard one from the same seed
    (what the planner solved before the elastic form existed); without an elastic form, the hard one.
    ``bound``: the margin of the relaxation's optimum ``seed`` is, where each solve may stop
    (:data:`planner.nlp.BOUND_STATUS`).

    No hard solve follows an elastic optimum that holds no force closure (margin ``<= 0``). The elastic NLP is
    the hard one with every clearance row allowed to fall short by a priced slack (``elastic_weight``, by default
    100 per metre: a centimetre of slack costs a palm radius of margin): an optimum that gives up the closure
    itself while a row still falls short found no posture near its start that keeps both. On the benchmark
    suites (dual_ur5, dual_panda and Baxter, seeds 0 and 1, 600 problems) the hard NLP after such an optimum
    never verified: 0 of 12 solves, 2.2 of the suites' 30 s (a one-off count), against 8 verified of the 42
    after an elastic optimum with a closure."""
    if nlp.elastic:
        solution = nlp.solve_elastic(problem, faces, seed, deadline=deadline, max_iter=max_iter, margin_bound=bound)
        if solution.clearance_slack_m <= SLACK_HOLDS_M:  # every row held
            yield Solved(solution, ClearanceUse.ENFORCED)
        else:
            short = f"{1e3 * solution.clearance_slack_m:.1f} mm"
            yield Solved(solution, ClearanceUse.ELASTIC, f"a sphere clearance row is short by up to {short}; "
                                                         "the meshes decide")
        if time.perf_counter() >= deadline or solution.status == DEADLINE_STATUS:
            return
        if solution.margin_lower_bound <= 0.0:  # no closure even with the rows elastic (see the docstring)
            return
    yield Solved(nlp.solve(problem, faces, seed, deadline=deadline, max_iter=max_iter, margin_bound=bound),
                 ClearanceUse.ENFORCED)

