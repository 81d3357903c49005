"""palmgrasp: force-closure grasps of large objects with two flat palms on two robot arms.

The theory is Caraza and Yun, "Force-Closure Grasps With Two Palms" (U. Pennsylvania,
1991), with the corrections listed in the project's ERRATA. Poses are 4x4 homogeneous
matrices (see :mod:`planner.transforms`).
"""

import logging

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
    "load_plan": ".grasp_plan",
    "PlanStatus": ".grasp_plan",
    "Candidate": ".candidates",
    "CandidateOutcome": ".candidates",
    "ClearanceUse": ".lazy_clearance",
    "PlannerOptions": ".plan",
    "plan_grasp": ".plan",
    "GraspPlanner": ".plan",
    "NLPOptions": ".nlp",
    "Stall": ".nlp",
    "Tolerances": ".verification",
    "VerificationReport": ".verification",
    "plan_pick": ".pick",
    "PickPlan": ".pick",
    "PickParameters": ".pick",
    "Stage": ".pick",
    "load_pick": ".pick",
    "show_plan": ".viz.scene",
    "show_check": ".viz.scene",
    "show_setup": ".viz.scene",
    "save_plan_html": ".viz.scene",
    "ViewerServer": ".viz.server",
    "ContactModel": ".load",
    "LoadAnalysis": ".load",
    "LoadStatus": ".load",
    "analyze_load": ".load",
    "plan_many": ".batch",
    "BatchError": ".batch",
    "graspability_map": ".graspability",
    "GraspabilityMap": ".graspability",
    "MapGrid": ".graspability",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__version__ = "0.1.0"

# A library logs, the application decides where it goes (the CLI: planner.cli.configure_logging).
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "BatchError",
    "Box",
    "Candidate",
    "CandidateOutcome",
    "ClearanceUse",
    "ContactModel",
    "DirectionParameters",
    "Fcgc2dReport",
    "FcgcReport",
    "GraspPlan",
    "GraspPlanner",
    "GraspProblem",
    "GraspabilityMap",
    "InputError",
    "LoadAnalysis",
    "LoadStatus",
    "MapGrid",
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
    "Stall",
    "Tolerances",
    "VerificationError",
    "VerificationReport",
    "ViewerServer",
    "__version__",
    "analyze_load",
    "available_problems",
    "available_robots",
    "check_fcgc",
    "check_fcgc_2d",
    "closure_margin",
    "closure_margin_details",
    "graspability_map",
    "load_pick",
    "load_plan",
    "load_problem",
    "load_robot",
    "plan_grasp",
    "plan_many",
    "plan_pick",
    "required_friction",
    "save_plan_html",
    "show_check",
    "show_plan",
    "show_setup",
]
