"""Rigid transforms as 4x4 homogeneous matrices.

Convention used throughout palmgrasp: ``T_a_b`` is the pose of frame ``b`` expressed in
frame ``a``, so a point ``p_b`` in ``b`` maps to ``p_a = T_a_b @ [p_b, 1]``. Rotations
are ``T[:3, :3]`` and translations ``T[:3, 3]`` in metres. A palm's frame has its origin
at the palm centre and its z axis along the palm normal, pointing towards the object.
"""

from __future__ import annotations

import math

import numpy as np

from .exceptions import InputError
from .validation import POSITION_LIMIT_M, as_real_array, short_repr

RIGID_TOLERANCE = 1e-6
"""Largest deviation from orthonormality / det = 1 / last row [0, 0, 0, 1] accepted."""


def as_transform(value: object, field: str, *, tolerance: float = RIGID_TOLERANCE) -> np.ndarray:
    """Validate ``value`` as a rigid transform and return it as a float 4x4 array.

    Args:
        value: A 4x4 array or nested sequence of real numbers (strict: see
            :func:`planner.validation.as_real_array`; complex entries are refused).
        field: Argument name used in the error message.
        tolerance: Accepted deviation of ``R^T R`` from identity, of ``det R`` from 1
            and of the last row from ``[0, 0, 0, 1]``.

    Returns:
        A new ``(4, 4)`` float64 array.

    Raises:
        InputError: If the shape is not (4, 4), an entry is not a finite real number, the
            translation is beyond :data:`~planner.validation.POSITION_LIMIT_M`, or the
            matrix is not a rigid transform within ``tolerance``.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (4, 4):
        # the planner's own poses: as_real_array's generic conversion is most of the time
        rows = value.tolist()
        if all(map(math.isfinite, rows[0] + rows[1] + rows[2] + rows[3])):
            _check_rigid(rows, field, tolerance)
            return value.copy()
    T = as_real_array(value, field, (4, 4))
    _check_rigid(T.tolist(), field, tolerance)
    return T


def _check_rigid(rows: list[list[float]], field: str, tolerance: float) -> None:
    """:func:`as_transform`'s checks on a finite 4x4 given as nested lists (the same errors)."""
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), last = rows
    if max(abs(x), abs(y), abs(z)) > POSITION_LIMIT_M:
        raise InputError(field, f"translation {short_repr([x, y, z])} is more than {POSITION_LIMIT_M:g} m "
                                "from the origin")
    c0, c1, c2 = (r00, r10, r20), (r01, r11, r21), (r02, r12, r22)

    def dot(p: tuple[float, float, float], q: tuple[float, float, float]) -> float:
        return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]

    orth_err = max(abs(dot(c0, c0) - 1.0), abs(dot(c1, c1) - 1.0), abs(dot(c2, c2) - 1.0),
                   abs(dot(c0, c1)), abs(dot(c0, c2)), abs(dot(c1, c2)))
    if orth_err > tolerance:
        raise InputError(field, f"rotation part is not orthonormal (max |R^T R - I| = {orth_err:.3g}, "
                                f"tolerance {tolerance:g})")
    det = r00 * (r11 * r22 - r12 * r21) - r01 * (r10 * r22 - r12 * r20) + r02 * (r10 * r21 - r11 * r20)
    if abs(det - 1.0) > tolerance:
        raise InputError(field, f"rotation part has det {det:.6g}, expected +1 (a reflection is not a pose)")
    row_err = max(abs(last[0]), abs(last[1]), abs(last[2]), abs(last[3] - 1.0))
    if row_err > tolerance:
        raise InputError(field, f"last row must be [0, 0, 0, 1], got {last}")


def make_transform(rotation: np.ndarray | None = None, translation: object = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Build a 4x4 transform from a 3x3 rotation (identity if None) and a translation [m]."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = np.asarray(translation, dtype=float)
    return T


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, without a general matrix inverse."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def rot_x(angle_rad: float) -> np.ndarray:
    """Rotation matrix about x by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about y by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation matrix about z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """URDF convention: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw_rad) @ rot_y(pitch_rad) @ rot_x(roll_rad)


def pose_from_xyz_rpy(xyz: object, rpy: object = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 transform from a translation [m] and URDF roll-pitch-yaw angles [rad]."""
    r, p, y = (float(v) for v in rpy)
    return make_transform(rpy_to_matrix(r, p, y), xyz)


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw [rad] of a rotation matrix: the inverse of :func:`rpy_to_matrix`
    (pitch in ``[-pi/2, pi/2]``; at pitch = +-pi/2 only roll +- yaw is defined)."""
    R = np.asarray(R, dtype=float)[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, float(-R[2, 0]))))
    return math.atan2(float(R[2, 1]), float(R[2, 2])), pitch, math.atan2(float(R[1, 0]), float(R[0, 0]))
