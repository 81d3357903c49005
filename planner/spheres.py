"""Sphere models of the arms: a conservative, smooth stand-in for their collision geometry.

The NLP keeps the arms clear of the box, of each other and of obstacles through spheres
attached to the arm joints. Each collision geometry of an arm is cut into ``n`` slabs
along its longest axis and each slab is covered by one sphere:

- ``coal.Cylinder`` (radius r, length L) and ``coal.Capsule``: sphere radius
  ``sqrt(r^2 + (L/2n)^2)`` (plus the capsule's end caps);
- ``coal.Box``: the slab's corners;
- ``coal.Sphere``: itself;
- meshes (``BVHModel``) and other shapes: the slab's part of the surface, i.e. the
  triangle vertices inside the slab and the points where triangle edges cross its two
  bounding planes; a sphere that holds the surface of a slab holds the solid in it too
  (every line across the slab, inside the solid, ends on that surface).

So every sphere union *contains* its geometry: a sphere clearance is a lower bound on the
true clearance (tested against coal's distances). ``n = ceil(L / r_cross)`` keeps each
sphere within about 12 % of the cross-section radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .robot_model import RobotModel


@dataclass(frozen=True)
class Sphere:
    """One sphere of an arm's model.

    Attributes:
        geometry: Name of the collision geometry it covers.
        joint: Pinocchio joint id the geometry moves with.
        arm: Arm name.
        centre: Centre in the joint's frame [m], shape (3,).
        radius: Radius [m].
    """

    geometry: str
    joint: int
    arm: str
    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class SphereModel:
    """The spheres of both arms of a robot.

    Attributes:
        spheres: All spheres of both arms (the palm disks are not among them: see
            :func:`sphere_model`).
        chain_index: Per pinocchio joint id, its position along its arm's chain (0 = first joint).
    """

    spheres: tuple[Sphere, ...]
    chain_index: dict[int, int]

    def of_arm(self, arm: str) -> tuple[Sphere, ...]:
        """The spheres of ``arm``."""
        return tuple(s for s in self.spheres if s.arm == arm)

    def world_centres(self, robot: RobotModel, theta: np.ndarray) -> np.ndarray:
        """World positions (N, 3) of the sphere centres at the joint vector ``theta`` (pinocchio FK)."""
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.configuration(theta))
        return np.array([data.oMi[s.joint].act(s.centre) for s in self.spheres])


def cover_geometry(geometry: coal.CollisionGeometry) -> list[tuple[np.ndarray, float]]:
    """Spheres ``(centre, radius)`` in the geometry's own frame whose union contains it."""
    if isinstance(geometry, coal.Sphere):
        return [(np.zeros(3), float(geometry.radius))]
    if isinstance(geometry, coal.Cylinder | coal.Capsule):
        r, half = float(geometry.radius), float(geometry.halfLength)
        n = max(1, math.ceil(2.0 * half / r))
        slab = half / n
        radius = math.hypot(r, slab)
        out = [(np.array([0.0, 0.0, -half + (2 * k + 1) * slab]), radius) for k in range(n)]
        if isinstance(geometry, coal.Capsule):  # the hemispherical caps
            out += [(np.array([0.0, 0.0, -half]), r), (np.array([0.0, 0.0, half]), r)]
        return out
    if isinstance(geometry, coal.Box):
        half = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        return _cover_points_by_slabs(corners, None)
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), dtype=float)
        triangles = np.array([[t[0], t[1], t[2]] for t in
                              (geometry.tri_indices(i) for i in range(geometry.num_tris))], dtype=int)
        return _cover_points_by_slabs(vertices, triangles)
    geometry.computeLocalAABB()  # any other shape: its bounding box
    box = geometry.aabb_local
    lo, hi = np.asarray(box.min_), np.asarray(box.max_)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return _cover_points_by_slabs(corners, None)


def _cover_points_by_slabs(vertices: np.ndarray, triangles: np.ndarray | None) -> list[tuple[np.ndarray, float]]:
    """Slab spheres along the longest axis for a convex point set (no triangles) or a triangle mesh."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    axis = int(np.argmax(hi - lo))
    others = [i for i in range(3) if i != axis]
    length = float(hi[axis] - lo[axis])
    cross = 0.5 * float(np.max(hi[others] - lo[others]))
    n = max(1, math.ceil(length / max(cross, 1e-6)))
    cuts = np.linspace(lo[axis], hi[axis], n + 1)
    if triangles is None:  # a box: the corners of each slab are those of a sub-box
        edges_a = edges_b = np.empty((0, 3))
    else:
        edges_a = vertices[np.concatenate([triangles[:, 0], triangles[:, 1], triangles[:, 2]])]
        edges_b = vertices[np.concatenate([triangles[:, 1], triangles[:, 2], triangles[:, 0]])]
    out = []
    for k in range(n):
        z0, z1 = cuts[k], cuts[k + 1]
        if triangles is None:
            sub_lo, sub_hi = lo.copy(), hi.copy()
            sub_lo[axis], sub_hi[axis] = z0, z1
            points = np.array([[x, y, z] for x in (sub_lo[0], sub_hi[0]) for y in (sub_lo[1], sub_hi[1])
                               for z in (sub_lo[2], sub_hi[2])])
        else:
            inside = vertices[(vertices[:, axis] >= z0) & (vertices[:, axis] <= z1)]
            crossings = [inside]
            for plane in (z0, z1):
                da, db = edges_a[:, axis] - plane, edges_b[:, axis] - plane
                hit = (da * db < 0.0)
                t = da[hit] / (da[hit] - db[hit])
                crossings.append(edges_a[hit] + t[:, None] * (edges_b[hit] - edges_a[hit]))
            points = np.concatenate(crossings)
            if points.size == 0:
                continue
        centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
        centre[axis] = 0.5 * (z0 + z1)
        radius = float(np.max(np.linalg.norm(points - centre, axis=1)))
        out.append((centre, radius * (1.0 + 1e-9) + 1e-9))
    return out


def sphere_model(robot: RobotModel) -> SphereModel:
    """The :class:`SphereModel` of ``robot``'s arms (read it as ``robot.spheres``: built once per model).

    Covers every collision geometry that moves with an arm joint except the palm disks:
    a disk of radius ``a`` would need spheres of radius about ``a`` bulging out of its
    contact face into the box. The palms are constrained exactly instead (their contact
    with the faces, and the table plane against their rim), and the verification checks
    them against the other arm and the obstacles with their real shape.
    """
    joint_arm, chain_index = {}, {}
    for arm in robot.arms:
        for k, j in enumerate(robot.arm_chain[arm]):
            joint_arm[j] = arm
            chain_index[j] = k
    palms = {palm.frame for palm in robot.palms.values()}
    spheres = []
    for obj in robot.collision_model.geometryObjects:
        arm = joint_arm.get(int(obj.parentJoint))
        if arm is None or obj.name in palms:
            continue
        M = obj.placement
        for centre, radius in cover_geometry(obj.geometry):
            spheres.append(Sphere(obj.name, int(obj.parentJoint), arm, M.act(centre), radius))
    return SphereModel(spheres=tuple(spheres), chain_index=chain_index)
