"""Exceptions raised by palmgrasp.

Every error the library raises on purpose derives from :class:`PlannerError`, so a
caller can catch one class. The subclasses tell *what kind* of thing went wrong:

- :class:`InputError`: a value given by the user is out of range, of the wrong shape
  or malformed (also a ``ValueError``).
- :class:`RobotError`: a robot setup is unknown, malformed, or names a joint, frame or
  file that does not exist.
- :class:`SolverError`: the optimizer could not be run or did not succeed; carries the
  problem and the solver's result where there is one.
- :class:`VerificationError`: a result failed the independent verification; carries
  the result.
"""

from __future__ import annotations

from typing import Any


class PlannerError(Exception):
    """Root of every error palmgrasp raises on purpose."""


class InputError(PlannerError, ValueError):
    """A user-supplied value is invalid.

    Attributes:
        field: Name of the offending argument or file key (e.g. ``"palm_radius"``).
        message: What is wrong with it and what is allowed (the text after the field).
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class RobotError(PlannerError):
    """A robot setup is unknown or malformed, or refers to something that does not exist."""


class SolverError(PlannerError):
    """The optimizer failed to run or to converge.

    Attributes:
        status: The solver's return status (e.g. IPOPT's ``"Infeasible_Problem_Detected"``).
        problem: The problem that was being solved, if known.
        result: The solver's result or the partial plan, if any.
    """

    def __init__(self, message: str, *, status: str | None = None, problem: Any = None,
                 result: Any = None) -> None:
        super().__init__(message)
        self.status = status
        self.problem = problem
        self.result = result


class VerificationError(PlannerError):
    """A result failed the independent verification.

    Attributes:
        result: The result that failed (e.g. a ``GraspPlan``), with its failed checks.
    """

    def __init__(self, message: str, *, result: Any = None) -> None:
        super().__init__(message)
        self.result = result
