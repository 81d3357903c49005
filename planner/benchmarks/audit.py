"""Independent audit of a claimed grasp: the benchmark's detector of false successes.

It re-verifies a posture without :mod:`planner.verification`, :mod:`planner.robot_model`
or the planner's box faces, from the plan's outputs and the setup file's data only:

- kinematics: one pinocchio model per arm built directly from the arm's URDF
  (``pinocchio.buildModelFromUrdf``); the joint targets (URDF names with the setup's
  copy prefix) and the setup's locked values fill its configuration, and the palm pose
  is ``T_world_base @ oMf[parent] @ T_parent_palm`` with the base placement and palm mount
  of the setup file (the plan's own ``palm_mounts``, when given, must match them);
- ``joints``: every arm joint of the setup has a finite target, within the URDF's limits
  (narrowed by the setup's overrides) to ``limit_tol_rad``;
- contact, from the box size and pose alone: per arm, the palm centre lies on its face's
  plane (``contact_tol_m``), the palm normal points along the face's inward normal
  (``normal_tol_rad``), the centre is at least the inset (the palm radius) inside the
  face edges (``contact_tol_m``); the two faces are opposite;
- ``margin``: the exact closure margin of the audited palm poses
  (:func:`planner.geometry.margin.closure_margin`) is > 0, and matches the claimed one to
  ``margin_tol_m``.

Collision freedom is not re-audited (the planner's verification checks it with coal).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..geometry.margin import closure_margin
from ..problem import GraspProblem
from ..robot_setup import RobotSetup, load_setup


@dataclass(frozen=True)
class AuditResult:
    """Verdict of :meth:`Auditor.audit`.

    Attributes:
        passed: Every audit check passed.
        failures: The names of the failed checks, with the measured value.
        margin: Exact closure margin [m] of the audited palm poses (None if the
            posture could not be evaluated).
        palm_poses: Audited ``T_world_palm`` per arm.
    """

    passed: bool
    failures: tuple[str, ...]
    margin: float | None
    palm_poses: dict[str, np.ndarray]


@dataclass(frozen=True)
class _Arm:
    name: str
    prefix: str
    model: pin.Model
    data: pin.Data
    T_world_base: np.ndarray
    parent_frame: int
    parent_name: str
    T_parent_palm: np.ndarray
    joints: tuple[str, ...]        # URDF names of the arm's joints
    fixed: dict[str, float]        # locked joints (URDF names) -> value
    lower: dict[str, float]
    upper: dict[str, float]


class Auditor:
    """Audits claimed grasps for one robot setup (the models are built once).

    Args:
        setup: A :class:`planner.robot_setup.RobotSetup` or a setup name / file.
        contact_tol_m: Plane and inside-face tolerance [m].
        normal_tol_rad: Normal alignment tolerance [rad].
        limit_tol_rad: Joint limit tolerance [rad].
        margin_tol_m: Accepted difference between the claimed and the audited margin [m].
    """

    def __init__(self, setup: RobotSetup | str, *, contact_tol_m: float = 1e-6, normal_tol_rad: float = 1e-6,
                 limit_tol_rad: float = 1e-6, margin_tol_m: float = 1e-6) -> None:
        self.setup = setup if isinstance(setup, RobotSetup) else load_setup(setup)
        self.contact_tol_m = contact_tol_m
        self.normal_tol_rad = normal_tol_rad
        self.limit_tol_rad = limit_tol_rad
        self.margin_tol_m = margin_tol_m
        self.arms = []
        for arm in self.setup.arms:
            model = pin.buildModelFromUrdf(str(arm.urdf.file))
            lower, upper = {}, {}
            for name in arm.joints:
                joint = model.joints[model.getJointId(name)]
                lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
                if name in arm.limits:
                    lo, hi = max(lo, arm.limits[name][0]), min(hi, arm.limits[name][1])
                lower[name], upper[name] = float(lo), float(hi)
            fixed = {**dict(self.setup.locked), **dict(arm.locked)}
            self.arms.append(_Arm(arm.name, arm.prefix, model, model.createData(), arm.T_world_base,
                                  model.getFrameId(arm.palm.parent), arm.palm.parent, arm.palm.T_parent_palm,
                                  tuple(arm.joints), fixed, lower, upper))

    def palm_poses(self, joint_targets: Mapping[str, float]) -> tuple[dict[str, np.ndarray], list[str]]:
        """Audited palm poses of ``joint_targets`` and the joint failures found on the way."""
        poses, failures = {}, []
        for arm in self.arms:
            q = pin.neutral(arm.model)
            for name, value in arm.fixed.items():
                q[arm.model.joints[arm.model.getJointId(name)].idx_q] = value
            for name in arm.joints:
                key = arm.prefix + name
                value = joint_targets.get(key)
                if value is None or not math.isfinite(value):
                    failures.append(f"joint_missing:{key}")
                    continue
                joint = arm.model.joints[arm.model.getJointId(name)]
                if joint.nq != 1:
                    failures.append(f"joint_unsupported:{key}")
                    continue
                excess = max(arm.lower[name] - value, value - arm.upper[name])
                if excess > self.limit_tol_rad:
                    failures.append(f"joint_limit:{key}={excess:.3g}")
                q[joint.idx_q] = value
            pin.framesForwardKinematics(arm.model, arm.data, q)
            poses[arm.name] = arm.T_world_base @ arm.data.oMf[arm.parent_frame].homogeneous @ arm.T_parent_palm
        return poses, failures

    def audit(self, joint_targets: Mapping[str, float], faces: Mapping[str, str], problem: GraspProblem,
              claimed_margin: float | None, palm_mounts: Mapping | None = None) -> AuditResult:
        """Audit one claimed grasp.

        Args:
            joint_targets: Joint name (URDF, with the setup's copy prefix) -> value [rad].
            faces: Arm name -> face name (``"+x"`` ... ``"-z"``).
            problem: The problem (box, mu, palm radius, face inset).
            claimed_margin: The margin the method reported [m].
            palm_mounts: The plan's palm mounts (``arm -> object with parent_frame and
                T_parent_palm``), checked against the setup file; None to skip.
        """
        # The contact radius: the problem's, else the palm's as the setup file gives it (one palm), read here
        # from the setup rather than from the planner's resolution of it.
        radius = problem.palm_radius
        if radius is None:
            radius = max(arm.palm.radius_m for arm in self.setup.arms)
        box = problem.box
        inset = radius if problem.face_inset_m is None else problem.face_inset_m
        poses, failures = self.palm_poses(joint_targets)
        if palm_mounts is not None:
            for arm in self.arms:
                mount = palm_mounts.get(arm.name)
                if (mount is None or mount.parent_frame != arm.prefix + arm.parent_name
                        or not np.allclose(mount.T_parent_palm, arm.T_parent_palm, atol=1e-12)):
                    failures.append(f"palm_mount:{arm.name}")
        names = [faces.get(arm.name, "") for arm in self.arms]
        if (any(len(n) != 2 or n[0] not in "+-" or n[1] not in "xyz" for n in names)
                or names[0][1] != names[1][1] or names[0][0] == names[1][0]):
            return AuditResult(False, (*failures, f"faces:{names}"), None, poses)
        R, centre, half = box.pose[:3, :3], box.pose[:3, 3], 0.5 * np.asarray(box.size)
        for arm, face in zip(self.arms, names, strict=True):
            k = "xyz".index(face[1])
            sign = 1.0 if face[0] == "+" else -1.0
            outward = sign * R[:, k]
            face_centre = centre + half[k] * outward
            T = poses[arm.name]
            d = T[:3, 3] - face_centre
            plane = abs(float(outward @ d))
            if plane > self.contact_tol_m:
                failures.append(f"contact_plane:{arm.name}={plane:.3g}")
            angle = math.atan2(float(np.linalg.norm(np.cross(-outward, T[:3, 2]))), float(-outward @ T[:3, 2]))
            if not angle <= self.normal_tol_rad:
                failures.append(f"normal:{arm.name}={angle:.3g}")
            for j in range(3):
                if j != k:
                    outside = abs(float(R[:, j] @ d)) - (half[j] - inset)
                    if outside > self.contact_tol_m:
                        failures.append(f"inside_face:{arm.name}={outside:.3g}")
        first, second = (poses[arm.name] for arm in self.arms)
        margin = float(closure_margin(first, second, radius, problem.mu))
        if not margin > 0.0:
            failures.append(f"margin_positive={margin:.3g}")
        if claimed_margin is None or not abs(claimed_margin - margin) <= self.margin_tol_m:
            failures.append(f"margin_agrees:claimed={claimed_margin}, audited={margin:.9g}")
        return AuditResult(not failures, tuple(failures), margin, poses)


def joint_targets_of(robot, theta: np.ndarray) -> dict[str, float]:
    """Joint name -> value of a planner joint vector ``theta`` of ``robot`` (a RobotModel).

    For the baselines, which return a joint vector: the names come from the pinocchio
    model's joints and their velocity indices, so a mistake here shows as an audit failure.
    """
    model = robot.model
    out = {}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nv == 1:
            out[model.names[jid]] = float(theta[joint.idx_v])
    return out
