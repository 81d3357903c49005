"""Timing: a joint path of both arms becomes a trajectory within the velocity and acceleration limits.

Each stage's joint path (both arms in one vector, so the arms stay synchronized by
construction: one path parameter for both) is time-parametrized by **toppra**
(time-optimal path parametrization by reachability analysis, Pham and Pham 2018) within
the URDF joint velocity limits and the setup's acceleration limits
(:attr:`planner.robot_model.RobotModel.velocity_limits`, ``acceleration_limits``), starting
and ending at rest. toppra keeps the geometric path and only chooses the speed along it,
which is what the straight stages need (palms on their lines, the palm-to-box poses fixed
during the lift); an online generator such as ruckig plans state to state and would leave
the lines between waypoints (its intermediate waypoints are in the Pro version only).

The path through the waypoints ``q_i`` (at path parameters ``s_i``) is toppra's cubic
spline ``q(s)``; toppra gives the path speed ``sd_i`` at each waypoint (constant path
acceleration between them), so the waypoint times follow from
``t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sd_i + sd_{i+1})`` and the joint velocities from
``q'(s_i) sd_i``. The trajectory's points are the waypoints themselves (exact IK
postures), and the cubic Hermite curve between them is what a controller executes
(:mod:`planner.pick.trajectory`). The limits are applied with a margin
(:data:`LIMIT_SCALE`) so that this curve, which toppra does not see between its grid
points, stays within the true limits; the verification checks it does.

A straight joint-space segment (the reach) is parametrized the same way on a uniform grid:
its path is a line, and the cubic curve between two points on a line with velocities
along it stays on that line.
"""

from __future__ import annotations

import itertools
import logging

import numpy as np
from scipy.interpolate import CubicSpline

from ..exceptions import SolverError
from .trajectory import JointTrajectory

LIMIT_SCALE = 0.95
"""Fraction of the velocity and acceleration limits toppra is given."""
LINE_GRID = 12
"""Grid points per straight joint-space segment."""


logging.getLogger("toppra").setLevel(logging.WARNING)  # toppra logs every solve at INFO


def time_path(joint_names: tuple[str, ...], waypoints: np.ndarray, fractions: np.ndarray,
              velocity_limits: np.ndarray, acceleration_limits: np.ndarray) -> JointTrajectory:
    """The fastest trajectory along the joint path through ``waypoints``, from rest to rest.

    Args:
        joint_names: The joints (columns of ``waypoints``).
        waypoints: (m, nv) joint vectors along the path, m >= 2 (distinct consecutive ones).
        fractions: (m,) strictly increasing path parameter of the waypoints.
        velocity_limits, acceleration_limits: (nv,) symmetric limits [rad/s], [rad/s^2].

    Raises:
        SolverError: toppra found no parametrization (it should always find one from rest to rest).
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    q = np.asarray(waypoints, dtype=float)
    s = np.asarray(fractions, dtype=float)
    path = toppra.SplineInterpolator(s, q)
    grid = s
    vmax = LIMIT_SCALE * np.asarray(velocity_limits, dtype=float)
    amax = LIMIT_SCALE * np.asarray(acceleration_limits, dtype=float)
    constraints = [toppra.constraint.JointVelocityConstraint(np.c_[-vmax, vmax]),
                   toppra.constraint.JointAccelerationConstraint(
                       np.c_[-amax, amax], discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)]
    solver = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    _, sd, _ = solver.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise SolverError("toppra found no time parametrization of the path (from rest to rest)")
    sd = np.maximum(sd, 0.0)
    times = np.r_[0.0, np.cumsum(2.0 * np.diff(grid) / (sd[:-1] + sd[1:]))]
    trajectory = JointTrajectory.from_seconds(joint_names, times, q, np.zeros_like(q))
    # The velocities at the points: those of the C2 cubic spline in time through them, at rest at
    # both ends (what the cubic curve between points then follows: the path to fourth order).
    spline = CubicSpline(trajectory.times_s, q, bc_type="clamped")
    velocities = spline(trajectory.times_s, 1)
    velocities[0] = velocities[-1] = 0.0
    return within_limits(JointTrajectory(joint_names, trajectory.times_ns, q, velocities), velocity_limits,
                         acceleration_limits)


def within_limits(trajectory: JointTrajectory, velocity_limits: np.ndarray,
                  acceleration_limits: np.ndarray) -> JointTrajectory:
    """``trajectory`` slowed down uniformly, if its cubic curve exceeds a limit anywhere.

    Scaling every time by ``k`` leaves the curve through the points where it is (its
    segments' shapes depend on ``dt v`` only), divides the velocities by ``k`` and the
    accelerations by ``k^2``; ``k`` is the smallest that brings the exact largest speed and
    acceleration of every segment within the limits.
    """
    from .trajectory import hermite, segment_speed_bound

    ratio_v, ratio_a = 0.0, 0.0
    for i in range(len(trajectory) - 1):
        q0, v0, q1, v1, dt = trajectory.segment(i)
        ratio_v = max(ratio_v, float(np.max(segment_speed_bound(q0, v0, q1, v1, dt) / velocity_limits)))
        _, _, a = hermite(q0, v0, q1, v1, dt, np.array([0.0, 1.0]))
        ratio_a = max(ratio_a, float(np.max(np.abs(a) / acceleration_limits)))
    k = max(ratio_v, np.sqrt(ratio_a))
    if k <= 1.0:
        return trajectory
    k *= 1.0 + 1e-4  # clear of the whole-nanosecond rounding of the times
    return JointTrajectory.from_seconds(trajectory.joint_names, trajectory.times_s * k, trajectory.positions,
                                        trajectory.velocities / k)


def time_segments(joint_names: tuple[str, ...], corners: np.ndarray, velocity_limits: np.ndarray,
                  acceleration_limits: np.ndarray) -> JointTrajectory:
    """A trajectory along the straight joint-space segments between ``corners``, stopping at each corner."""
    corners = np.asarray(corners, dtype=float)
    pieces = []
    for a, b in itertools.pairwise(corners):
        u = np.linspace(0.0, 1.0, LINE_GRID)
        pieces.append(time_path(joint_names, a + u[:, None] * (b - a), u, velocity_limits, acceleration_limits))
    return concatenate(pieces)


def concatenate(pieces: list[JointTrajectory]) -> JointTrajectory:
    """Trajectories one after another (each starts where, and when, the one before ends, at rest)."""
    first = pieces[0]
    times, q, v = [first.times_ns], [first.positions], [first.velocities]
    offset = first.times_ns[-1]
    for piece in pieces[1:]:
        times.append(offset + piece.times_ns[1:])
        q.append(piece.positions[1:])
        v.append(piece.velocities[1:])
        offset += piece.times_ns[-1]
    return JointTrajectory(first.joint_names, np.concatenate(times), np.vstack(q), np.vstack(v))
