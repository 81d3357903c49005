"""Face-pair candidates of a grasp problem: which assignments of arms to faces to solve, in which order.

A candidate puts each arm's palm on one of two opposite faces of the box. Before any
solve, from the problem and the robot model alone:

1. A pair of opposite faces ``w`` apart admits an FCGC only if ``w > 2a/mu`` (the
   paper's necessary condition, eq 45a); narrower pairs are skipped with that reason, as
   are faces too small to keep the palm centre ``inset`` inside their edges, faces that
   an arm's *reach sphere* (:func:`reach_sphere`, a proven bound on where its palm centre
   can go) does not meet, and every pair of a box that intersects the robot's fixed body.
   With a table (:func:`table_screen`): every pair of a box that passes through it, and
   the pairs with a face that rests on it or that no palm can touch without dipping into it.
2. For fixed parallel palm planes ``w`` apart, the exact closure margin is
   ``(mu (w - a/mu) - a - |delta|) / sqrt(1 + mu^2)``, where ``delta`` is the lateral
   offset of the palm centres, so the best a pair can reach is the aligned value
   ``(mu w - 2a) / sqrt(1 + mu^2)`` (its *bound*, :func:`face_pair_bound`). The
   candidates to solve are ordered by bound, best first (ties: the assignment whose
   faces are nearer the palms at rest).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .box import FACE_NAMES, FACE_PAIRS, Face
from .collision import fixed_body_contacts
from .jsonable import plain_json

if TYPE_CHECKING:
    from .problem import GraspProblem
    from .robot_model import RobotModel

logger = logging.getLogger(__name__)


class CandidateOutcome(StrEnum):
    """What became of a candidate."""

    PENDING = "pending"
    """Not decided yet (only while the search runs)."""
    VERIFIED = "verified"
    """Solved, and its best posture passed verification."""
    FAILED = "failed"
    """Solved from every seed, and no posture passed verification."""
    SKIPPED = "skipped"
    """Proven hopeless before any solve (too narrow, too small, out of reach, inside the robot)."""
    NOT_NEEDED = "not needed"
    """A verified margin already reaches its bound: it cannot do better."""
    NOT_TRIED = "not tried"
    """The plan's time budget (``PlannerOptions.time_budget_s``) ran out before the search reached it."""


@dataclass(frozen=True)
class Candidate:
    """One assignment of the arms to a pair of opposite faces, and what became of it.

    Attributes:
        faces: Face of each arm, e.g. ``{"left": "+y", "right": "-y"}``.
        width_m: Distance between the two faces [m].
        bound_m: Best margin this pair admits (aligned palms) [m].
        outcome: What became of it.
        reason: Why it was skipped, failed or left out ("" when verified or pending).
        margin: Exact margin of its best attempt [m], None if never solved.
    """

    faces: dict[str, str]
    width_m: float
    bound_m: float
    outcome: CandidateOutcome
    reason: str = ""
    margin: float | None = None

    def decided(self, outcome: CandidateOutcome, *, reason: str | None = None,
                margin: float | None = None) -> Candidate:
        """This candidate with its outcome (and, if given, its reason and margin): ``dataclasses.replace`` without
        its walk over the fields (the search decides every candidate of every plan)."""
        return Candidate(self.faces, self.width_m, self.bound_m, outcome, self.reason if reason is None else reason,
                         self.margin if margin is None else margin)

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {k: plain_json(v) for k, v in self.__dict__.items()} | {"outcome": str(self.outcome)}


def face_pair_bound(width_m: float, mu: float, palm_radius: float) -> float:
    """Best exact closure margin [m] of two palms on parallel faces ``width_m`` apart.

    Reached by coaxial palms: ``(mu w - 2a) / sqrt(1 + mu^2)`` (> 0 iff ``w > 2a/mu``).
    """
    return (mu * width_m - 2.0 * palm_radius) / math.sqrt(1.0 + mu * mu)


def reach_sphere(robot: RobotModel, arm: str) -> tuple[np.ndarray, float]:
    """A sphere that contains every position of ``arm``'s palm centre: ``(centre, radius [m])``.

    The centre is the origin of the arm's first joint (fixed: only joints before it move
    it, and they are not arm joints); the radius is the sum of the distances between
    consecutive joint origins and from the last one to the palm (triangle inequality).
    Infinite if the arm has a prismatic joint (its link lengths change). Read it as
    ``robot.reach_spheres[arm]`` (computed once per model).
    """
    model = robot.model
    joints = robot.arm_chain[arm]
    data = model.createData()
    pin.forwardKinematics(model, data, robot.configuration(robot.rest))
    centre = data.oMi[joints[0]].translation.copy()
    if any(model.joints[j].shortname().startswith("JointModelP") for j in joints):  # PX/PY/PZ/PrismaticUnaligned
        return centre, math.inf
    radius = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in joints[1:])
    radius += float(np.linalg.norm(model.frames[robot.palms[arm].frame_id].placement.translation))
    return centre, radius


def face_candidates(robot: RobotModel, problem: GraspProblem, faces: dict[str, Face] | None = None
                    ) -> tuple[list[Candidate], list[Candidate]]:
    """The candidates of ``problem`` for ``robot``: ``(to solve, best bound first; skipped, with reasons)``.

    Args:
        robot: The robot model.
        problem: The problem.
        faces: The box's faces by name, if the caller already built them (``problem.box.faces()``).

    Raises:
        InputError: The problem's forced faces name other arms than the robot's.
    """
    arms = robot.arms
    problem = problem.for_robot(robot)  # no-op for a planner's problem: its palm radius is resolved
    forced = problem.forced_faces(arms)
    mu, a, inset = problem.mu, problem.palm_radius, problem.inset_m
    face = faces if faces is not None else {f.name: f for f in problem.box.faces()}
    inside_robot = fixed_body_contacts(robot, problem.box)
    table = table_screen(robot, problem)
    pairs = FACE_PAIRS if forced is None else [(forced[arms[0]], forced[arms[1]])]
    names = list(face)
    distances = reach_distances(robot, [face[name] for name in names], inset).tolist()
    reaches = {(arm, name): _out_of_reach_reason(arm, face[name], distances[i][j], robot.reach_spheres[arm][1])
               for i, arm in enumerate(arms) for j, name in enumerate(names)
               if distances[i][j] > robot.reach_spheres[arm][1]}

    to_solve, skipped = [], []
    for pair in pairs:
        width = face[pair[0]].width
        bound = face_pair_bound(width, mu, a)
        reason = ""
        if inside_robot:
            reason = f"the box intersects the robot's fixed body ({', '.join(inside_robot)})"
        elif width <= 2.0 * a / mu:
            reason = (f"too narrow: faces {pair[0]}/{pair[1]} are {width:.4g} m apart, no wider than "
                      f"2a/mu = {2.0 * a / mu:.4g} m, so no FCGC exists (paper eq 45a)")
        else:
            for name in pair:
                ex, ey = face[name].half_extents
                if min(ex, ey) <= inset:
                    reason = (f"face {name} is {2 * ex:.4g} x {2 * ey:.4g} m: too small to keep the palm "
                              f"centre {inset:.4g} m inside its edges")
                    break
        for assignment in ([pair, pair[::-1]] if forced is None else [pair]):
            faces = dict(zip(arms, assignment, strict=True))
            why = reason or blocked_by_table(table, faces) or next(
                (r for arm, name in faces.items() if (r := reaches.get((arm, name)))), "")
            candidate = Candidate(faces=faces, width_m=width, bound_m=bound,
                                  outcome=CandidateOutcome.SKIPPED if why else CandidateOutcome.PENDING, reason=why)
            (skipped if why else to_solve).append(candidate)

    rest_palms = robot.rest_palm_centres
    centres = {name: f.T_world_face[:3, 3].tolist() for name, f in face.items()}
    rest = {(arm, name): math.dist(centres[name], rest_palms[arm]) for arm in arms for name in names}
    to_solve.sort(key=lambda c: (-c.bound_m, sum(rest[arm, c.faces[arm]] for arm in arms)))
    return to_solve, skipped


def out_of_reach(robot: RobotModel, faces: dict[str, Face], inset: float) -> str:
    """Why an arm provably cannot put its palm centre on its face ("" if it may)."""
    for arm, face in faces.items():
        distance, radius = float(reach_distances(robot, [face], inset, (arm,))[0, 0]), robot.reach_spheres[arm][1]
        if distance > radius:
            return _out_of_reach_reason(arm, face, distance, radius)
    return ""


def reach_distances(robot: RobotModel, faces: list[Face], inset: float,
                    arms: tuple[str, ...] | None = None) -> np.ndarray:
    """(arms, faces) the distance [m] from each arm's reach sphere's centre (its first joint) to each face inset by
    ``inset``: beyond the sphere's radius, the arm cannot put its palm centre on the face; ``arms`` default:
    ``robot.arms``."""
    arms = robot.arms if arms is None else arms
    shoulders = np.array([robot.reach_spheres[arm][0] for arm in arms])
    frames = np.array([f.T_world_face for f in faces])
    local = np.einsum("fji,afj->afi", frames[:, :3, :3], shoulders[:, None, :] - frames[None, :, :3, 3])  # R^T (s - o)
    half = np.maximum(np.array([f.half_extents for f in faces]) - inset, 0.0)  # each face inset by ``inset``
    side = local[..., :2] - np.minimum(np.maximum(local[..., :2], -half), half)  # from its nearest point
    return np.sqrt(side[..., 0] * side[..., 0] + side[..., 1] * side[..., 1] + local[..., 2] * local[..., 2])


def _out_of_reach_reason(arm: str, face: Face, distance: float, radius: float) -> str:
    return (f"out of reach: face {face.name} is {distance:.3f} m from the {arm} arm's first joint, "
            f"beyond the {radius:.3f} m its palm centre can reach")


TABLE_TOLERANCE_M = 1e-3
"""How far [m] a box corner may lie below the table plane (and a face from it) and still
count as standing (resting) on the table, not passing through it."""


def table_screen(robot: RobotModel, problem: GraspProblem) -> dict[str, dict[str, str]]:
    """What the problem's table rules out before any solve: per arm, ``{face: reason}``.

    Empty without a table. Three proven-hopeless cases, each with its reason:

    - the box passes more than :data:`TABLE_TOLERANCE_M` through the table (its lowest
      corner below the table plane): every face of every arm, with the depth;
    - a face lies in the table plane (the box stands on it): no palm fits in between;
    - a face on which even the highest allowed palm placement (the centre the inset
      inside the face's edges) puts the palm disk (the problem's palm radius, and the
      arm's palm thickness behind the contact face) below the table: the palm would dip
      into it, which the verification's collision check refuses.
    """
    height = problem.obstacles.table_height_m
    if height is None:
        return {}
    box = problem.box
    lowest = box.lowest_z
    depth = height - lowest
    if depth > TABLE_TOLERANCE_M:
        why = (f"the box passes {depth:.3f} m through the table: its lowest corner is at z = {lowest:.3f} m, "
               f"the table top at z = {height:.3f} m")
        logger.info("%s", why)
        return {arm: dict.fromkeys(FACE_NAMES, why) for arm in robot.arms}
    out: dict[str, dict[str, str]] = {arm: {} for arm in robot.arms}
    for f in box.faces():
        T = f.T_world_face
        ex, ey = f.half_extents
        face_corners_z = T[2, 3] + np.abs(T[2, 0]) * ex * np.array([-1, 1, -1, 1]) + \
            np.abs(T[2, 1]) * ey * np.array([-1, -1, 1, 1])
        if np.all(np.abs(face_corners_z - height) <= TABLE_TOLERANCE_M):
            for arm in robot.arms:
                out[arm][f.name] = f"face {f.name} rests on the table (z = {height:.3f} m): no palm fits between them"
            continue
        normal_z = float(T[2, 2])  # the palm's normal on this face (inward)
        hx, hy = max(ex - problem.inset_m, 0.0), max(ey - problem.inset_m, 0.0)
        highest_centre = T[2, 3] + abs(T[2, 0]) * hx + abs(T[2, 1]) * hy
        for arm in robot.arms:
            palm = robot.palms[arm]
            low = (highest_centre - problem.palm_radius * math.sqrt(max(0.0, 1.0 - normal_z ** 2))
                   - palm.thickness_m * max(0.0, normal_z))
            if low < height - TABLE_TOLERANCE_M:
                out[arm][f.name] = (f"face {f.name}: the {arm} palm would dip {height - low:.3f} m into the table "
                                    "wherever it touches the face")
    return out


def blocked_by_table(screen: dict[str, dict[str, str]], faces: dict[str, str]) -> str:
    """Why the table rules out putting each arm on its face (``faces``), "" if it does not
    (``screen`` from :func:`table_screen`)."""
    if not screen:  # (no table: every candidate of every plan asks)
        return ""
    for arm, name in faces.items():
        why = screen.get(arm, {}).get(name, "")
        if why:
            return why
    return ""
