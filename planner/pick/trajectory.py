"""A timed joint trajectory of both arms, as a ROS ``trajectory_msgs/JointTrajectory`` holds it.

A :class:`JointTrajectory` is a list of points, each with the joint positions, the joint
velocities and the time from the start of the trajectory; between two points the motion
is the cubic Hermite curve through their positions and velocities, which is what a ROS
``joint_trajectory_controller`` executes for points without accelerations (it
interpolates each joint by the cubic spline of the segment's end positions and
velocities). Everything palmgrasp says about a trajectory (limits, collisions, the
palms' motion) is said about that curve: :meth:`JointTrajectory.sample` evaluates it.

Times are whole nanoseconds (what ``builtin_interfaces/Duration`` holds: ``sec`` and
``nanosec``), so a trajectory written by :meth:`JointTrajectory.to_dict` and read back by
:meth:`JointTrajectory.from_dict` is the same curve, bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import InputError

NS_PER_S = 1_000_000_000


def hermite(q0: np.ndarray, v0: np.ndarray, q1: np.ndarray, v1: np.ndarray, dt: float,
            u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and accelerations of the cubic Hermite segment at the fractions ``u``.

    Args:
        q0, v0: Positions and velocities (n,) at the segment's start.
        q1, v1: The same at its end.
        dt: Duration of the segment [s], > 0.
        u: Fractions of the segment in [0, 1], shape (m,).

    Returns:
        ``(q, v, a)``, each (m, n) [rad], [rad/s], [rad/s^2].
    """
    u = np.asarray(u, dtype=float)[:, None]
    u2, u3 = u * u, u * u * u
    h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
    d00, d10, d01, d11 = 6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u
    e00, e10, e01, e11 = 12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2
    m0, m1 = dt * v0, dt * v1
    q = h00 * q0 + h10 * m0 + h01 * q1 + h11 * m1
    v = (d00 * q0 + d10 * m0 + d01 * q1 + d11 * m1) / dt
    a = (e00 * q0 + e10 * m0 + e01 * q1 + e11 * m1) / (dt * dt)
    return q, v, a


def segment_speed_bound(q0: np.ndarray, v0: np.ndarray, q1: np.ndarray, v1: np.ndarray, dt: float) -> np.ndarray:
    """The exact largest ``|velocity|`` of each joint over a cubic Hermite segment, shape (n,).

    The velocity of a cubic is a quadratic in time: its largest magnitude is at an end
    or at the vertex, when the vertex lies inside the segment.
    """
    # v(u) = A u^2 + B u + C (per joint) from the Hermite derivative basis.
    m0, m1 = dt * v0, dt * v1
    A = (6 * q0 + 3 * m0 - 6 * q1 + 3 * m1) / dt
    B = (-6 * q0 - 4 * m0 + 6 * q1 - 2 * m1) / dt
    out = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(A != 0.0, -B / (2 * A), -1.0)
    inside = (u > 0.0) & (u < 1.0)
    vertex = A * u * u + B * u + v0
    return np.where(inside, np.maximum(out, np.abs(vertex)), out)


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """Timed positions and velocities of named joints (a ROS ``JointTrajectory``).

    Attributes:
        joint_names: The joints, in the order of the columns of ``positions``.
        times_ns: (N,) ``time_from_start`` of each point [ns], strictly increasing from 0
            (a single point is a posture held).
        positions: (N, n) joint positions [rad] / [m].
        velocities: (N, n) joint velocities [rad/s] / [m/s].

    Raises:
        InputError: Shapes that do not match, times not starting at 0 or not increasing,
            non-finite values.
    """

    joint_names: tuple[str, ...]
    times_ns: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(self.joint_names)
        if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
            raise InputError("joint_names", f"expected distinct non-empty joint names, got {list(names)!r}")
        times = np.asarray(self.times_ns, dtype=np.int64).reshape(-1)
        q = np.array(self.positions, dtype=float, ndmin=2)
        v = np.array(self.velocities, dtype=float, ndmin=2)
        if q.shape != (times.size, len(names)) or v.shape != q.shape:
            raise InputError("points", f"expected {times.size} points of {len(names)} positions and velocities, "
                                       f"got positions {q.shape} and velocities {v.shape}")
        if times.size == 0 or times[0] != 0 or np.any(np.diff(times) <= 0):
            raise InputError("time_from_start", "times must start at 0 and strictly increase, got "
                                                f"{(times[:5] / NS_PER_S).tolist()}...")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise InputError("points", "positions and velocities must be finite")
        for a in (times, q, v):
            a.setflags(write=False)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "times_ns", times)
        object.__setattr__(self, "positions", q)
        object.__setattr__(self, "velocities", v)

    @classmethod
    def from_seconds(cls, joint_names: Sequence[str], times_s: Sequence[float], positions: np.ndarray,
                     velocities: np.ndarray) -> JointTrajectory:
        """A trajectory from times in seconds (rounded to whole nanoseconds, the first to 0)."""
        times = np.rint(np.asarray(times_s, dtype=float) * NS_PER_S).astype(np.int64)
        return cls(tuple(joint_names), times - times[0], positions, velocities)

    @classmethod
    def hold(cls, joint_names: Sequence[str], position: np.ndarray, duration_s: float) -> JointTrajectory:
        """A posture held still for ``duration_s`` (two points with zero velocity; one if the duration is 0)."""
        q = np.asarray(position, dtype=float).reshape(1, -1)
        if duration_s <= 0.0:
            return cls(tuple(joint_names), np.zeros(1, dtype=np.int64), q, np.zeros_like(q))
        return cls.from_seconds(joint_names, [0.0, duration_s], np.repeat(q, 2, axis=0), np.zeros((2, q.shape[1])))

    @property
    def times_s(self) -> np.ndarray:
        """``time_from_start`` of each point [s]."""
        return self.times_ns / NS_PER_S

    @property
    def duration_s(self) -> float:
        """Time from the first to the last point [s]."""
        return float(self.times_ns[-1]) / NS_PER_S

    @property
    def start(self) -> np.ndarray:
        """Positions of the first point."""
        return self.positions[0]

    @property
    def end(self) -> np.ndarray:
        """Positions of the last point."""
        return self.positions[-1]

    def __len__(self) -> int:
        return int(self.times_ns.size)

    def segment(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """``(q0, v0, q1, v1, dt)`` of the segment from point ``i`` to point ``i + 1``."""
        dt = float(self.times_ns[i + 1] - self.times_ns[i]) / NS_PER_S
        return self.positions[i], self.velocities[i], self.positions[i + 1], self.velocities[i + 1], dt

    def sample(self, t_s: float | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities at the times ``t_s`` [s] (clamped to the trajectory), (m, n) each."""
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=float)), 0.0, self.duration_s)
        if len(self) == 1:
            return np.repeat(self.positions, t.size, axis=0), np.zeros((t.size, self.positions.shape[1]))
        times = self.times_s
        index = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(self) - 2)
        q = np.empty((t.size, self.positions.shape[1]))
        v = np.empty_like(q)
        for i in np.unique(index):
            rows = index == i
            q0, v0, q1, v1, dt = self.segment(int(i))
            q[rows], v[rows], _ = hermite(q0, v0, q1, v1, dt, (t[rows] - times[i]) / dt)
        return q, v

    def to_dict(self) -> dict[str, Any]:
        """The trajectory as ``trajectory_msgs/JointTrajectory`` fields (plain JSON types).

        ``{"joint_names": [...], "points": [{"positions": [...], "velocities": [...],
        "accelerations": [], "effort": [], "time_from_start": {"sec": s, "nanosec": ns}}, ...]}``;
        the accelerations are left empty, so a controller interpolates the cubic curve
        this trajectory was verified on.
        """
        points = []
        for t, q, v in zip(self.times_ns.tolist(), self.positions.tolist(), self.velocities.tolist(), strict=True):
            sec, nanosec = divmod(int(t), NS_PER_S)
            points.append({"positions": q, "velocities": v, "accelerations": [], "effort": [],
                           "time_from_start": {"sec": sec, "nanosec": nanosec}})
        return {"joint_names": list(self.joint_names), "points": points}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "trajectory") -> JointTrajectory:
        """Read :meth:`to_dict`'s output back.

        Raises:
            InputError: A missing or malformed field (the message names ``where`` and the field).
        """
        try:
            names = tuple(data["joint_names"])
            points = list(data["points"])
            times = [int(p["time_from_start"]["sec"]) * NS_PER_S + int(p["time_from_start"]["nanosec"])
                     for p in points]
            q = np.array([p["positions"] for p in points], dtype=float)
            v = np.array([p["velocities"] for p in points], dtype=float)
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(where, f"not a JointTrajectory dict (joint_names, points with positions, velocities, "
                                    f"time_from_start.sec/nanosec): {e!r}") from e
        try:
            return cls(names, np.asarray(times, dtype=np.int64), q.reshape(len(points), len(names)),
                       v.reshape(len(points), len(names)))
        except (InputError, ValueError) as e:
            raise InputError(where, str(e)) from e
