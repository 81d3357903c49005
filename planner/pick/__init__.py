"""Picks: from a verified grasp to timed joint trajectories a robot can execute.

A pick is made of named stages (:class:`Stage`), each a joint trajectory of both arms
(:class:`JointTrajectory`, ROS ``JointTrajectory`` fields): ``reach`` (start posture to the
pre-grasp, clear of everything), ``approach`` (both palms straight along their normals onto
the faces), ``squeeze`` (``squeeze_m`` further), ``lift`` (box and palms up by ``lift_m``, the
palm-to-box poses fixed), then ``hold`` (or ``place`` and ``retreat``). One concept per module:

- :mod:`planner.pick.stages`: the stages, the pick's parameters, the palm poses between stages;
- :mod:`planner.pick.cartesian`: straight palm motions by differential IK (exact CasADi Jacobians);
- :mod:`planner.pick.postures`: the grasp placed for a pick (a kinematic trajectory optimization);
- :mod:`planner.pick.straight`: the approach, squeeze and lift as joint paths;
- :mod:`planner.pick.motion`: the reach (straight, OMPL, or trajectory optimization);
- :mod:`planner.pick.timing`: toppra time parametrization within the joint limits;
- :mod:`planner.pick.trajectory`: the timed trajectory and its cubic interpolation;
- :mod:`planner.pick.collisions`: the collision checks and the step-bound proof between them;
- :mod:`planner.pick.verification`: the independent verification of a whole pick;
- :mod:`planner.pick.pick_plan`: the result, :class:`PickPlan`, and the saved file;
- :mod:`planner.pick.planner`: the pipeline, :class:`PickPlanner`.

:func:`plan_pick` is the friendly entry (like :func:`planner.plan_grasp`);
:meth:`planner.GraspPlanner.plan_pick` plans with a planner you hold.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from .motion import ReachEngine, ReachOptions
from .pick_plan import PickPlan, PickStatus, SavedPick, StagePlan, load_pick
from .planner import PickOptions, PickPlanner, pick_planner
from .stages import PickParameters, Stage
from .trajectory import JointTrajectory
from .verification import PickTolerances, PickVerification, StageReport, verify_pick

__all__ = [
    "JointTrajectory",
    "PickOptions",
    "PickParameters",
    "PickPlan",
    "PickPlanner",
    "PickStatus",
    "PickTolerances",
    "PickVerification",
    "ReachEngine",
    "ReachOptions",
    "SavedPick",
    "Stage",
    "StagePlan",
    "StageReport",
    "load_pick",
    "pick_planner",
    "plan_pick",
    "verify_pick",
]


def plan_pick(box, robot: str | os.PathLike | Any = "baxter", mu: float = 0.5, palm_radius: float = 0.06, *,
              faces: Sequence[str] | Mapping[str, str] | None = None, q_start: Mapping[str, Any] | None = None,
              face_inset_m: float | None = None, obstacles=None, options=None, pick_options: PickOptions | None = None,
              **parameters: Any) -> PickPlan:
    """Plan a verified pick of ``box``: the arguments of :func:`planner.plan_grasp`, then the pick's.

    Args:
        box, robot, mu, palm_radius, faces, face_inset_m, obstacles, options: As for
            :func:`planner.plan_grasp` (the grasp planner comes from the same small cache).
        q_start: The start posture ``{arm: joint vector}`` (default: the robot's home posture;
            NOT the grasp's seed).
        pick_options: Options of the pick planner (reach engine, verification sampling).
        **parameters: :class:`PickParameters` fields: ``standoff_m=0.08``, ``min_standoff_m``,
            ``squeeze_m=0.005``, ``lift_m=0.10``, ``retreat=False``, ``hold_s=1.0``.

    Returns:
        The :class:`PickPlan`; check ``plan.success`` (or call ``plan.raise_for_failure()``).

    Raises:
        InputError: A bad box, mu, palm radius, faces, start posture or pick parameter.
        RobotError: Unknown or malformed robot setup.
    """
    from ..plan import _cached_planner  # the planners plan_grasp caches, shared
    from ..problem import GraspProblem

    params = PickParameters(**parameters)
    grasp_planner = _cached_planner(robot, options)
    problem = GraspProblem(box=box, mu=mu, palm_radius=palm_radius, face_inset_m=face_inset_m, obstacles=obstacles,
                           faces=faces)
    return pick_planner(grasp_planner, pick_options).plan(problem, q_start=q_start, params=params)
