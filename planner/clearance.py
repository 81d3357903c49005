"""Smooth, conservative clearance constraints for the grasp NLP (collision avoidance).

The arms are modelled by the spheres of :mod:`planner.spheres` (each sphere union
contains its link's collision geometry). With ``c`` the required clearance [m]:

- **box and obstacle boxes**: for a sphere (centre ``p``, radius ``R``) and a box (pose
  ``(B, o)``, half sizes ``h``), ``q = B^T (p - o)`` and the six face-plane distances
  ``+-q_i - h_i``. Their maximum is a lower bound of the distance from ``p`` to the box
  (exact in front of a face, smaller near edges and corners), so
  ``max(+-q_i - h_i) - R >= c`` keeps the sphere ``c`` clear. The maximum is smoothed
  from below by ``LSE_k(a) - log(6)/k <= max(a)`` (``k`` = :attr:`ClearanceOptions.sharpness`),
  which keeps the bound conservative and twice differentiable: a signed distance with
  a plain ``max`` or ``|.|`` is not, and IPOPT's Hessian would jump across box edges.
- **table** (the plane ``z = height``): ``p_z - height - R >= c`` for every sphere whose
  height can change (not those on a vertical first joint, whose height is fixed), and for
  each palm disk (radius ``a``, normal ``n``, thickness ``t``) its lowest rim point
  ``c_z - a sqrt(1 - n_z^2)`` (front face) and the same for its back face ``c - t n``.
- **the other arm and the same arm**: ``|p_i - p_j| - R_i - R_j >= c`` for every pair of
  spheres on the two arms, and on links of one arm at least two joints apart (link pairs
  whose geometry or spheres are within ``c`` at the rest posture are left out: such links
  overlap by design, as an SRDF's "Default" pairs).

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
import coal
import numpy as np
import pinocchio as pin

from .exceptions import InputError
from .spheres import SphereModel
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
        self_collision: Also keep links of the same arm apart.
    """

    clearance_m: float = 0.005
    sharpness: float = 1000.0
    self_collision: bool = True

    def __post_init__(self) -> None:
        if as_finite(self.clearance_m, "clearance_m") < 0.0:
            raise InputError("clearance_m", f"must be >= 0 m, got {self.clearance_m!r}")
        as_positive(self.sharpness, "sharpness", unit="1/m")
        if not isinstance(self.self_collision, bool):
            raise InputError("self_collision", f"must be True or False, got {self.self_collision!r}")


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
    """Which sphere pairs and exemptions a robot's clearance constraints use (computed once)."""

    arm_pairs: tuple[tuple[int, int], ...]
    self_pairs: tuple[tuple[int, int], ...]
    palm_exempt: frozenset[int]
    table_exempt: frozenset[int] = frozenset()


def clearance_layout(robot: RobotModel, spheres: SphereModel, options: ClearanceOptions) -> ClearanceLayout:
    """Sphere pairs to keep apart and the spheres exempt from the object box, for ``robot``."""
    model = robot.model
    centres = spheres.world_centres(robot, robot.rest)
    radii = np.array([s.radius for s in spheres.spheres])
    first, second = robot.arms
    index = range(len(spheres.spheres))
    arm_pairs = tuple((i, j) for i in index for j in index
                      if spheres.spheres[i].arm == first and spheres.spheres[j].arm == second)
    self_pairs = []
    if options.self_collision:
        candidates: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for i in index:
            for j in index:
                si, sj = spheres.spheres[i], spheres.spheres[j]
                if j <= i or si.arm != sj.arm or si.geometry == sj.geometry:
                    continue
                if abs(spheres.chain_index[si.joint] - spheres.chain_index[sj.joint]) < 2:
                    continue  # adjacent links touch at their joint
                candidates.setdefault((si.geometry, sj.geometry), []).append((i, j))
        rest_distance = _geometry_distances(robot, list(candidates))
        for pair, sphere_pairs in candidates.items():
            gaps = [np.linalg.norm(centres[i] - centres[j]) - radii[i] - radii[j] for i, j in sphere_pairs]
            # Links whose geometry (or cover) is within the clearance at rest overlap by design
            # (e.g. Baxter's long elbow and forearm cylinders): keeping them would make every
            # posture infeasible. The same rule as an SRDF's "Default" collision pairs.
            if rest_distance[pair] > options.clearance_m and min(gaps) > options.clearance_m:
                self_pairs += sphere_pairs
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
    table_exempt = {i for i in index if spheres.chain_index[spheres.spheres[i].joint] == 0
                    and np.ptp([h[i] for h in heights]) < 1e-9}
    return ClearanceLayout(tuple(arm_pairs), tuple(self_pairs), frozenset(exempt), frozenset(table_exempt))


def _geometry_distances(robot: RobotModel, pairs: list[tuple[str, str]]) -> dict[tuple[str, str], float]:
    """coal distances [m] between named collision geometries at the rest posture."""
    model, geom = robot.model, robot.collision_model
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, data, geom, gdata, robot.configuration(robot.rest))
    out = {}
    for a, b in pairs:
        ia, ib = geom.getGeometryId(a), geom.getGeometryId(b)
        Ta, Tb = gdata.oMg[ia], gdata.oMg[ib]
        ga, gb = geom.geometryObjects[ia].geometry, geom.geometryObjects[ib].geometry
        out[(a, b)] = float(coal.distance(ga, coal.Transform3s(Ta.rotation, Ta.translation),
                                          gb, coal.Transform3s(Tb.rotation, Tb.translation),
                                          coal.DistanceRequest(), coal.DistanceResult()))
    return out


def clearance_expressions(spheres: SphereModel, layout: ClearanceLayout, joint_poses: dict[int, ca.SX],
                          palms: list[ca.SX], box: tuple[ca.SX, ca.SX, ca.SX], table_height: ca.SX | None,
                          obstacles: list[tuple[ca.SX, ca.SX, ca.SX]], palm_radius: ca.SX,
                          palm_thickness: Sequence[float], options: ClearanceOptions) -> list[tuple[str, ca.SX]]:
    """Named constraint expressions ``g >= clearance`` (one per family).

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
    out = []
    B, o, half = box
    terms = [box_distance_lower(c, B, o, half, k) - r for i, (c, r) in enumerate(zip(centres, radii, strict=True))
             if i not in layout.palm_exempt]
    out.append(("clear_box", softmin(ca.vertcat(*terms), k)))
    for n, (Bo, oo, ho) in enumerate(obstacles):
        terms = [box_distance_lower(c, Bo, oo, ho, k) - r for c, r in zip(centres, radii, strict=True)]
        out.append((f"clear_obstacle_{n}", softmin(ca.vertcat(*terms), k)))
    if table_height is not None:
        terms = [c[2] - table_height - r for i, (c, r) in enumerate(zip(centres, radii, strict=True))
                 if i not in layout.table_exempt]
        for T, thickness in zip(palms, palm_thickness, strict=True):
            c, n = T[:3, 3], T[:3, 2]
            rim = palm_radius * ca.sqrt(1.0 - n[2] ** 2 + 1e-12)
            terms += [c[2] - rim - table_height, c[2] - thickness * n[2] - rim - table_height]
        out.append(("clear_table", softmin(ca.vertcat(*terms), k)))

    def pair_terms(pairs):
        return [ca.sqrt(ca.sumsqr(centres[i] - centres[j]) + 1e-12) - radii[i] - radii[j] for i, j in pairs]

    if layout.arm_pairs:
        out.append(("clear_arms", softmin(ca.vertcat(*pair_terms(layout.arm_pairs)), k)))
    if layout.self_pairs:
        out.append(("clear_self", softmin(ca.vertcat(*pair_terms(layout.self_pairs)), k)))
    return out
