"""palmgrasp: force-closure grasps of large objects with two flat palms on two robot arms.

The theory is Caraza and Yun, "Force-Closure Grasps With Two Palms" (U. Pennsylvania,
1991), with the corrections listed in the project's ERRATA. Poses are 4x4 homogeneous
matrices (see :mod:`planner.transforms`).
"""

from .box import Box
from .exceptions import InputError, PlannerError, RobotError, SolverError, VerificationError
from .geometry.margin import MarginDetails, closure_margin, closure_margin_details, required_friction
from .geometry.paper2d import Fcgc2dReport, check_fcgc_2d
from .geometry.paper3d import DirectionParameters, FcgcReport, check_fcgc
from .obstacles import Obstacles
from .problem import GraspProblem, available_problems, load_problem
from .robot_setup import RobotSetup, available_robots

# Names whose modules import pinocchio/casadi are loaded on first use (PEP 562), so that
# `import planner` and the CLI's start stay light.
_LAZY = {
    "RobotModel": ".robot_model",
    "load_robot": ".robot_model",
    "GraspPlan": ".grasp_plan",
    "PlanStatus": ".grasp_plan",
    "Candidate": ".candidates",
    "CandidateOutcome": ".candidates",
    "ClearanceUse": ".lazy_clearance",
    "PlannerOptions": ".plan",
    "plan_grasp": ".plan",
    "GraspPlanner": ".plan",
    "NLPOptions": ".nlp",
    "Tolerances": ".verification",
    "VerificationReport": ".verification",
    "plan_pick": ".pick",
    "PickPlan": ".pick",
    "PickParameters": ".pick",
    "Stage": ".pick",
    "load_pick": ".pick",
    "show_plan": ".viz.scene",
    "show_check": ".viz.scene",
    "ViewerServer": ".viz.server",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

__all__ = [
    "Box",
    "Candidate",
    "CandidateOutcome",
    "ClearanceUse",
    "DirectionParameters",
    "Fcgc2dReport",
    "FcgcReport",
    "GraspPlan",
    "GraspPlanner",
    "GraspProblem",
    "InputError",
    "MarginDetails",
    "NLPOptions",
    "Obstacles",
    "PickParameters",
    "PickPlan",
    "PlanStatus",
    "PlannerError",
    "PlannerOptions",
    "RobotError",
    "RobotModel",
    "RobotSetup",
    "SolverError",
    "Stage",
    "Tolerances",
    "VerificationError",
    "VerificationReport",
    "ViewerServer",
    "__version__",
    "available_problems",
    "available_robots",
    "check_fcgc",
    "check_fcgc_2d",
    "closure_margin",
    "closure_margin_details",
    "load_pick",
    "load_problem",
    "load_robot",
    "plan_grasp",
    "plan_pick",
    "required_friction",
    "show_check",
    "show_plan",
]
