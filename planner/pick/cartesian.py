"""Straight palm motions by differential inverse kinematics, with the grasp NLP's exact Jacobians.

The approach, the squeeze and the lift move both palms at once along straight lines with
their orientations held. :func:`track` follows such a path: palm ``k`` goes from its pose
at the starting posture to its target pose, its centre on the straight line between them
and its frame turning about one fixed axis (no turn at all in the stages), both palms on
one path parameter ``s`` in [0, 1], so they move simultaneously. At each waypoint, at most
``step_m`` of palm travel after the previous one, it solves the pose residual of both palms

    r(theta) = [c_k(theta) - c_k(s) ; d_k(theta)]    (k = both palms),
    d_k = 1/2 sum_i a*_i x a_i   (the small rotation from the target frame, axes a_i)

by Gauss-Newton steps ``dtheta = -J^T (J J^T + lambda^2 I)^-1 r`` from the previous
waypoint, with ``J`` the palms' geometric Jacobians from the exact derivatives of the
grasp NLP's symbolic kinematics (:func:`planner.kinematics.frame_pose_expressions`), to
:data:`TOLERANCE`. A joint that a step would push past its limit is held and the step
solved again without it. The first step at each waypoint also moves the arm in the
null space of ``J`` (a redundant arm's self-motion, which leaves the palms where they
are) towards a reference posture: the middle of the joint ranges, or, given
``toward``, the straight line in joint space to a known posture at the path's end (the
one :mod:`planner.pick.postures` solved for). A waypoint that does not converge is tried
again at half the distance; below ``min_step_m`` (a singularity, the joint limits, the
edge of the workspace) the path stops there, with the reason and how far it got.

"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin

from ..kinematics import FramePoseEvaluator, frame_pose_expressions

if TYPE_CHECKING:
    from ..robot_model import RobotModel

TOLERANCE = 1e-9
"""Convergence tolerance of a waypoint: palm position [m] and rotation [rad]."""
ROTATION_LENGTH_M = 0.1
"""Palm travel [m] counted per radian of palm rotation, to space the waypoints of a turning path."""
STEP_M = 0.002
"""Palm travel between waypoints of the stages [m]: the cubic curve a controller runs between two
waypoints leaves the straight line by about the path's curvature times the step squared (below 1e-6 m
at 2 mm on the benchmark's picks; 3e-6 m at 5 mm)."""
CHORD_TOLERANCE = 1e-5
"""Largest pose error [m] / [rad] of the joint-space midpoint of two waypoints (down to a tenth of
``min_step_m`` of palm travel): the controller's curve between two waypoints stays that close to the path."""
END_GRADING = 8
"""The steps next to a path's ends are this many times shorter than ``step_m``."""
MIN_WAYPOINTS = 8
"""Fewest steps a path is cut into (a short squeeze too: the timing needs a grid along it)."""
_CENTRING = 0.05
"""Gain [rad] of the pull of the joints towards the middle of their ranges."""


class PalmPoseTerms:
    """Both palms' poses and their geometric Jacobians (built once per robot).

    Calling it with a joint vector returns ``(T, J)``: the palms' 4x4 world poses (robot
    arm order) and the (12, nv) Jacobian of ``[c_0, w_0, c_1, w_1]``: each palm centre's
    velocity and its frame's angular velocity, in the world frame. The angular rows come
    from the exact derivatives of the frame's x and z axes: with ``y = z x x``,
    ``w = -x (y . dz) + y (x . dz) + z (y . dx)``.
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        theta = ca.SX.sym("theta", robot.nv)
        poses = frame_pose_expressions(robot.model, [robot.palms[a].frame_id for a in robot.arms], theta)
        rows = []
        for T in poses:
            x, y, z = T[:3, 0], T[:3, 1], T[:3, 2]
            dx, dz = ca.jacobian(x, theta), ca.jacobian(z, theta)
            w = -ca.mtimes(x, ca.mtimes(y.T, dz)) + ca.mtimes(y, ca.mtimes(x.T, dz)) + ca.mtimes(z, ca.mtimes(y.T, dx))
            rows += [ca.jacobian(T[:3, 3], theta), w]
        outputs = [*poses, ca.vertcat(*rows)]
        self._evaluate = FramePoseEvaluator(ca.Function("palm_pose_terms", [theta], [ca.densify(o) for o in outputs]))
        self._poses = FramePoseEvaluator(robot.palm_kinematics)  # the robot's own palm kinematics

    def __call__(self, theta: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        T0, T1, J = self._evaluate(theta)
        return [T0.copy(), T1.copy()], J.copy()

    def poses(self, theta: np.ndarray) -> list[np.ndarray]:
        """Both palms' poses only (cheaper)."""
        return [T.copy() for T in self._poses(theta)]


def pose_error(T: np.ndarray, T_target: np.ndarray) -> np.ndarray:
    """``[c - c*, d]``: the position error [m] and the small rotation ``d`` [rad] (world frame)
    with ``R = exp([d]) R*`` to first order: ``d = 1/2 sum_i a*_i x a_i`` over the frame axes, the
    axial vector of the antisymmetric part of ``R R*^T``."""
    M = T[:3, :3] @ T_target[:3, :3].T
    c = T[:3, 3] - T_target[:3, 3]
    return np.array([c[0], c[1], c[2], 0.5 * (M[2, 1] - M[1, 2]), 0.5 * (M[0, 2] - M[2, 0]),
                     0.5 * (M[1, 0] - M[0, 1])])


@dataclass(frozen=True)
class PalmPath:
    """Waypoints of a palm motion (:func:`track`).

    Attributes:
        thetas: (m, nv) joint vectors of the waypoints, the start first.
        fractions: (m,) path parameter ``s`` of each waypoint, from 0 (the start).
        complete: The path reached ``s = 1``.
        reason: Why it stopped short ("" when complete).
        residual: Largest pose residual over the waypoints [m] / [rad].
    """

    thetas: np.ndarray
    fractions: np.ndarray
    complete: bool
    reason: str
    residual: float

    @property
    def end(self) -> np.ndarray:
        """The last waypoint's joint vector."""
        return self.thetas[-1]

    def reversed(self) -> PalmPath:
        """The same waypoints from the end back to the start."""
        return PalmPath(self.thetas[::-1].copy(), 1.0 - self.fractions[::-1], self.complete, self.reason,
                        self.residual)

    @staticmethod
    def joined(paths: list[PalmPath]) -> PalmPath:
        """Paths, each starting where the one before ends, as one (leg i of n spans the fractions [i/n, (i+1)/n])."""
        thetas = [paths[0].thetas[:1]] + [p.thetas[1:] for p in paths]
        fractions = [paths[0].fractions[:1]] + [i + p.fractions[1:] for i, p in enumerate(paths)]
        return PalmPath(np.concatenate(thetas), np.concatenate(fractions) / len(paths), all(p.complete for p in paths),
                        next((p.reason for p in paths if p.reason), ""), max(p.residual for p in paths))


def track(terms: PalmPoseTerms, theta0: np.ndarray, targets: Mapping[str, np.ndarray], *,
          toward: np.ndarray | None = None, step_m: float = STEP_M, min_step_m: float = 0.0002,
          max_iter: int = 12, damping: float = 1e-6, max_step_rad: float = 0.2) -> PalmPath:
    """Move both palms from their poses at ``theta0`` to the poses ``targets``, at once.

    Args:
        terms: The robot's palm pose terms.
        theta0: Starting joint vector (the palms' start poses are their poses here).
        targets: Per arm, the palm's final world pose (4x4).
        toward: A posture with the palms at ``targets``: the self-motion of redundant arms
            follows the joint-space line to it (default: towards the middle of the ranges).
        step_m: Largest palm travel between waypoints [m] (a radian of turn counts as
            :data:`ROTATION_LENGTH_M`).
        min_step_m: Smallest palm travel tried for a waypoint before the path stops [m].
        max_iter: Gauss-Newton iterations allowed per waypoint.
        damping: ``lambda`` of the damped steps [1].
        max_step_rad: Largest joint motion [rad] between two waypoints (a larger one, at the
            smallest step, means a singularity: the path stops).

    Returns:
        The waypoints (complete, or up to where the motion became impossible, with the reason).
    """
    robot = terms.robot
    theta0 = np.asarray(theta0, dtype=float).copy()
    poses0, _ = terms(theta0)
    ends = [np.asarray(targets[arm], dtype=float) for arm in robot.arms]
    moves = [(T1[:3, 3] - T0[:3, 3], pin.log3(T0[:3, :3].T @ T1[:3, :3])) for T0, T1 in zip(poses0, ends, strict=True)]
    travel = max(float(np.linalg.norm(d) + ROTATION_LENGTH_M * np.linalg.norm(w)) for d, w in moves)
    if travel == 0.0:
        return PalmPath(theta0[None, :], np.zeros(1), True, "", 0.0)
    lower, upper = robot.lower, robot.upper
    mid = 0.5 * (lower + upper)
    half = np.where(np.isfinite(upper - lower), 0.5 * (upper - lower), np.inf)
    thetas, fractions = [theta0], [0.0]
    step_m = min(step_m, travel / MIN_WAYPOINTS)
    worst, h = 0.0, step_m / travel

    def waypoint(s: float) -> list[np.ndarray]:
        out = []
        for T0, (d, w) in zip(poses0, moves, strict=True):
            T = np.eye(4)
            T[:3, :3] = T0[:3, :3] @ pin.exp3(s * w) if w.any() else T0[:3, :3]
            T[:3, 3] = T0[:3, 3] + s * d
            out.append(T)
        return out

    def solve(theta: np.ndarray, s: float) -> tuple[np.ndarray | None, float, str]:
        goal = waypoint(s)
        start = theta
        for iteration in range(max_iter):
            poses, J = terms(theta)
            r = np.concatenate([pose_error(T, Tt) for T, Tt in zip(poses, goal, strict=True)])
            err = float(np.max(np.abs(r)))
            if err < TOLERANCE:
                if np.max(np.abs(theta - start)) > max_step_rad:
                    return None, err, (f"a joint would turn {np.max(np.abs(theta - start)):.2f} rad for "
                                       f"{h * travel * 1000:.2g} mm of palm travel: a singularity")
                return theta, err, ""
            if iteration == 0:  # the self-motion towards the reference posture
                reference = theta0 + s * (toward - theta0) if toward is not None else None
                pull = (reference - theta) if reference is not None else -_CENTRING * (theta - mid) / half**2
            held = np.zeros(theta.size, dtype=bool)
            while True:  # a joint pushed past its limit is held, the step solved again without it
                free = ~held
                Jf = J[:, free]
                A = Jf @ Jf.T + damping**2 * np.eye(J.shape[0])
                step = np.zeros(theta.size)
                step[free] = -Jf.T @ np.linalg.solve(A, r)
                if iteration == 0:
                    step[free] += pull[free] - Jf.T @ np.linalg.solve(A, Jf @ pull[free])
                new = theta + step
                out = free & ((new < lower) | (new > upper))
                if not out.any() or out.sum() == free.sum():
                    break
                held |= out
            theta = np.clip(new, lower, upper)
        limits = [robot.joint_names[j] for j in np.flatnonzero((theta <= lower) | (theta >= upper))]
        at = f"; at their limits: {', '.join(limits)}" if limits else ""
        return None, err, (f"the palms cannot follow the line: pose residual {err:.2g} (a singularity, the "
                           f"joint limits or the edge of the workspace{at})")

    while fractions[-1] < 1.0:
        # Steps shrink towards both ends (to an eighth), where the motion starts and stops: the
        # controller's cubic curve between two waypoints leaves the path most where the speed changes.
        near_end = min(fractions[-1], 1.0 - fractions[-1]) * travel
        allowed = min(step_m, max(step_m / END_GRADING, 0.5 * near_end)) / travel
        s = fractions[-1] + min(h, allowed)
        s = 1.0 if s > 1.0 - 0.25 * min(h, allowed) else s  # no sliver of a last step
        theta, err, why = solve(thetas[-1], s)
        if theta is None and s == 1.0 and toward is not None:
            theta, err = _at_goal(terms, toward, ends, thetas[-1], max_step_rad)
        if theta is not None and h * travel > 0.1 * min_step_m:
            # The joint-space chord's midpoint must keep the palms on the path: where it does not
            # (the joints turning fast for the palm's motion), the waypoints come closer.
            middle = terms.poses(0.5 * (theta + thetas[-1]))
            off = max(float(np.max(np.abs(pose_error(T, Tt)))) for T, Tt in
                      zip(middle, waypoint(0.5 * (s + fractions[-1])), strict=True))
            if off > CHORD_TOLERANCE:
                h *= 0.5
                continue
        if theta is None:
            if h * travel <= min_step_m:
                where = f"after {fractions[-1] * travel * 100:.1f} of {travel * 100:.1f} cm"
                return PalmPath(np.array(thetas), np.array(fractions), False, f"{why} ({where})", worst)
            h *= 0.5
            continue
        worst = max(worst, err)
        thetas.append(theta)
        fractions.append(s)
        h = min(2.0 * h, step_m / travel)
    return PalmPath(np.array(thetas), np.array(fractions), True, "", worst)


def _at_goal(terms: PalmPoseTerms, theta: np.ndarray, goals: list[np.ndarray], previous: np.ndarray,
             max_step_rad: float) -> tuple[np.ndarray | None, float]:
    """``theta`` (a solved knot) as the path's last waypoint, if its palms are at ``goals`` and the
    step from ``previous`` is small (a last waypoint whose Gauss-Newton steps stall at a joint limit)."""
    robot = terms.robot
    theta = np.clip(theta, robot.lower, robot.upper)  # an NLP's knot may sit a hair outside a bound
    poses, _ = terms(theta)
    err = max(float(np.max(np.abs(pose_error(T, Tt)))) for T, Tt in zip(poses, goals, strict=True))
    if err < TOLERANCE and np.max(np.abs(theta - previous)) <= max_step_rad:
        return np.array(theta, dtype=float), err
    return None, err


def track_through(terms: PalmPoseTerms, theta0: np.ndarray, legs: list[tuple[Mapping[str, np.ndarray],
                                                                            np.ndarray | None]], **options) -> PalmPath:
    """:func:`track` leg after leg: each leg's palm targets and the posture its self-motion heads for
    (or None); the legs' waypoints joined into one path (stops at the first incomplete leg)."""
    paths, theta = [], np.asarray(theta0, dtype=float)
    for targets, toward in legs:
        path = track(terms, theta, targets, toward=toward, **options)
        paths.append(path)
        if not path.complete:
            break
        theta = path.end
    return PalmPath.joined(paths)
