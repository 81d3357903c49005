"""Smooth, conservative clearance constraints for the grasp NLP (collision avoidance).

The robot is modelled by the spheres of :mod:`planner.spheres` (each sphere union contains
its link's collision geometry), each palm disk by seven spheres at the problem's palm
radius (:func:`planner.spheres.palm_spheres`); the fixed body's spheres stay where they are
(its blunt parts are boxes).
With ``c`` the required clearance [m]:

- **box and obstacle boxes**: for a sphere (centre ``p``, radius ``R``) and a box (pose
  ``(B, o)``, half sizes ``h``), ``q = B^T (p - o)`` and the six face-plane distances
  ``+-q_i - h_i``. Their maximum is a lower bound of the distance from ``p`` to the box
  (exact in front of a face, smaller near edges and corners), so
  ``max(+-q_i - h_i) - R >= c`` keeps the sphere ``c`` clear. The maximum is smoothed
  from below by ``LSE_k(a) - log(6)/k <= max(a)`` (``k`` = :attr:`ClearanceOptions.sharpness`),
  which keeps the bound conservative and twice differentiable: a signed distance with
  a plain ``max`` or ``|.|`` is not, and IPOPT's Hessian would jump across box edges.
  Arm spheres only: the fixed body cannot move away (a box inside it is refused before any
  solve), and the palms are held on their faces exactly.
- **table** (the plane ``z = height``): ``p_z - height - R >= c`` for every arm sphere whose
  height can change (not those on a vertical first joint, whose height is fixed), and for
  each palm disk (radius ``a``, normal ``n``, thickness ``t``) its lowest rim point
  ``c_z - a sqrt(1 - n_z^2)`` (front face) and the same for its back face ``c - t n``.
- **the robot against itself**: ``|p_i - p_j| - R_i - R_j >= c`` for the spheres of every
  pair of geometries the robot checks, and the box bound above against the fixed body's
  boxes (:attr:`RobotModel.collision_pairs
  <planner.robot_model.RobotModel.collision_pairs>`: its SRDF, or adjacent links and pairs
  touching at rest left out, decided on the real geometry with coal, never on the
  spheres), one row per kind: ``clear_arms`` (one arm against the other), ``clear_self``
  (an arm against itself) and ``clear_body`` (an arm against the fixed body). Sphere pairs
  that no posture brings within the clearance are left out: each arm sphere stays within a
  proven distance of its arm's first joint (the link offsets up to its joint plus its own
  offset).

Each family is aggregated into one constraint with the smooth minimum
``softmin_k(d) = -log(sum exp(-k d_i))/k <= min(d)`` (evaluated with the usual shift for
stability), so the aggregate is conservative too and the NLP grows by a handful of rows.
Spheres of geometry that moves with the palm and lies wholly behind its contact plane
(the wrist and flange behind the palm) are exempt from the object box: when the palm lies
on its face, the box is in front of that plane, so such geometry cannot reach it, however
its covering spheres bulge. The verification still checks every link against the real
collision meshes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .collision_pairs import PairKind
from .exceptions import InputError
from .spheres import SphereModel, palm_spheres
from .validation import as_finite, as_positive

if TYPE_CHECKING:
    from .robot_model import RobotModel


@dataclass(frozen=True)
class ClearanceOptions:
    """Options of the collision-avoidance constraints.

    Attributes:
        clearance_m: Required clearance [m] between arm spheres and the box, obstacles,
            the table and each other. The spheres themselves are up to ~12 % of a link's
            radius larger than the link, so the true clearance is larger still; 5 mm (not
            1 cm) because a UR5's wrist sits about 15 mm from the face its palm lies on.
        sharpness: ``k`` [1/m] of the smooth max / min; the aggregate is at most
            ``log(N)/k`` more conservative than the hard minimum over ``N`` terms
            (N = 900 arm pairs: 6.8 mm if all were equally close; a few mm in practice).
        self_collision: Also keep each arm clear of itself and of the robot's fixed body
            (``clear_self``, ``clear_body``); the two arms are kept apart either way.
        elastic_weight: ``rho`` [1/m] of the elastic clearance NLP the planner solves where the
            optimum without the rows collides (:meth:`planner.nlp.GraspNLP.solve_elastic`):
            each clearance row may fall short by a slack ``sigma >= 0`` at a cost of
            ``rho sigma`` in the objective (the margin counts in palm radii, so at 100 one
            centimetre of slack costs as much as one palm radius of margin), and the real
            meshes decide. None: the hard clearance NLP (every row must hold) instead.
        pruned_hessian: IPOPT's Hessian evaluates each clearance row's terms only near the row's
            minimum (:mod:`planner.clearance_hessian`: the terms left out weigh under ``exp(-40)``);
            False: casadi's Hessian of every term (the reference it is tested against). The two agree to
            rounding, but the last bits can send IPOPT down another path in an ill-conditioned clearance
            solve, either way (``python -m planner.benchmarks.clearance_hessian``).
        pruned_jacobian: The rows' Jacobian (IPOPT's ``jac_g``) through the poses of the links: one reverse
            sweep per row over its terms in the poses, times the kinematics' Jacobian
            (:mod:`planner.clearance_hessian`); False: casadi's Jacobian of every term in the joint angles.
    """

    clearance_m: float = 0.005
    sharpness: float = 1000.0
    self_collision: bool = True
    elastic_weight: float | None = 100.0
    pruned_hessian: bool = True
    pruned_jacobian: bool = True

    def __post_init__(self) -> None:
        if as_finite(self.clearance_m, "clearance_m") < 0.0:
            raise InputError("clearance_m", f"must be >= 0 m, got {self.clearance_m!r}")
        as_positive(self.sharpness, "sharpness", unit="1/m")
        if not isinstance(self.self_collision, bool):
            raise InputError("self_collision", f"must be True or False, got {self.self_collision!r}")
        if self.elastic_weight is not None:
            as_positive(self.elastic_weight, "elastic_weight", unit="1/m")
        for name in ("pruned_hessian", "pruned_jacobian"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(name, f"must be True or False, got {getattr(self, name)!r}")


def softmin(values: ca.SX, k: float) -> ca.SX:
    """Smooth lower bound of ``min(values)``: ``-log(sum(exp(-k v)))/k``, shifted for stability."""
    m = ca.mmin(values)
    return m - ca.log(ca.sum1(ca.exp(-k * (values - m)))) / k


def softmax_lower(values: ca.SX, k: float) -> ca.SX:
    """Smooth lower bound of ``max(values)``: ``LSE_k(values) - log(n)/k``."""
    m = ca.mmax(values)
    return m + ca.log(ca.sum1(ca.exp(k * (values - m)))) / k - math.log(values.numel()) / k


def box_distance_lower(p: ca.SX, B: ca.SX, o: ca.SX, half: ca.SX, k: float) -> ca.SX:
    """Smooth lower bound [m] of the distance from point ``p`` to a box (negative inside)."""
    q = ca.mtimes(B.T, p - o)
    return softmax_lower(ca.vertcat(q - half, -q - half), k)


def box_distance_lower_numeric(p: np.ndarray, B: np.ndarray, o: np.ndarray, half: np.ndarray, k: float) -> float:
    """Numeric twin of :func:`box_distance_lower` (for tests and reports)."""
    q = B.T @ (np.asarray(p) - o)
    a = np.r_[q - half, -q - half]
    m = a.max()
    return float(m + np.log(np.exp(k * (a - m)).sum()) / k - math.log(a.size) / k)


@dataclass(frozen=True)
class ClearanceLayout:
    """Which sphere pairs and exemptions a robot's clearance constraints use (computed once).

    Indices run over the arm spheres (``robot.spheres.spheres``, ``0 .. n_arm - 1``), then
    the fixed body's boxes (``robot.spheres.fixed``, ``n_fixed`` of them), then its spheres
    (``robot.spheres.fixed_spheres``), then :data:`PALM_SPHERES` spheres per palm disk in
    the robot's arm order (:func:`planner.spheres.palm_spheres`); a body pair is (sphere,
    box) or (sphere, sphere).

    Attributes:
        arm_pairs: Sphere pairs of one arm against the other (palms included).
        self_pairs: Sphere pairs of an arm against itself.
        palm_exempt: Arm spheres exempt from the object box (rigidly behind a palm).
        table_exempt: Arm spheres whose height no joint changes.
        body_pairs: (Sphere, box or sphere) pairs of an arm against the fixed body.
        n_arm: Number of arm spheres.
        n_fixed: Number of fixed-body boxes.
    """

    arm_pairs: tuple[tuple[int, int], ...]
    self_pairs: tuple[tuple[int, int], ...]
    palm_exempt: frozenset[int]
    table_exempt: frozenset[int] = frozenset()
    body_pairs: tuple[tuple[int, int], ...] = ()
    n_arm: int = 0
    n_fixed: int = 0


PALM_SPHERES = 7
"""Spheres per palm disk (:func:`planner.spheres.palm_spheres`)."""


def clearance_layout(robot: RobotModel, spheres: SphereModel, options: ClearanceOptions) -> ClearanceLayout:
    """Sphere pairs to keep apart and the spheres exempt from the object box, for ``robot``."""
    model = robot.model
    n_arm, n_fixed = len(spheres.spheres), len(spheres.fixed)
    parts = (*spheres.spheres, *spheres.fixed, *spheres.fixed_spheres)
    index: dict[str, list[int]] = {}
    for i, s in enumerate(parts):
        index.setdefault(s.geometry, []).append(i)
    n_robot = len(parts)
    for k, arm in enumerate(robot.arms):
        first = n_robot + PALM_SPHERES * k
        index[robot.palms[arm].frame] = list(range(first, first + PALM_SPHERES))
    # Per part, where it is and how far it reaches around that point (a box: its circumscribed ball).
    radius = [s.radius for s in spheres.spheres] + [float(np.linalg.norm(b.half_size)) for b in spheres.fixed] \
        + [s.radius for s in spheres.fixed_spheres]
    fixed_at = [b.T_world_box[:3, 3] for b in spheres.fixed] + [s.centre for s in spheres.fixed_spheres]
    arm_of = [s.arm for s in spheres.spheres]
    reach, origin, c = spheres.reach_m, spheres.reach_origin, options.clearance_m

    def reachable(i: int, j: int) -> bool:
        """Whether some posture may bring arm sphere i within the clearance of part j (palm spheres: always)."""
        if i >= n_robot or j >= n_robot:
            return True
        if j >= n_arm:  # a part of the fixed body
            near = float(np.linalg.norm(fixed_at[j - n_arm] - origin[arm_of[i]]))
        else:
            near = float(np.linalg.norm(origin[arm_of[j]] - origin[arm_of[i]])) - reach[j]
        return near - reach[i] - radius[i] - radius[j] <= c

    palm_frames = {palm.frame for palm in robot.palms.values()}
    pairs: dict[PairKind, list[tuple[int, int]]] = {kind: [] for kind in PairKind}
    for pair in robot.collision_pairs.checked:
        if pair.kind is not PairKind.ARMS and not options.self_collision:
            continue
        if pair.kind is PairKind.ARMS and {pair.first, pair.second} & palm_frames:
            # The palms hold opposite faces of the box: the other arm reaches a palm only past the
            # box, which its own rows keep clear (the verification checks the pair on the meshes).
            continue
        pairs[pair.kind] += [(i, j) for i in index.get(pair.first, ()) for j in index.get(pair.second, ())
                             if reachable(i, j)]
    exempt = set()
    geometries = {obj.name: obj for obj in robot.collision_model.geometryObjects}
    for arm in robot.arms:
        frame = model.frames[robot.palms[arm].frame_id]
        for i, s in enumerate(spheres.spheres):
            if s.joint != frame.parentJoint:
                continue
            # Geometry rigidly behind the palm's contact plane stays outside the box (the box lies
            # in front of that plane when the palm is on its face), however its spheres bulge.
            obj = geometries[s.geometry]
            obj.geometry.computeLocalAABB()
            box = obj.geometry.aabb_local
            corners = np.array([[x, y, z] for x in (box.min_[0], box.max_[0]) for y in (box.min_[1], box.max_[1])
                                for z in (box.min_[2], box.max_[2])])
            in_palm = [frame.placement.actInv(obj.placement.act(c))[2] for c in corners]
            if max(in_palm) <= 0.0:
                exempt.add(i)
    # Spheres whose height no joint changes (on a first joint with a vertical axis, like the
    # shoulders of all three built-in robots) keep their height above a table whatever the
    # posture: the constraint would be a constant, violated where the covering spheres bulge
    # below a link that sits on the mounting surface. The verification checks the real links.
    heights = []
    for delta in (0.0, 0.7, -1.3):
        theta = robot.rest.copy()
        theta[[robot.model.joints[robot.arm_chain[arm][0]].idx_v for arm in robot.arms]] += delta
        heights.append(spheres.world_centres(robot, theta)[:, 2])
    table_exempt = {i for i in range(n_arm) if spheres.chain_index[spheres.spheres[i].joint] == 0
                    and np.ptp([h[i] for h in heights]) < 1e-9}
    return ClearanceLayout(arm_pairs=tuple(pairs[PairKind.ARMS]), self_pairs=tuple(pairs[PairKind.SELF]),
                           palm_exempt=frozenset(exempt), table_exempt=frozenset(table_exempt),
                           body_pairs=tuple(pairs[PairKind.BODY]), n_arm=n_arm, n_fixed=n_fixed)


def clearance_terms(spheres: SphereModel, layout: ClearanceLayout, joint_poses: dict[int, ca.SX],
                    palms: list[ca.SX], box: tuple[ca.SX, ca.SX, ca.SX], table_height: ca.SX | None,
                    obstacles: list[tuple[ca.SX, ca.SX, ca.SX]], palm_radius: ca.SX,
                    palm_thickness: Sequence[float], options: ClearanceOptions) -> list[tuple[str, list[ca.SX]]]:
    """Per family, its name and its terms: lower bounds of the distances [m] whose smooth minimum is the row.

    Args:
        spheres: The robot's sphere model.
        layout: Its pairs and exemptions (:func:`clearance_layout`).
        joint_poses: 4x4 SX world pose of each pinocchio joint id that carries spheres.
        palms: 4x4 SX world poses of the two palms (robot arm order).
        box: The object box ``(B, o, half)`` (3x3, 3, 3 SX parameters).
        table_height: SX parameter of the table plane height, or None without a table.
        obstacles: Further boxes ``(B, o, half)``.
        palm_radius: SX parameter ``a`` [m].
        palm_thickness: Thickness [m] of each palm disk (robot arm order).
        options: The clearance options.
    """
    k = options.sharpness
    centres, radii = [], []
    for s in spheres.spheres:
        T = joint_poses[s.joint]
        centres.append(ca.mtimes(T[:3, :3], ca.DM(s.centre)) + T[:3, 3])
        radii.append(s.radius)
    n_arm = len(centres)
    robot_centres, robot_radii = list(centres), list(radii)  # + None per fixed box, the fixed spheres, the palms
    robot_centres += [None] * len(spheres.fixed) + [ca.DM(s.centre) for s in spheres.fixed_spheres]
    robot_radii += [None] * len(spheres.fixed) + [s.radius for s in spheres.fixed_spheres]
    for T, thickness in zip(palms, palm_thickness, strict=True):
        for offset, r in palm_spheres(palm_radius, thickness):
            robot_centres.append(ca.mtimes(T[:3, :3], ca.vertcat(*offset)) + T[:3, 3])
            robot_radii.append(r)
    out = []
    B, o, half = box
    terms = [box_distance_lower(c, B, o, half, k) - r for i, (c, r) in enumerate(zip(centres, radii, strict=True))
             if i not in layout.palm_exempt]
    out.append(("clear_box", terms))
    for n, (Bo, oo, ho) in enumerate(obstacles):
        terms = [box_distance_lower(c, Bo, oo, ho, k) - r for c, r in zip(centres, radii, strict=True)]
        out.append((f"clear_obstacle_{n}", terms))
    if table_height is not None:
        terms = [c[2] - table_height - r for i, (c, r) in enumerate(zip(centres, radii, strict=True))
                 if i not in layout.table_exempt]
        for T, thickness in zip(palms, palm_thickness, strict=True):
            c, n = T[:3, 3], T[:3, 2]
            rim = palm_radius * ca.sqrt(1.0 - n[2] ** 2 + 1e-12)
            terms += [c[2] - rim - table_height, c[2] - thickness * n[2] - rim - table_height]
        out.append(("clear_table", terms))

    def pair_terms(pairs):
        return [ca.sqrt(ca.sumsqr(robot_centres[i] - robot_centres[j]) + 1e-12) - robot_radii[i] - robot_radii[j]
                for i, j in pairs]

    n_boxes = len(spheres.fixed)

    def body_terms(pairs):
        out = pair_terms([(i, j) for i, j in pairs if j >= n_arm + n_boxes])
        for i, j in pairs:
            if j < n_arm + n_boxes:
                box = spheres.fixed[j - n_arm]
                T = box.T_world_box
                out.append(box_distance_lower(robot_centres[i], ca.DM(T[:3, :3]), ca.DM(T[:3, 3]),
                                              ca.DM(box.half_size), k) - robot_radii[i])
        return out

    if n_arm != layout.n_arm or len(spheres.fixed) != layout.n_fixed:
        raise InputError("layout", "was computed for another sphere model")
    for name, terms in (("clear_arms", pair_terms(layout.arm_pairs)), ("clear_self", pair_terms(layout.self_pairs)),
                        ("clear_body", body_terms(layout.body_pairs))):
        if terms:
            out.append((name, terms))
    return out
