"""Joint vectors as a user gives and reads them: a starting posture in, joint targets out.

Two small conventions live here, shared by the planner and the CLI:

- A starting posture ``q_start`` is a mapping ``{arm: joint vector}`` (each vector in the
  order of the arm's setup ``joints``); an arm left out starts at its rest posture.
  Errors name ``q_start`` (the argument the user wrote), never an internal name.
- A *continuous* joint (URDF ``type="continuous"``: a revolute joint without limits)
  has no preferred turn: its targets are reported wrapped into ``(-pi, pi]``, so a
  controller gets 0.1 rad rather than 6.383 rad for the same pose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .exceptions import InputError

if TYPE_CHECKING:
    from .robot_model import RobotModel

__all__ = ["CONTINUOUS_TYPES", "continuous_mask", "start_vector", "wrap_angle", "wrap_continuous"]

CONTINUOUS_TYPES = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
"""Pinocchio's joint types of URDF continuous joints (unbounded revolute joints)."""


def continuous_mask(robot: RobotModel) -> np.ndarray:
    """``(nv,)`` booleans: True where the joint vector's entry belongs to a continuous joint."""
    model = robot.model
    mask = np.zeros(model.nv, dtype=bool)
    for joint in model.joints[1:]:
        if joint.shortname() in CONTINUOUS_TYPES:
            mask[joint.idx_v] = True
    return mask


def wrap_angle(angle: Any) -> Any:
    """``angle`` [rad] wrapped into ``(-pi, pi]`` (scalars and arrays; ``pi`` stays ``pi``)."""
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2.0 * math.pi)


def wrap_continuous(robot: RobotModel, theta: Any) -> np.ndarray:
    """A copy of the joint vector ``theta`` with its continuous joints wrapped into ``(-pi, pi]``.

    The other entries are returned unchanged (bit for bit), and so is the robot's pose:
    a continuous joint's configuration is ``(cos, sin)`` of its angle.
    """
    theta = np.array(theta, dtype=float)
    mask = robot.continuous
    if mask.any():
        theta[mask] = wrap_angle(theta[mask])
    return theta


def start_vector(robot: RobotModel, q_start: Mapping[str, Any] | None, *,
                 limit_tolerance: float | None = None) -> np.ndarray | None:
    """The full joint vector of a starting posture ``{arm: joint vector}``; None for None.

    An arm that ``q_start`` leaves out starts at its rest posture.

    Args:
        robot: The robot.
        q_start: The posture, or None.
        limit_tolerance: If given, a value beyond its joint's limits by more than this
            [rad] / [m] is refused.

    Raises:
        InputError: ``q_start`` is not a mapping, names an arm the robot does not have,
            holds a vector of the wrong length or with non-finite values, or a value
            outside the joint limits (field ``q_start`` or ``q_start['<arm>']...``).
    """
    if q_start is None:
        return None
    if not isinstance(q_start, Mapping):
        raise InputError("q_start", f"expected a mapping {{arm: joint vector}} with arms among "
                                    f"{list(robot.arms)}, got {type(q_start).__name__}")
    unknown = [arm for arm in q_start if arm not in robot.arms]
    if unknown:
        raise InputError("q_start", f"unknown arm(s) {unknown}; this robot's arms are {list(robot.arms)}")
    full = {arm: q_start[arm] if arm in q_start else robot.rest[robot.arm_joint_indices[arm]] for arm in robot.arms}
    return robot.joint_vector(full, field="q_start", limit_tolerance=limit_tolerance)
