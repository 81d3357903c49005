"""palmgrasp: force-closure grasps of large objects with two flat palms on two robot arms.

The theory is Caraza and Yun, "Force-Closure Grasps With Two Palms" (U. Pennsylvania,
1991), with the corrections listed in the project's ERRATA. Poses are 4x4 homogeneous
matrices (see :mod:`planner.transforms`).
"""

from .exceptions import InputError, PlannerError, RobotError, SolverError, VerificationError

__version__ = "0.1.0"

__all__ = [
    "InputError",
    "PlannerError",
    "RobotError",
    "SolverError",
    "VerificationError",
    "__version__",
]
