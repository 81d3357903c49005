"""Joint torques of both arms holding the object: ``tau = g(q) + sum_i J_i^T w_i`` (pinocchio).

``w_i = (f_i, m_i)`` is the wrench palm ``i`` exerts on the object, about the palm centre,
world axes; the object pushes back with ``-w_i``, and the arm is in static equilibrium
when its motors supply ``tau = g(q) - J_i^T (-w_i)``. ``J_i`` is the 6 x nv Jacobian of the
palm frame in pinocchio's ``LOCAL_WORLD_ALIGNED`` convention (origin velocity and angular
velocity, world axes), so ``J_i^T w_i`` is the virtual work of that wrench. ``g(q)`` is
``pinocchio.computeGeneralizedGravity`` of the reduced model (the URDF's link inertias,
the locked joints' links included; the palm disks add no mass). Gravity is the model's,
``-9.81 m/s^2`` along the setup's world ``z``.

The URDF effort limits (``model.effortLimit``) bound ``|tau_j|``; a limit of 0 or inf
means the URDF gives none, and the joint is left unbounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .solver_process import joint_torques

__all__ = ["ArmStatics", "arm_statics"]


@dataclass(frozen=True)
class ArmStatics:
    """The static terms of one posture: gravity torques, palm Jacobians, effort limits.

    Attributes:
        joint_names: Names of the joint-vector entries (``robot.joint_names``, theta order).
        gravity: (nv,) ``g(q)`` [N m] / [N].
        jacobians: Per arm, the (6, nv) palm Jacobian (``LOCAL_WORLD_ALIGNED``).
        effort: (nv,) URDF effort limits [N m] / [N]; ``inf`` where the URDF gives none.
        palm_joints: Per arm, (nv,) True where the joint moves the arm's palm (``robot.palm_joints``: its Jacobian's
            non-zero columns).
    """

    joint_names: tuple[str, ...]
    gravity: np.ndarray
    jacobians: dict[str, np.ndarray]
    effort: np.ndarray
    palm_joints: dict[str, np.ndarray]

    def torques(self, wrenches: dict[str, np.ndarray]) -> np.ndarray:
        """(nv,) joint torques holding the palms' wrenches ``{arm: (f, m)}`` on the object."""
        return joint_torques(self.gravity, [self.jacobians[arm] for arm in wrenches],
                             [np.asarray(w, dtype=float) for w in wrenches.values()])

    def use(self, tau: np.ndarray) -> np.ndarray:
        """(nv,) ``|tau_j| / limit_j`` (0 for unlimited joints)."""
        return np.abs(tau) / self.effort

    def limited(self) -> np.ndarray:
        """Indices of the joints that have an effort limit."""
        return np.flatnonzero(np.isfinite(self.effort))


def arm_statics(robot, theta: np.ndarray) -> ArmStatics:
    """The static terms of ``robot`` (a :class:`~planner.robot_model.RobotModel`) at ``theta``.

    Computed in the calling thread's pinocchio workspace (``robot.thread_data()``), with the robot's names and
    effort limits (``robot.joint_names``, one per joint-vector entry: every arm joint has one degree of freedom;
    ``robot.effort_limits``, computed once). A new workspace and the names' walk over ``model.joints`` took 120 of
    the 225 us of a call on Baxter (a one-off timing).
    """
    model = robot.model
    data = robot.thread_data()
    q = robot.configuration(theta)
    gravity = pin.computeGeneralizedGravity(model, data, q).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jacobians = {arm: pin.getFrameJacobian(model, data, palm.frame_id, pin.LOCAL_WORLD_ALIGNED).copy()
                 for arm, palm in robot.palms.items()}
    return ArmStatics(joint_names=robot.joint_names, gravity=gravity, jacobians=jacobians,
                      effort=robot.effort_limits, palm_joints=robot.palm_joints)
