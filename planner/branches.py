"""Aligned postures from each arm's own inverse-kinematics branches, combined (the branch search).

A face pair's bound is the margin of its aligned posture: both palms coaxial, centred on their
faces (:mod:`planner.candidates`). The face IK (:mod:`planner.seeds`) finds one such posture per
starting posture, the one its Levenberg-Marquardt steps lead to, usually near the start. On a box
large against the arms that posture can have a forearm or an upper arm inside the box, while
another solution of the same arm (the elbow on the other side, the wrist turned another way about
the palm normal) holds the palm at the same centre clear of it: the pair's bound, which no NLP from
the colliding posture reaches (the clearance rows pull the arm out of the box and the palms off
their centres).

The branch search looks for those other solutions:

1. the face IK, aiming at the face centres only (no settling for the face rectangles), from
   :func:`branch_starts`: postures uniform within the joint limits, the same for every plan;
2. per arm, every distinct joint vector that puts its palm at its face's centre with its normal
   along the face's, kept if the real meshes find that arm clear of the box, of itself, of the
   robot's fixed body and of the obstacles (:meth:`~planner.collision.CollisionChecker.arms_in_contact`);
3. the combinations of one arm's branch with the other's, each verified as an aligned posture by
   the planner, as each new branch comes (:class:`BranchSearch`).

Where no combination at the centres verifies, the planner repeats steps 2 and 3 at coaxial points off
the centres (:func:`coaxial_offsets`), where a link that the centre put inside the box can clear it:
both palms on one line along the faces' normal, which keeps the pair's bound (the margin depends on
the palms' relative pose alone). There the face IK starts from the postures that brought a branch
at the centres (:attr:`BranchSearch.sources`): from a nearby solution its steps track that branch
to the new point in a few iterations, where 64 uniform starts would cost 64 runs per point.

Step 3 is sound because each arm's joints are its own (the arms partition the joint vector:
:attr:`RobotModel.arm_joint_indices <planner.robot_model.RobotModel.arm_joint_indices>`): an arm's palm
pose depends on its joints alone, so a branch one start found for the left arm combines with one
another start found for the right. Only the contacts between the two arms, and the joint limits,
depend on the combination; the verification checks them with everything else.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .box import Face

if TYPE_CHECKING:
    from .collision import CollisionChecker
    from .problem import GraspProblem
    from .robot_model import RobotModel

__all__ = ["BRANCH_PAIRS", "CENTRED_M", "OFFSET_DIRECTIONS", "ArmBranch", "BranchSearch", "branch_starts",
           "coaxial_offsets"]

CENTRED_M = 1e-8
"""An arm's palm is at its target (its face's centre, or an off-centre point) when its centre lies
within this of it [m] and its normal within this of the face's inward normal (the face IK converges
to 1e-10)."""

OFFSET_DIRECTIONS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))
"""The off-centre targets' directions in the first face's frame, in the order tried: along its axes,
then the diagonals (:func:`coaxial_offsets`)."""

BRANCH_PAIRS = 16
"""Most combinations of two arms' branches the planner verifies per candidate (the first ones
:meth:`BranchSearch.add` returns)."""

_SAME_BRANCH_RAD = 1e-3
"""Two joint vectors of one arm closer than this (max norm) are the same branch [rad]."""


def branch_starts(robot: RobotModel, count: int) -> tuple[np.ndarray, ...]:
    """The branch search's starting postures: uniform within the joint limits (a joint without
    limits within [-pi, pi]), from a fixed seed (every plan the same)."""
    rng = np.random.default_rng(0x51DE)
    lower, upper = robot.sampling_limits
    return tuple(rng.uniform(lower, upper) for _ in range(count))


def coaxial_offsets(faces: tuple[Face, Face], inset: float,
                    fraction: float) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
    """The off-centre targets of the branch search on two opposite faces: per target, each face's
    ``(x, y)`` offset from its centre along its frame's axes [m] (:func:`planner.seeds.face_ik`'s
    ``offsets_m``).

    The first face's offsets are ``fraction`` of its inset half extents (its half extents less
    ``inset``) in each of :data:`OFFSET_DIRECTIONS`; the second face's are the same world point's,
    projected along the normal onto it, so the two targets lie on one normal line (coaxial palms:
    the pair's bound). Directions along an axis of zero inset extent, which would repeat a target,
    are left out.
    """
    (f1, f2) = faces
    R1, o1 = f1.T_world_face[:3, :3], f1.T_world_face[:3, 3]
    R2, o2 = f2.T_world_face[:3, :3], f2.T_world_face[:3, 3]
    half = np.maximum(np.asarray(f1.half_extents, dtype=float) - inset, 0.0)
    out, seen = [], set()
    for direction in OFFSET_DIRECTIONS:
        xy = fraction * half * np.asarray(direction, dtype=float)
        key = tuple(np.round(xy, 12))
        if not np.any(xy) or key in seen:
            continue
        seen.add(key)
        point = o1 + R1[:, :2] @ xy
        xy2 = (R2.T @ (point - o2))[:2]
        out.append(((float(xy[0]), float(xy[1])), (float(xy2[0]), float(xy2[1]))))
    return tuple(out)


@dataclass(frozen=True)
class ArmBranch:
    """One arm's joint values that put its palm at its target on its face, clear of the box.

    Attributes:
        theta: The arm's joint values (its :attr:`~planner.robot_model.RobotModel.arm_joint_indices`).
        position_error_m: Distance of the palm centre from its target [m].
        normal_error: ``|z - n|`` of the palm normal ``z`` against the face's inward normal ``n``.
    """

    theta: np.ndarray
    position_error_m: float
    normal_error: float


class BranchSearch:
    """Each arm's branches clear of the box, gathered from face IK results one at a time, and the
    combinations each new branch makes with the other arm's (see the module docstring).

    Args:
        robot: The robot model.
        checker: Its collision checker (the real meshes).
        problem: The problem (box, palm radius, obstacles).
        faces: Each arm's face, in ``robot.arms`` order.
        base: The joint vector the combinations start from (the joints of no arm keep its values).
        offsets_m: Each face's target as its ``(x, y)`` offset from the face's centre [m]
            (:func:`coaxial_offsets`); None: the centres.
    """

    def __init__(self, robot: RobotModel, checker: CollisionChecker, problem: GraspProblem,
                 faces: tuple[Face, Face], base: np.ndarray,
                 offsets_m: tuple[tuple[float, float], tuple[float, float]] | None = None) -> None:
        self.robot, self.checker, self.problem, self.faces = robot, checker, problem, faces
        self.base = np.array(base, dtype=float)
        offsets = ((0.0, 0.0), (0.0, 0.0)) if offsets_m is None else offsets_m
        self.targets = tuple(f.T_world_face[:3, 3] + f.T_world_face[:3, :2] @ np.asarray(xy, dtype=float)
                             for f, xy in zip(faces, offsets, strict=True))
        """Each arm's target point on its face, world frame [m]."""
        self._seen: dict[str, list[np.ndarray]] = {arm: [] for arm in robot.arms}
        self.branches: dict[str, list[ArmBranch]] = {arm: [] for arm in robot.arms}
        """Per arm, the distinct branches clear of the box, in the order found."""
        self.sources: list[np.ndarray] = []
        """The postures (both arms' joints) that brought a branch not seen before, of either arm, clear of
        the box or not, in the order found: the starts the off-centre targets' face IK tracks them from."""

    def _at_target(self, theta: np.ndarray, poses: dict[str, np.ndarray]) -> dict[str, ArmBranch]:
        """The arms whose palm ``theta`` puts at its target (to :data:`CENTRED_M`) in a branch not seen yet."""
        new = {}
        for arm, face, target in zip(self.robot.arms, self.faces, self.targets, strict=True):
            dp = float(np.linalg.norm(poses[arm][:3, 3] - target))
            dz = float(np.linalg.norm(poses[arm][:3, 2] - face.T_world_face[:3, 2]))
            joints = theta[self.robot.arm_joint_indices[arm]]
            if (dp < CENTRED_M and dz < CENTRED_M
                    and all(np.max(np.abs(joints - t)) > _SAME_BRANCH_RAD for t in self._seen[arm])):
                self._seen[arm].append(joints.copy())
                new[arm] = ArmBranch(joints.copy(), dp, dz)
        return new

    def add(self, theta: np.ndarray) -> list[tuple[tuple[int, int], np.ndarray, float, float]]:
        """Take the branches of the posture ``theta`` (both arms' joints) and return the combinations
        they make with the branches found before: ``((i, j), joint vector, position error [m], normal
        error)``, with ``i`` and ``j`` the branches' indices in :attr:`branches` and the errors the
        larger of the two branches'."""
        poses = self.robot.palm_poses(theta)
        new = self._at_target(theta, poses)
        if not new:
            return []
        self.sources.append(np.array(theta, dtype=float))
        blocked = self.checker.arms_in_contact(self.checker.check(theta, self.problem, poses))
        first, second = self.robot.arms
        out = []
        for arm, branch in new.items():  # the first arm first: a pair of two new branches comes once, with the second
            if arm in blocked:
                continue
            self.branches[arm].append(branch)
            k = len(self.branches[arm]) - 1
            pairs = ([(k, j) for j in range(len(self.branches[second]))] if arm == first
                     else [(i, k) for i in range(len(self.branches[first]))])
            out += [self._combine(i, j) for i, j in pairs]
        return out

    def _combine(self, i: int, j: int) -> tuple[tuple[int, int], np.ndarray, float, float]:
        first, second = self.robot.arms
        a, b = self.branches[first][i], self.branches[second][j]
        theta = self.base.copy()
        theta[self.robot.arm_joint_indices[first]] = a.theta
        theta[self.robot.arm_joint_indices[second]] = b.theta
        return (i, j), theta, max(a.position_error_m, b.position_error_m), max(a.normal_error, b.normal_error)
