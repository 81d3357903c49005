"""Symbolic (CasADi) forward kinematics of pinocchio frames.

The PyPI ``pin`` wheel ships no ``pinocchio.casadi``, so the world pose of a frame is
built here as a CasADi SX expression by walking the pinocchio model, with the same
composition rule as pinocchio's ``forwardKinematics`` / ``updateFramePlacements``::

    oMi[j] = oMi[parents[j]] * jointPlacements[j] * M_j(theta_j)
    oMf    = oMi[frames[f].parentJoint] * frames[f].placement

where ``M_j`` is the joint's own motion (pinocchio's ``JointData.M``):

- revolute about the unit axis ``a`` by the angle ``theta`` [rad]: ``(R(a, theta), 0)``
  with ``R(a, theta) = I + sin(theta) [a]x + (1 - cos(theta)) [a]x^2`` (Rodrigues);
  the x/y/z cases are written out so that each costs a handful of products;
- continuous (unbounded) revolute: the same motion; pinocchio stores ``(cos, sin)``
  in ``q`` but the planner's joint vector ``theta`` holds the angle itself;
- prismatic along the unit axis ``a`` by ``theta`` [m]: ``(I, theta a)``;
- mimic (``JointModelMimic`` of a revolute or prismatic joint):
  ``M(scaling * theta_primary + offset)``.

Joint vector: ``theta`` has one coordinate per degree of freedom (length ``model.nv``,
ordered by ``idx_v``): an angle [rad] for revolute joints (continuous ones included),
a displacement [m] for prismatic joints. :func:`configuration_from_angles` and
:func:`angles_from_configuration` convert to and from pinocchio's ``q`` (length
``model.nq``).

Expressions are kept compact because IPOPT evaluates them and their derivatives many
times per solve: constant placements are folded into numbers (entries within
``1e-15`` of 0 or +-1 are snapped to exactly 0 or +-1, a change below 1e-15 that lets
CasADi drop the zero products), ``cos``/``sin`` are taken once per joint, joints
shared by several frames are computed once, and only the joints that support a
requested frame enter the expressions.

Poses are 4x4 homogeneous matrices ``T_world_frame`` (see :mod:`planner.transforms`);
"world" is the pinocchio model's universe frame. :func:`frame_jacobian_expressions` adds each
frame's geometric Jacobian, built from the joints' world axes and origins rather than by
differentiating the pose (the face IK's step uses it: :func:`planner.seeds.face_ik_step`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from .exceptions import InputError, RobotError
from .threads import symbolic
from .validation import as_vector, short_repr

__all__ = [
    "ConfigurationMap",
    "FrameExpressions",
    "FramePoseEvaluator",
    "angles_from_configuration",
    "build_frame_kinematics",
    "configuration_from_angles",
    "configuration_map",
    "frame_expressions",
    "frame_jacobian_expressions",
    "frame_pose_expressions",
    "joint_motion",
    "supported_joint_types",
]

# Values this close to 0 or +-1 in constant placements are treated as exactly 0 or +-1.
_SNAP_TOL = 1e-15

_ALIGNED_REVOLUTE = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_UNBOUNDED_ALIGNED = {"JointModelRUBX": 0, "JointModelRUBY": 1, "JointModelRUBZ": 2}
_ALIGNED_PRISMATIC = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}
_UNALIGNED_REVOLUTE = ("JointModelRevoluteUnaligned",)
_UNBOUNDED_UNALIGNED = ("JointModelRevoluteUnboundedUnaligned",)
_UNALIGNED_PRISMATIC = ("JointModelPrismaticUnaligned",)
_MIMIC = "JointModelMimic"


def supported_joint_types() -> tuple[str, ...]:
    """Pinocchio joint type names (``JointModel.shortname()``) this module supports."""
    return (
        *_ALIGNED_REVOLUTE, *_UNALIGNED_REVOLUTE, *_UNBOUNDED_ALIGNED, *_UNBOUNDED_UNALIGNED,
        *_ALIGNED_PRISMATIC, *_UNALIGNED_PRISMATIC, _MIMIC,
    )


# --------------------------------------------------------------------------------------
# Joint motions


@dataclass(frozen=True)
class _JointMotion:
    """How one joint moves: ``kind`` is "revolute" or "prismatic".

    Attributes:
        kind: "revolute" (rotation about ``axis``) or "prismatic" (translation along it).
        axis: Unit axis in the joint frame (3,).
        axis_index: 0/1/2 when the axis is +x/+y/+z exactly (fast path), else None.
        v_index: Index in ``theta`` of the coordinate driving the joint.
        scaling: Joint coordinate = ``scaling * theta[v_index] + offset`` (mimic joints).
        offset: See ``scaling`` [rad] or [m].
    """

    kind: str
    axis: np.ndarray
    axis_index: int | None
    v_index: int
    scaling: float = 1.0
    offset: float = 0.0


def _unit_axis(index: int) -> np.ndarray:
    axis = np.zeros(3)
    axis[index] = 1.0
    return axis


def _joint_label(model: pin.Model, joint_id: int) -> str:
    return f"joint {model.names[joint_id]!r} (id {joint_id}, type {model.joints[joint_id].shortname()})"


def _unsupported(model: pin.Model, joint_id: int, why: str = "") -> RobotError:
    extra = f" ({why})" if why else ""
    return RobotError(
        f"{_joint_label(model, joint_id)} is not supported by the symbolic kinematics{extra}; "
        f"supported joint types: {', '.join(supported_joint_types())}"
    )


def _motion_subspace_axis(model: pin.Model, joint_id: int, angular: bool) -> np.ndarray:
    """Axis of a 1-DOF joint read from its motion subspace ``S = (linear, angular)``."""
    joint = model.joints[joint_id]
    data = joint.createData()
    joint.calc(data, pin.neutral(model))  # calc reads q at the joint's idx_q: pass the full q
    S = np.asarray(data.S, dtype=float).reshape(6)
    return S[3:] if angular else S[:3]


def _mimic_motion(model: pin.Model, joint_id: int) -> _JointMotion:
    """Identify a mimic joint's motion by probing pinocchio's own ``calc``."""
    mimic = model.joints[joint_id].extract()
    # A mimic joint owns no coordinates: its idx_q/idx_v are those of its primary joint.
    primary = next(model.joints[j] for j in range(1, model.njoints)
                   if model.joints[j].nv > 0 and model.joints[j].idx_v == mimic.idx_v)
    if primary.nq != 1 or primary.nv != 1:
        raise _unsupported(model, joint_id, "it mimics a joint that is not a 1-DOF bounded joint")
    scaling, offset = float(mimic.scaling), float(mimic.offset)
    if scaling == 0.0:
        raise _unsupported(model, joint_id, "its scaling is 0")
    # M(q_primary) = exp(S (scaling q_primary + offset)), so M(0)^-1 M(h) = exp(S scaling h).
    h = 0.5 / max(1.0, abs(scaling))
    data = mimic.createData()
    q = pin.neutral(model)
    q[primary.idx_q] = 0.0
    mimic.calc(data, q)
    M0 = pin.SE3(data.M)
    q[primary.idx_q] = h
    mimic.calc(data, q)
    twist = pin.log6(M0.inverse() * data.M).vector / (scaling * h)  # (linear, angular)
    linear, angular = twist[:3], twist[3:]
    if abs(np.linalg.norm(angular) - 1.0) < 1e-9 and np.linalg.norm(linear) < 1e-9:
        kind, axis = "revolute", angular / np.linalg.norm(angular)
    elif abs(np.linalg.norm(linear) - 1.0) < 1e-9 and np.linalg.norm(angular) < 1e-9:
        kind, axis = "prismatic", linear / np.linalg.norm(linear)
    else:
        raise _unsupported(model, joint_id, "it mimics a joint that is neither revolute nor prismatic")
    return _JointMotion(kind, axis, None, int(primary.idx_v), scaling, offset)


def joint_motion(model: pin.Model, joint_id: int) -> _JointMotion:
    """How joint ``joint_id`` moves (kind, unit axis, coordinate).

    Raises:
        RobotError: The joint's type is unsupported, or its axis is not a unit vector
            (e.g. a URDF ``<axis xyz="0 0 0"/>``); the message names the joint.
    """
    joint = model.joints[joint_id]
    name = joint.shortname()
    v = int(joint.idx_v)
    if name in _ALIGNED_REVOLUTE:
        i = _ALIGNED_REVOLUTE[name]
        return _JointMotion("revolute", _unit_axis(i), i, v)
    if name in _UNBOUNDED_ALIGNED:
        i = _UNBOUNDED_ALIGNED[name]
        return _JointMotion("revolute", _unit_axis(i), i, v)
    if name in _ALIGNED_PRISMATIC:
        i = _ALIGNED_PRISMATIC[name]
        return _JointMotion("prismatic", _unit_axis(i), i, v)
    if name in _UNALIGNED_REVOLUTE or name in _UNBOUNDED_UNALIGNED or name in _UNALIGNED_PRISMATIC:
        kind = "prismatic" if name in _UNALIGNED_PRISMATIC else "revolute"
        concrete = joint.extract()
        if hasattr(concrete, "axis"):
            axis = np.asarray(concrete.axis, dtype=float).reshape(3)
        else:  # RevoluteUnboundedUnaligned does not expose .axis in the Python bindings
            axis = _motion_subspace_axis(model, joint_id, angular=(kind == "revolute"))
        norm = np.linalg.norm(axis)
        if not np.isfinite(norm) or abs(norm - 1.0) > 1e-9:
            raise _unsupported(model, joint_id, f"its axis {axis.tolist()} is not a unit vector")
        return _JointMotion(kind, axis / norm, None, v)
    if name == _MIMIC:
        return _mimic_motion(model, joint_id)
    raise _unsupported(model, joint_id)


# --------------------------------------------------------------------------------------
# Configuration <-> joint vector


def _configuration_joints(model: pin.Model) -> list[tuple[int, bool]]:
    """(joint id, is_unbounded) for every joint owning configuration coordinates."""
    joints = []
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if joint.nq == 0 and joint.shortname() == _MIMIC:
            continue
        name = joint.shortname()
        if name not in supported_joint_types():
            raise _unsupported(model, joint_id)
        joints.append((joint_id, name in _UNBOUNDED_ALIGNED or name in _UNBOUNDED_UNALIGNED))
    return joints


@dataclass(frozen=True)
class ConfigurationMap:
    """Where each joint vector coordinate goes in pinocchio's configuration (:func:`configuration_map`):
    ``q[copy_q] = theta[copy_v]``; each continuous joint ``k`` takes ``(cos, sin)`` of ``theta[turn_v[k]]``
    at ``q[turn_q[k]], q[turn_q[k] + 1]``."""

    nv: int
    nq: int
    copy_v: np.ndarray
    copy_q: np.ndarray
    turn_v: tuple[int, ...]
    turn_q: tuple[int, ...]

    def configuration(self, theta) -> np.ndarray:
        """:func:`configuration_from_angles` of ``theta``, without reading the model's joints again."""
        theta = as_vector(theta, self.nv, "theta")
        q = np.empty(self.nq)
        q[self.copy_q] = theta[self.copy_v]
        for v, i in zip(self.turn_v, self.turn_q, strict=True):  # scalar cos/sin, joint by joint
            q[i] = np.cos(theta[v])
            q[i + 1] = np.sin(theta[v])
        return q


def configuration_map(model: pin.Model) -> ConfigurationMap:
    """The joint vector -> configuration map of ``model`` (:class:`ConfigurationMap`), for repeated conversions.

    Raises:
        RobotError: The model has a joint type this module does not support.
    """
    copy_v, copy_q, turn_v, turn_q = [], [], [], []
    for joint_id, unbounded in _configuration_joints(model):
        joint = model.joints[joint_id]
        (turn_v if unbounded else copy_v).append(int(joint.idx_v))
        (turn_q if unbounded else copy_q).append(int(joint.idx_q))
    return ConfigurationMap(int(model.nv), int(model.nq), np.array(copy_v, dtype=int), np.array(copy_q, dtype=int),
                            tuple(turn_v), tuple(turn_q))


def configuration_from_angles(model: pin.Model, theta) -> np.ndarray:
    """Pinocchio configuration ``q`` (``model.nq``) of the joint vector ``theta`` (``model.nv``).

    Continuous (unbounded) revolute joints take ``(cos(theta_j), sin(theta_j))``; all
    other supported joints take ``theta_j`` unchanged. Equal to
    ``pin.integrate(model, pin.neutral(model), theta)`` for the supported joint types.

    Args:
        model: The pinocchio model.
        theta: Joint vector, one coordinate per DOF ([rad] revolute, [m] prismatic).

    Returns:
        The configuration vector ``q``.

    Raises:
        InputError: ``theta`` has the wrong length or non-finite values.
        RobotError: The model has a joint type this module does not support.
    """
    theta = as_vector(theta, model.nv, "theta")  # (before the model's joints are read, as the errors promise)
    return configuration_map(model).configuration(theta)


def angles_from_configuration(model: pin.Model, q) -> np.ndarray:
    """Joint vector ``theta`` (``model.nv``) of a pinocchio configuration ``q`` (``model.nq``).

    The inverse of :func:`configuration_from_angles`: continuous joints give
    ``atan2(sin, cos)`` in (-pi, pi] [rad] (the ``(cos, sin)`` pair need not be
    normalized), other joints are copied.

    Args:
        model: The pinocchio model.
        q: Configuration vector.

    Returns:
        The joint vector ``theta``.

    Raises:
        InputError: ``q`` has the wrong length, non-finite values, or a continuous
            joint's ``(cos, sin)`` pair is (0, 0).
        RobotError: The model has a joint type this module does not support.
    """
    q = as_vector(q, model.nq, "q")
    theta = np.empty(model.nv)
    for joint_id, unbounded in _configuration_joints(model):
        joint = model.joints[joint_id]
        if unbounded:
            c, s = q[joint.idx_q], q[joint.idx_q + 1]
            if c == 0.0 and s == 0.0:
                raise InputError("q", f"continuous joint {model.names[joint_id]!r} has (cos, sin) = (0, 0)")
            theta[joint.idx_v] = np.arctan2(s, c)
        else:
            theta[joint.idx_v] = q[joint.idx_q]
    return theta


# --------------------------------------------------------------------------------------
# Symbolic composition
#
# A pose is a pair (R, p): R a list of three columns and p one column, each a casadi SX
# 3x1 (entries may be constant). Working column-wise keeps the aligned-axis motions to
# two linear combinations of columns.


def _snap(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    for target in (0.0, 1.0, -1.0):
        x[np.abs(x - target) < _SNAP_TOL] = target
    return x


def _constant_pose(M: pin.SE3) -> tuple[list[ca.SX], ca.SX]:
    R = _snap(M.rotation)
    p = _snap(M.translation)
    return [ca.SX(R[:, k]) for k in range(3)], ca.SX(p)


def _compose_constant(pose: tuple[list[ca.SX], ca.SX], M: pin.SE3) -> tuple[list[ca.SX], ca.SX]:
    """``pose * M`` for a constant SE3 ``M`` (products with exact zeros vanish)."""
    R, p = pose
    Rc = _snap(M.rotation)
    pc = _snap(M.translation)

    def combine(coeffs: np.ndarray, start: ca.SX | None = None) -> ca.SX:
        out = start
        for k in range(3):
            c = float(coeffs[k])
            if c == 0.0:
                continue
            term = R[k] if c == 1.0 else (-R[k] if c == -1.0 else c * R[k])
            out = term if out is None else out + term
        return ca.SX.zeros(3, 1) if out is None else out

    return [combine(Rc[:, k]) for k in range(3)], combine(pc, p)


def _compose_motion(pose, motion: _JointMotion, q: ca.SX, trig: tuple[ca.SX, ca.SX] | None):
    """``pose * M_joint(q)``; ``trig`` = (cos q, sin q) for revolute joints."""
    R, p = pose
    if motion.kind == "prismatic":
        a = motion.axis
        if motion.axis_index is not None:
            return R, p + q * R[motion.axis_index]
        offset = sum((float(a[k]) * R[k] for k in range(3) if a[k] != 0.0), ca.SX.zeros(3, 1))
        return R, p + q * offset
    c, s = trig
    if motion.axis_index is not None:
        # Columns of R * Rot_axis(q): the axis column stays, the other two rotate.
        i = motion.axis_index
        j, k = (i + 1) % 3, (i + 2) % 3
        new = list(R)
        new[j] = c * R[j] + s * R[k]
        new[k] = c * R[k] - s * R[j]
        return new, p
    # Rodrigues: Rot(a, q) = I + s K + (1 - c) K^2, K = [a]x, so each column of the product
    # is R e_m + s (R K e_m) + (1 - c) (R K^2 e_m) with constant coefficient matrices.
    a = motion.axis
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    K2 = _snap(K @ K)
    K = _snap(K)
    one_minus_c = 1.0 - c
    new = []
    for m in range(3):
        col = R[m]
        lin = sum((float(K[n, m]) * R[n] for n in range(3) if K[n, m] != 0.0), ca.SX.zeros(3, 1))
        quad = sum((float(K2[n, m]) * R[n] for n in range(3) if K2[n, m] != 0.0), ca.SX.zeros(3, 1))
        new.append(col + s * lin + one_minus_c * quad)
    return new, p


def _check_frame_ids(model: pin.Model, frame_ids: Sequence[int]) -> list[int]:
    ids = []
    for fid in frame_ids:
        valid = isinstance(fid, int | np.integer) and not isinstance(fid, bool)
        if not valid or not 0 <= int(fid) < model.nframes:
            raise RobotError(
                f"frame id {fid!r} is not a frame of model {model.name!r} (valid ids: 0..{model.nframes - 1})"
            )
        ids.append(int(fid))
    if not ids:
        raise RobotError("no frame ids given: build_frame_kinematics needs at least one frame")
    return ids


class _Chain:
    """The world poses of a model's joint frames as SX expressions of ``theta``, each built once
    when first asked for (with its parents), ``cos``/``sin`` once per joint coordinate; and, per
    moving joint, its world axis and origin (what a geometric Jacobian column needs)."""

    def __init__(self, model: pin.Model, theta: ca.SX) -> None:
        self.model, self.theta = model, theta
        self._trig: dict[tuple[int, float, float], tuple[ca.SX, ca.SX]] = {}
        self._poses: dict[int, tuple[list[ca.SX], ca.SX]] = {}
        self.axes: dict[int, tuple[_JointMotion, ca.SX, ca.SX]] = {}
        """Joint id -> (its motion, world unit axis, world origin), for the joints built so far."""

    def joint_pose(self, joint_id: int) -> tuple[list[ca.SX], ca.SX]:
        if joint_id in self._poses:
            return self._poses[joint_id]
        model = self.model
        if joint_id == 0:
            pose = _constant_pose(pin.SE3.Identity())
        else:
            motion = joint_motion(model, joint_id)  # raises for unsupported joints first
            parent = self.joint_pose(int(model.parents[joint_id]))
            pose = _compose_constant(parent, model.jointPlacements[joint_id])
            R, origin = pose
            axis = (R[motion.axis_index] if motion.axis_index is not None else  # its motion leaves it in place
                    sum((float(motion.axis[k]) * R[k] for k in range(3) if motion.axis[k] != 0.0), ca.SX.zeros(3, 1)))
            self.axes[joint_id] = (motion, axis, origin)
            qj = self.theta[motion.v_index]
            if motion.scaling != 1.0 or motion.offset != 0.0:
                qj = motion.scaling * qj + motion.offset
            key = (motion.v_index, motion.scaling, motion.offset)
            cs = None
            if motion.kind == "revolute":
                if key not in self._trig:
                    self._trig[key] = (ca.cos(qj), ca.sin(qj))
                cs = self._trig[key]
            pose = _compose_motion(pose, motion, qj, cs)
        self._poses[joint_id] = pose
        return pose

    def frame_pose(self, frame_id: int) -> tuple[list[ca.SX], ca.SX]:
        """The frame's world rotation columns and position."""
        frame = self.model.frames[frame_id]
        return _compose_constant(self.joint_pose(int(frame.parentJoint)), frame.placement)


def _homogeneous(R: list[ca.SX], p: ca.SX) -> ca.SX:
    T = ca.SX.zeros(4, 4)
    for k in range(3):
        T[0:3, k] = R[k]
    T[0:3, 3] = p
    T[3, 3] = 1.0
    return T


def _check_theta(model: pin.Model, theta) -> None:
    if not isinstance(theta, ca.SX) or theta.shape != (model.nv, 1):
        shape = getattr(theta, "shape", None)
        raise InputError("theta", f"expected a casadi SX of shape ({model.nv}, 1), "
                                  f"got {type(theta).__name__} of shape {shape}")


def frame_pose_expressions(model: pin.Model, frame_ids: Sequence[int], theta: ca.SX) -> list[ca.SX]:
    """World poses of frames as CasADi SX expressions of a given symbolic joint vector.

    For embedding the kinematics directly into a larger SX expression graph (an NLP).

    Args:
        model: The pinocchio model.
        frame_ids: Pinocchio frame indices (``model.getFrameId(name)``).
        theta: SX column of length ``model.nv`` (joint vector, see module docstring).

    Returns:
        One 4x4 SX ``T_world_frame`` per frame id, in order.

    Raises:
        RobotError: A frame id is out of range, or a joint supporting one of the frames
            has an unsupported type (the message names the joint and its type).
        InputError: ``theta`` is not an SX column of length ``model.nv``.
    """
    _check_theta(model, theta)
    ids = _check_frame_ids(model, frame_ids)
    chain = _Chain(model, theta)
    return [_homogeneous(*chain.frame_pose(fid)) for fid in ids]


def frame_jacobian_expressions(model: pin.Model, frame_ids: Sequence[int],
                               theta: ca.SX) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """World poses of frames with their geometric Jacobians, as CasADi SX expressions of ``theta``.

    The Jacobian is built from the joints' world axes and origins, not by differentiating the
    pose: column ``v`` of a frame at position ``p`` sums, over the joints on its chain driven by
    coordinate ``v`` (a mimic joint with its scaling ``s``), ``s (a x (p - o), a)`` for a revolute
    joint of world axis ``a`` and origin ``o`` and ``s (a, 0)`` for a prismatic one: pinocchio's
    ``LOCAL_WORLD_ALIGNED`` frame Jacobian (linear, angular). The derivative of a frame axis ``u``
    (a rotation column) is then ``w x u`` column by column. About 40 % fewer SX instructions than
    ``ca.jacobian`` of the pose on Baxter's palms (985 against 2334 with the poses), the same
    values to rounding (``tests/test_kinematics.py``).

    Returns:
        Per frame id, in order: ``(T, J_linear, J_angular)``: the 4x4 ``T_world_frame`` (the
        expressions :func:`frame_pose_expressions` builds) and two 3 x nv SX matrices.

    Raises:
        As :func:`frame_pose_expressions`.
    """
    return [(frame.pose(), frame.J_linear, frame.J_angular) for frame in frame_expressions(model, frame_ids, theta)]


def _columns(chain: _Chain, fid: int) -> tuple[list[ca.SX], ca.SX, list[ca.SX], list[ca.SX], list[int]]:
    """A frame's world rotation columns and position, its Jacobian's linear and angular columns (one 3-vector
    per coordinate) and the joints of its chain, base first."""
    model = chain.model
    R, p = chain.frame_pose(fid)
    linear = [ca.SX.zeros(3, 1) for _ in range(model.nv)]
    angular = [ca.SX.zeros(3, 1) for _ in range(model.nv)]
    joints = []
    joint = int(model.frames[fid].parentJoint)
    while joint != 0:
        joints.append(joint)
        motion, axis, origin = chain.axes[joint]
        if motion.kind == "revolute":
            v, w = ca.cross(axis, p - origin), axis
        else:
            v, w = axis, None
        if motion.scaling != 1.0:
            v, w = motion.scaling * v, None if w is None else motion.scaling * w
        linear[motion.v_index] = linear[motion.v_index] + v
        if w is not None:
            angular[motion.v_index] = angular[motion.v_index] + w
        joint = int(model.parents[joint])
    return R, p, linear, angular, joints[::-1]


@dataclass(frozen=True)
class FrameExpressions:
    """A frame's world pose, geometric Jacobian and second-order kinematics as SX expressions of ``theta``
    (:func:`frame_expressions`).

    Attributes:
        R: The world rotation's columns (the frame's x, y and z axes), three 3 x 1 SX.
        p: The frame origin's world position, 3 x 1.
        J_linear: ``dp/dtheta``, 3 x nv (pinocchio's ``LOCAL_WORLD_ALIGNED`` linear part).
        J_angular: The angular velocity's Jacobian, 3 x nv.
    """

    R: tuple[ca.SX, ca.SX, ca.SX]
    p: ca.SX
    J_linear: ca.SX
    J_angular: ca.SX
    _angular: tuple[ca.SX, ...]
    _joints: tuple[tuple[_JointMotion, ca.SX, ca.SX], ...]

    def pose(self) -> ca.SX:
        """The 4x4 ``T_world_frame`` (the expressions :func:`frame_pose_expressions` builds)."""
        return _homogeneous(list(self.R), self.p)

    def axis_jacobian(self, k: int) -> ca.SX:
        """``dR[k]/dtheta`` (3 x nv): column ``v`` is ``w_v x R[k]``, ``w_v`` the angular Jacobian's column."""
        return ca.horzcat(*(ca.cross(w, self.R[k]) for w in self._angular))

    def weighted_hessian(self, g_p: ca.SX, g_R: Sequence[ca.SX]) -> ca.SX:
        """The Hessian in ``theta`` (nv x nv) of ``g_p . p + sum_k g_R[k] . R[k]``, the weights held constant.

        For joints ``i`` and ``j`` of the frame's chain, ``i`` at or before ``j`` (nearer the base), of world
        axes ``a`` and origins ``o``: a revolute ``j`` moves the position by ``a_j x (p - o_j)`` and an axis
        ``u`` by ``a_j x u``, and a revolute ``i`` turns all of those, so (Jacobi's identity)::

            d2p/di dj = a_i x (a_j x (p - o_j)),   d2u/di dj = a_i x (a_j x u)
            g . (a_i x w) = a_i . (w x g)

        so entry ``(i, j)`` is ``a_i . V_j`` with ``V_j = (a_j x (p - o_j)) x g_p + sum_k (a_j x R[k]) x g_R[k]``.
        A prismatic ``j`` (along ``a_j``) gives ``V_j = a_j x g_p``; a prismatic ``i`` translates what follows it
        and contributes nothing. Mimic joints enter with their scalings, summed onto their coordinates.
        """
        nv = self.J_linear.shape[1]
        H = ca.SX(nv, nv)
        V = []
        for motion, axis, origin in self._joints:
            if motion.kind == "revolute":
                v = ca.cross(ca.cross(axis, self.p - origin), g_p)
                for k in range(3):
                    v = v + ca.cross(ca.cross(axis, self.R[k]), g_R[k])
            else:
                v = ca.cross(axis, g_p)
            V.append(v)
        for i, (mi, ai, _) in enumerate(self._joints):
            if mi.kind != "revolute":
                continue
            for j in range(i, len(self._joints)):
                mj = self._joints[j][0]
                h = mi.scaling * mj.scaling * ca.dot(ai, V[j])
                H[mi.v_index, mj.v_index] += h
                if j != i:
                    H[mj.v_index, mi.v_index] += h
        return H


def frame_expressions(model: pin.Model, frame_ids: Sequence[int], theta: ca.SX) -> list[FrameExpressions]:
    """Frames' world poses, geometric Jacobians and second-order kinematics as SX expressions of ``theta``.

    The poses and Jacobians are those of :func:`frame_jacobian_expressions`; the second order comes from
    :meth:`FrameExpressions.weighted_hessian`, the Hessian of a weighted sum of a frame's position and axes
    written from the joints' axes and origins (what an exact Hessian of a Lagrangian in the frames' poses
    needs: :mod:`planner.grasp_rows`). Structurally zero Jacobian columns (joints off the frame's chain) are
    constant zeros.

    Raises:
        As :func:`frame_pose_expressions`.
    """
    _check_theta(model, theta)
    ids = _check_frame_ids(model, frame_ids)
    chain = _Chain(model, theta)
    out = []
    for fid in ids:
        R, p, linear, angular, joints = _columns(chain, fid)
        out.append(FrameExpressions(tuple(R), p, ca.horzcat(*linear), ca.horzcat(*angular), tuple(angular),
                                    tuple(chain.axes[j] for j in joints)))
    return out


@symbolic
def build_frame_kinematics(model: pin.Model, frame_ids: Sequence[int], *,
                           name: str = "frame_kinematics") -> ca.Function:
    """CasADi Function from the joint vector to the world poses of the given frames.

    Build it once per model and frame set (it costs milliseconds) and reuse it. It can be
    evaluated numerically (``f(theta)``, or faster with :class:`FramePoseEvaluator`) or
    called symbolically with SX/MX arguments inside an NLP.

    Args:
        model: The pinocchio model.
        frame_ids: Pinocchio frame indices; output ``T_k`` is the pose of ``frame_ids[k]``.
        name: Name of the Function.

    Returns:
        SX Function with input ``"theta"`` (``model.nv`` x 1) and outputs ``"T_0"``,
        ``"T_1"``, ... each a 4x4 homogeneous ``T_world_frame``.

    Raises:
        RobotError: A frame id is out of range or a supporting joint is unsupported.
    """
    theta = ca.SX.sym("theta", model.nv)
    poses = frame_pose_expressions(model, frame_ids, theta)
    names = [f"T_{k}" for k in range(len(poses))]
    return ca.Function(name, [theta], [ca.densify(T) for T in poses], ["theta"], names)


class FramePoseEvaluator:
    """Low-overhead numeric evaluation of a frame-kinematics Function, safe to share between threads.

    Wraps ``Function.buffer()`` (CasADi's ``FunctionBuffer``): the input and output
    arrays are bound once, so a call only copies ``theta`` in and runs the compiled
    SX virtual machine, avoiding the ``DM`` conversions of ``Function.__call__``.
    Each thread gets its own buffers (and CasADi memory), bound on its first call.

    Example:
        >>> f = build_frame_kinematics(model, [fid_left, fid_right])
        >>> poses = FramePoseEvaluator(f)
        >>> T_world_left, T_world_right = poses(theta)  # 4x4 arrays, valid until the next call

    The returned arrays are views of the calling thread's buffers, overwritten by that
    thread's next call; copy them to keep them.
    """

    def __init__(self, function: ca.Function) -> None:
        """Check that ``function`` has one dense input and dense outputs."""
        if function.n_in() != 1 or not function.sparsity_in(0).is_dense():
            raise InputError("function", f"expected a Function with one dense input, got {function}")
        if not all(function.sparsity_out(k).is_dense() for k in range(function.n_out())):
            raise InputError("function", f"expected a Function with dense outputs, got {function}")
        self.function = function
        self._size = function.size1_in(0)
        self._local = threading.local()
        self._bind_lock = threading.Lock()  # CasADi's memory checkout in buffer() is not thread-safe

    def _buffers(self) -> _Buffers:
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            function = self.function
            theta = np.zeros(self._size)
            out = [np.zeros(function.numel_out(k)) for k in range(function.n_out())]
            # CasADi stores matrices column-major: a Fortran-ordered reshape is a view.
            views = tuple(o.reshape(function.size_out(k), order="F") for k, o in enumerate(out))
            with self._bind_lock:
                buffer, evaluate = function.buffer()
            buffer.set_arg(0, memoryview(theta))
            for k, o in enumerate(out):
                buffer.set_res(k, memoryview(o))
            buffers = self._local.buffers = _Buffers(theta, views, tuple(out), _keeping(buffer, evaluate))
        return buffers

    def __call__(self, theta) -> tuple[np.ndarray, ...]:
        """Evaluate at ``theta`` (length ``size1_in(0)``); returns the output matrices."""
        buffers = self._buffers()
        try:
            buffers.theta[:] = theta
        except (TypeError, ValueError) as e:
            raise InputError("theta", f"expected {self._size} numbers, got {short_repr(theta)}") from e
        buffers.run()
        return buffers.views

    def bound(self) -> tuple[np.ndarray, tuple[np.ndarray, ...], Callable[[], None]]:
        """The calling thread's bound buffers, for a loop that evaluates many times: the input array, the
        flat (column-major) output arrays and the function that evaluates the input into them.

        A caller writes the input in place and calls the function: no copy of the input and no lookup per
        call. The arrays stay this thread's (another thread gets its own); a call through ``__call__`` on the
        same thread overwrites them. The function holds casadi's buffer, so it stays safe to call after the
        evaluator is gone.
        """
        buffers = self._buffers()
        return buffers.theta, buffers.flat, buffers.run


@dataclass(frozen=True)
class _Buffers:
    """One thread's input array, output views (and the flat arrays under them) and the function that evaluates
    the bound CasADi buffer (and holds it)."""

    theta: np.ndarray
    views: tuple[np.ndarray, ...]
    flat: tuple[np.ndarray, ...]
    run: Callable[[], None]


def _keeping(buffer: object, evaluate: Callable[[], None]) -> Callable[[], None]:
    """``evaluate`` in a closure that holds ``buffer``: casadi's caller holds only a bare pointer to it, so
    a caller kept past the evaluator's (or its thread's) lifetime would run on freed memory."""

    def run() -> None:
        evaluate()

    run.buffer = buffer  # the reference that keeps it alive
    return run
