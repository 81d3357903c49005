"""Collision avoidance used lazily: solve the grasp NLP, add the clearance rows only where its optimum needs them.

The NLP without the clearance rows (the *relaxation*) is solved first. If its optimum
keeps every clearance, it is feasible for the full NLP, whose feasible set is a subset,
and so optimal for it too: no second solve. If it breaks a clearance row but the real
meshes show it collision-free (the spheres are conservative: they reject some free
postures), it is kept as well: the rows could only lower its margin. Otherwise the full
NLP (exact Hessian) is solved from that optimum, and from the seed if that fails; if both fail, the relaxed
optimum is still offered to the verification, which checks the real meshes (the spheres
are conservative: a posture they reject may be free), marked as not keeping the
clearance. A relaxation that did not converge is returned as it is.

:func:`solve_lazily` returns what it did (each solution with how collision avoidance
entered it); it never rewrites a solver's result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from .box import Face
from .nlp import GraspNLP, NLPSolution

if TYPE_CHECKING:
    from .problem import GraspProblem


class ClearanceUse(StrEnum):
    """How collision avoidance entered a solve."""

    OFF = "off"
    """The planner's NLP has no clearance rows (``NLPOptions(clearance=None)``)."""
    INACTIVE = "inactive"
    """The optimum without the rows already keeps every clearance."""
    ENFORCED = "enforced"
    """Solved with the clearance rows."""
    NOT_KEPT = "not kept"
    """The clearance NLP failed; the optimum without the rows went to the verification, whose meshes decide."""
    NOT_REACHED = "not reached"
    """The NLP without the rows did not converge, so the rows were never tried."""
    MESH_CLEAR = "mesh clear"
    """The optimum without the rows breaks a sphere clearance, but the real meshes show it collision-free."""


@dataclass(frozen=True)
class Solved:
    """One solution to verify and how collision avoidance entered it.

    Attributes:
        solution: The solver's result.
        clearance: How the clearance rows entered it.
        detail: For people: why the clearance was not kept or not reached ("" otherwise).
    """

    solution: NLPSolution
    clearance: ClearanceUse
    detail: str = ""


@dataclass(frozen=True)
class LazySolve:
    """What :func:`solve_lazily` did for one seed.

    Attributes:
        solved: The solutions to verify, in order (the first is the preferred one).
        solves: NLP solves run.
        iterations: IPOPT iterations over those solves.
    """

    solved: tuple[Solved, ...]
    solves: int
    iterations: int


def solve_lazily(nlp: GraspNLP, relaxation: GraspNLP, problem: GraspProblem, faces: tuple[Face, Face],
                 seed: np.ndarray, mesh_clear: Callable[[np.ndarray], bool] | None = None) -> LazySolve:
    """Solve ``problem`` on ``faces`` from ``seed``, with the clearance rows of ``nlp`` only if needed.

    Args:
        nlp: The NLP with the clearance rows for the problem's obstacle layout (or without
            any, ``options.clearance is None``: then it is solved once, as it is).
        relaxation: The same NLP without the clearance rows.
        problem: The problem.
        faces: The faces of the first and second arm.
        seed: Initial joint vector.
        mesh_clear: Whether a joint vector is collision-free on the real meshes (box, the
            robot itself, obstacles); None: never asked.
    """
    if nlp.options.clearance is None:
        solution = nlp.solve(problem, faces, seed)
        return LazySolve((Solved(solution, ClearanceUse.OFF),), 1, solution.iterations)
    relaxed = relaxation.solve(problem, faces, seed)
    if not relaxed.converged:
        return LazySolve((Solved(relaxed, ClearanceUse.NOT_REACHED, "the relaxation failed"),), 1, relaxed.iterations)
    if nlp.clearance_satisfied(relaxed.theta, problem, faces):
        return LazySolve((Solved(relaxed, ClearanceUse.INACTIVE),), 1, relaxed.iterations)
    if mesh_clear is not None and mesh_clear(relaxed.theta):
        return LazySolve((Solved(relaxed, ClearanceUse.MESH_CLEAR),), 1, relaxed.iterations)
    full = nlp.solve(problem, faces, relaxed.theta)
    solves, iterations = 2, relaxed.iterations + full.iterations
    if not full.converged:  # the relaxed optimum may sit inside an obstacle: start over from the seed
        again = nlp.solve(problem, faces, seed)
        solves, iterations = solves + 1, iterations + again.iterations
        full = again if again.converged else full
    solved = [Solved(full, ClearanceUse.ENFORCED)]
    if not full.converged:
        solved.append(Solved(relaxed, ClearanceUse.NOT_KEPT,
                             f"the clearance NLP ended {full.status}; the meshes decide"))
    return LazySolve(tuple(solved), solves, iterations)
