"""Sphere models of the robot: a conservative, smooth stand-in for its collision geometry.

The NLP keeps the arms clear of the box, of obstacles, of each other, of themselves and of
the robot's fixed body (torso, pelvis, legs, head, pedestal) through spheres: those of an
arm link move with its joint, those of the fixed body stay where they are (and a large,
blunt fixed part that spheres fit badly, like Baxter's pedestal, is held by boxes
instead). Each geometry is covered by spheres whose union *contains* it:

- ``coal.Sphere``: itself;
- ``coal.Cylinder`` (radius r, length L) and ``coal.Capsule``: ``n`` slabs along the
  axis, sphere radius ``sqrt(r^2 + (L/2n)^2)`` (plus the capsule's end caps);
- ``coal.Box``, meshes (``BVHModel``) and other shapes (their bounding box): the surface,
  cut into *rods*: a grid of cells over the geometry's two longest extents, each cell
  spanning the whole third, shortest extent; or into slabs along the longest extent (one
  rod across the whole cross-section), which fit round links better: rods are kept when
  their union takes at most :data:`RODS_VOLUME_RATIO` of the slabs' volume. Each rod gets
  a nearly smallest ball (Badoiu-Clarkson) around its part of the surface: the triangle
  vertices in it, the points where triangle edges cross its side planes, and the points
  where the triangles meet its edge lines. A rod's part of the solid lies in the convex
  hull of its part of the surface (every line through the solid along the free axis stays
  in the rod and ends on the surface), so the ball holds that part of the solid too.

The covers follow the real geometry: for a link that is flat or wider than it is thick, a
sphere per rod is far tighter than one per cross-section. The median distance from an arm
link to its cover's surface (:func:`bulge_m`; the tests bound it) is 10 mm on the UR5, 22
mm on the Panda and 16 mm on Talos's arms, against 17 and 32 mm for the slabs of the first
version. So a sphere clearance is a lower bound on the true clearance (tested against
coal's distances) that rejects fewer postures the real geometry allows; the planner keeps
a posture the meshes show free however the spheres overlap (:mod:`planner.lazy_clearance`).

A fixed-body geometry whose boxes (:func:`cover_boxes`: a few slabs along the longest axis
of its own frame or of its principal axes, whichever makes the smaller boxes, each slab's
box the bounding box of that slab's part of the surface) take less than half the volume of
its spheres is held by those boxes: a box is exact where a sphere bulges most, on the flat
faces of a pedestal. A box term costs the NLP about five sphere terms, hence the bar, and
only geometry at least :data:`BOX_MIN_EXTENT_M` across gets boxes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .robot_model import RobotModel

ROD_CELLS = 4
"""About how many rods a mesh or box is cut into at least (more for long links: a rod is
never narrower than the geometry's thickness)."""

RODS_VOLUME_RATIO = 0.8
"""Rods replace slabs when their union takes at most this share of the slabs' volume."""
BOX_VOLUME_RATIO = 0.5
"""A fixed-body geometry is held by boxes when they take at most this share of its spheres' volume ..."""
BOX_MIN_EXTENT_M = 0.3
"""... and it is at least this large [m] (a box term costs the NLP about five sphere terms)."""

_BALL_ITERATIONS = 200
_PALM_RING = 6  # spheres around the centre one: 7 disks of radius a/2 cover a disk of radius a


@dataclass(frozen=True)
class Sphere:
    """One sphere of the robot's model.

    Attributes:
        geometry: Name of the collision geometry it covers.
        joint: Pinocchio joint id the geometry moves with (0 for the fixed body).
        arm: Arm name, or None for the robot's fixed body.
        centre: Centre in the joint's frame [m], shape (3,) (the world frame for the fixed body).
        radius: Radius [m].
    """

    geometry: str
    joint: int
    arm: str | None
    centre: np.ndarray
    radius: float


@dataclass(frozen=True)
class FixedBox:
    """A box holding part of the robot's fixed body.

    Attributes:
        geometry: Name of the collision geometry it holds (part of).
        T_world_box: Pose (4, 4) of the box's centre and axes in the world frame.
        half_size: Half edge lengths [m], shape (3,).
    """

    geometry: str
    T_world_box: np.ndarray
    half_size: np.ndarray


@dataclass(frozen=True)
class SphereModel:
    """The spheres of a robot.

    Attributes:
        spheres: The spheres of both arms (the palm disks are not among them: see
            :func:`sphere_model` and :func:`palm_spheres`).
        chain_index: Per pinocchio joint id, its position along its arm's chain (0 = first joint).
        fixed_spheres: The spheres of the rest of the fixed body, centres in the world frame
            (``joint`` 0, ``arm`` None).
        fixed: The boxes holding the blunt parts of the fixed body (a pedestal), in the world frame.
        reach_m: Per sphere of :attr:`spheres`, a bound on the distance of its centre from its
            arm's first joint origin [m] (the link offsets up to its joint plus its offset: any
            posture), and per arm that origin (``reach_origin``); inf with a prismatic joint.
    """

    spheres: tuple[Sphere, ...]
    chain_index: dict[int, int]
    fixed: tuple[FixedBox, ...] = ()
    fixed_spheres: tuple[Sphere, ...] = ()
    reach_m: tuple[float, ...] = ()
    reach_origin: dict[str, np.ndarray] = field(default_factory=dict)

    def of_arm(self, arm: str) -> tuple[Sphere, ...]:
        """The spheres of ``arm``."""
        return tuple(s for s in self.spheres if s.arm == arm)

    def world_centres(self, robot: RobotModel, theta: np.ndarray) -> np.ndarray:
        """World positions (N, 3) of the arm sphere centres at the joint vector ``theta`` (pinocchio FK)."""
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.configuration(theta))
        return np.array([data.oMi[s.joint].act(s.centre) for s in self.spheres])


def palm_spheres(radius_m, thickness_m: float) -> list[tuple[tuple, object]]:
    """Spheres ``(centre in the palm frame, radius)`` holding a palm disk of ``radius_m`` whose body lies
    behind its contact face (``z`` in ``[-thickness_m, 0]``): the centre one and six on a ring at
    ``sqrt(3)/2`` of the radius, each of radius ``sqrt((a/2)^2 + (t/2)^2)`` (seven disks of radius a/2
    cover a disk of radius a). Works with numbers or CasADi expressions for the radius."""
    z = -0.5 * thickness_m
    r = (0.25 * radius_m**2 + 0.25 * thickness_m**2) ** 0.5
    ring = 0.5 * math.sqrt(3.0)
    out = [((0.0, 0.0, z), r)]
    for k in range(_PALM_RING):
        phi = 2.0 * math.pi * k / _PALM_RING
        out.append(((ring * radius_m * math.cos(phi), ring * radius_m * math.sin(phi), z), r))
    return out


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
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), dtype=float)
        triangles = np.array([[t[0], t[1], t[2]] for t in
                              (geometry.tri_indices(i) for i in range(geometry.num_tris))], dtype=int)
        return cover_surface(vertices, triangles)
    if isinstance(geometry, coal.Box):
        half = np.asarray(geometry.halfSide, dtype=float)
        return cover_surface(*_box_surface(-half, half))
    geometry.computeLocalAABB()  # any other shape: its bounding box
    box = geometry.aabb_local
    return cover_surface(*_box_surface(np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)))


def _box_surface(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners and 12 triangles of an axis-aligned box."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=int)


def cover_surface(vertices: np.ndarray, triangles: np.ndarray,
                  cells: int = ROD_CELLS) -> list[tuple[np.ndarray, float]]:
    """Spheres of a closed triangle surface (see the module docstring): ``(centre, radius)`` list.

    Two covers are made, and rods are kept when their union is clearly smaller (at most
    :data:`RODS_VOLUME_RATIO` of the slabs', volumes estimated on 4000 fixed sample points):
    rods over the two longest extents (grid spacing the larger
    of the thickness and ``sqrt(length * width / cells)``), and slabs along the longest
    extent (one rod across the whole cross-section, slabs half the cross-section thick),
    which fit round links better.

    Args:
        vertices: (m, 3) vertex positions [m].
        triangles: (k, 3) vertex indices.
        cells: About how many rods at least.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    extent = hi - lo
    a, b, _ = (int(i) for i in np.argsort(-extent, kind="stable"))  # the rods span the third, shortest axis
    spacing = max(float(np.min(extent)), math.sqrt(extent[a] * extent[b] / cells), 1e-6)
    rods = _rods(vertices, triangles, a, b, math.ceil(extent[a] / spacing - 1e-9),
                 math.ceil(extent[b] / spacing - 1e-9))
    slabs = _rods(vertices, triangles, a, b, math.ceil(extent[a] / max(0.5 * extent[b], 1e-6) - 1e-9), 1)
    # Rods cost more spheres (and the NLP more pairs): only when they hold the geometry clearly tighter.
    return rods if _union_volume(rods) <= RODS_VOLUME_RATIO * _union_volume(slabs) else slabs


def _rods(vertices: np.ndarray, triangles: np.ndarray, a: int, b: int, n_a: int,
          n_b: int) -> list[tuple[np.ndarray, float]]:
    """One sphere per rod of an ``n_a`` x ``n_b`` grid over axes ``a`` and ``b`` (free along the third)."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cuts_a = np.linspace(lo[a], hi[a], max(1, n_a) + 1)
    cuts_b = np.linspace(lo[b], hi[b], max(1, n_b) + 1)
    points = [vertices]
    starts = vertices[np.concatenate([triangles[:, 0], triangles[:, 1], triangles[:, 2]])]
    ends = vertices[np.concatenate([triangles[:, 1], triangles[:, 2], triangles[:, 0]])]
    for axis, cuts in ((a, cuts_a[1:-1]), (b, cuts_b[1:-1])):  # triangle edges across the inner side planes
        for plane in cuts:
            da, db = starts[:, axis] - plane, ends[:, axis] - plane
            hit = da * db < 0.0
            t = da[hit] / (da[hit] - db[hit])
            points.append(starts[hit] + t[:, None] * (ends[hit] - starts[hit]))
    p0, p1, p2 = (vertices[triangles[:, k]] for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    det = e1[:, a] * e2[:, b] - e2[:, a] * e1[:, b]
    flat = np.abs(det) <= 1e-15  # triangles seen edge-on along the free axis: their edges are counted above
    det = np.where(flat, 1.0, det)
    for xa in cuts_a[1:-1]:  # triangles across the inner edge lines (a, b) = (xa, xb) of the rods
        for xb in cuts_b:
            points.append(_line_hits(p0, e1, e2, det, flat, a, b, xa, xb))
    for xb in cuts_b[1:-1]:
        for xa in cuts_a[[0, -1]]:
            points.append(_line_hits(p0, e1, e2, det, flat, a, b, xa, xb))
    cloud = np.concatenate(points)
    cells = []
    eps = 1e-12
    for k in range(len(cuts_a) - 1):
        in_a = (cloud[:, a] >= cuts_a[k] - eps) & (cloud[:, a] <= cuts_a[k + 1] + eps)
        for m in range(len(cuts_b) - 1):
            cell = cloud[in_a & (cloud[:, b] >= cuts_b[m] - eps) & (cloud[:, b] <= cuts_b[m + 1] + eps)]
            if len(cell):
                cells.append(cell)
    return [(centre, radius * (1.0 + 1e-9) + 1e-9) for centre, radius in enclosing_balls(cells)]


def _line_hits(p0, e1, e2, det, flat, a: int, b: int, xa: float, xb: float) -> np.ndarray:
    """Where the triangles ``p0 + u e1 + w e2`` meet the line ``(x_a, x_b) = (xa, xb)`` along the free axis."""
    ra, rb = xa - p0[:, a], xb - p0[:, b]
    u = (ra * e2[:, b] - rb * e2[:, a]) / det
    w = (rb * e1[:, a] - ra * e1[:, b]) / det
    hit = ~flat & (u >= 0.0) & (w >= 0.0) & (u + w <= 1.0)
    return p0[hit] + u[hit, None] * e1[hit] + w[hit, None] * e2[hit]


def _union_volume(spheres: list[tuple[np.ndarray, float]], samples: int = 4000) -> float:
    """Monte Carlo estimate [m^3] of the volume of a union of spheres (fixed sample points)."""
    centres = np.array([c for c, _ in spheres])
    radii = np.array([r for _, r in spheres])
    lo, hi = (centres - radii[:, None]).min(axis=0), (centres + radii[:, None]).max(axis=0)
    points = lo + (hi - lo) * np.random.default_rng(0).uniform(size=(samples, 3))
    inside = (np.linalg.norm(points[:, None, :] - centres[None], axis=2) <= radii[None]).any(axis=1)
    return float(np.prod(hi - lo) * inside.mean())


def cover_boxes(geometry: coal.CollisionGeometry) -> list[tuple[np.ndarray, np.ndarray]]:
    """Boxes ``(T_geometry_box (4, 4), half sizes)`` whose union contains ``geometry``: 1 to 4 slabs along
    the longest axis of the geometry's frame or of its vertices' principal axes, the fewest whose total
    volume is within 10 % of the smallest of these."""
    if isinstance(geometry, coal.Box):
        return [(np.eye(4), np.asarray(geometry.halfSide, dtype=float))]
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), dtype=float)
        triangles = np.array([[t[0], t[1], t[2]] for t in
                              (geometry.tri_indices(i) for i in range(geometry.num_tris))], dtype=int)
    else:  # a primitive: its bounding box
        geometry.computeLocalAABB()
        box = geometry.aabb_local
        vertices, triangles = _box_surface(np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float))
    centred = vertices - vertices.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2].T  # principal axes as columns
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    options = [_slab_boxes(vertices @ R, triangles, R, n) for n in range(1, 5) for R in (np.eye(3), axes)]
    volumes = [sum(float(np.prod(h)) for _, h in boxes) for boxes in options]
    best = min(volumes)
    return next(boxes for boxes, v in zip(options, volumes, strict=True) if v <= 1.1 * best)


def _slab_boxes(local: np.ndarray, triangles: np.ndarray, R: np.ndarray, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` slab boxes of a surface whose vertices ``local`` are given in the frame with axes ``R``."""
    lo, hi = local.min(axis=0), local.max(axis=0)
    axis = int(np.argmax(hi - lo))
    cuts = np.linspace(lo[axis], hi[axis], n + 1)
    starts = local[np.concatenate([triangles[:, 0], triangles[:, 1], triangles[:, 2]])]
    ends = local[np.concatenate([triangles[:, 1], triangles[:, 2], triangles[:, 0]])]
    points = [local]
    for plane in cuts[1:-1]:
        da, db = starts[:, axis] - plane, ends[:, axis] - plane
        hit = da * db < 0.0
        t = da[hit] / (da[hit] - db[hit])
        points.append(starts[hit] + t[:, None] * (ends[hit] - starts[hit]))
    cloud = np.concatenate(points)
    out = []
    for k in range(n):
        slab = cloud[(cloud[:, axis] >= cuts[k] - 1e-12) & (cloud[:, axis] <= cuts[k + 1] + 1e-12)]
        if len(slab):
            a, b = slab.min(axis=0), slab.max(axis=0)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, R @ (0.5 * (a + b))
            out.append((T, 0.5 * (b - a) * (1.0 + 1e-9) + 1e-9))
    return out


def enclosing_balls(clouds: list[np.ndarray]) -> list[tuple[np.ndarray, float]]:
    """Small balls holding each point cloud: Badoiu-Clarkson's centre of the cloud's extreme points in
    64 fixed directions (within a few per cent of the smallest ball's radius after 200 steps, all
    clouds at once), and the exact radius about it, over every point [m]."""
    directions = _directions()
    extremes = [cloud[np.argmax(cloud @ directions.T, axis=0)] for cloud in clouds]  # (64, 3) each
    stack = np.stack(extremes)  # (n, 64, 3)
    centre = 0.5 * (stack.min(axis=1) + stack.max(axis=1))
    rows = np.arange(len(clouds))
    for i in range(_BALL_ITERATIONS):
        d = np.einsum("nij,nij->ni", stack - centre[:, None], stack - centre[:, None])
        far = stack[rows, np.argmax(d, axis=1)]
        centre = centre + (far - centre) / (i + 2)
    return [(c, float(np.sqrt(np.max(np.einsum("ij,ij->i", cloud - c, cloud - c))))) for c, cloud in
            zip(centre, clouds, strict=True)]


@functools.cache
def _directions(n: int = 64) -> np.ndarray:
    """``n`` fixed unit vectors spread over the sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z**2)
    return np.c_[r * np.cos(phi), r * np.sin(phi), z]


def bulge_m(geometry: coal.CollisionGeometry, spheres: list[tuple[np.ndarray, float]], directions: int = 120,
            seed: int = 0) -> np.ndarray:
    """How far the union of ``spheres`` reaches beyond ``geometry`` [m]: coal distances from the geometry
    to points on the union's surface (points on each sphere in ``directions`` random directions, less
    those inside another sphere); >= 0 everywhere for a cover."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(directions, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    centres = np.array([c for c, _ in spheres])
    radii = np.array([r for _, r in spheres])
    points = (centres[:, None, :] + radii[:, None, None] * u[None]).reshape(-1, 3)
    outside = ~(np.linalg.norm(points[:, None, :] - centres[None], axis=2) < radii[None] - 1e-9).any(axis=1)
    here, probe = coal.Transform3s(np.eye(3), np.zeros(3)), coal.Sphere(1e-9)
    return np.array([coal.distance(geometry, here, probe, coal.Transform3s(np.eye(3), p), coal.DistanceRequest(),
                                   coal.DistanceResult()) for p in points[outside]])


def sphere_model(robot: RobotModel) -> SphereModel:
    """The :class:`SphereModel` of ``robot`` (read it as ``robot.spheres``: built once per model).

    Covers every collision geometry except the palm disks: a disk of radius ``a`` would need
    spheres of radius about ``a/2`` bulging out of its contact face into the box. The palms
    are constrained exactly against the box and the table (their contact with the faces, the
    table plane against their rim), and kept from the rest of the robot by
    :func:`palm_spheres` at the problem's radius; the verification checks them with their
    real shape.
    """
    model = robot.model
    joint_arm, chain_index = {}, {}
    for arm in robot.arms:
        for k, j in enumerate(robot.arm_chain[arm]):
            joint_arm[j] = arm
            chain_index[j] = k
    palms = {palm.frame for palm in robot.palms.values()}
    data = model.createData()
    pin.forwardKinematics(model, data, robot.configuration(robot.rest))
    spheres, fixed, fixed_balls = [], [], []
    for obj in robot.collision_model.geometryObjects:
        if obj.name in palms:
            continue
        arm = joint_arm.get(int(obj.parentJoint))
        if arm is None:  # the fixed body, in the world frame: spheres, or boxes where they fit far better
            M = data.oMi[int(obj.parentJoint)] * obj.placement
            balls, boxes = cover_geometry(obj.geometry), cover_boxes(obj.geometry)
            large = max(float(np.max(np.abs(T[:3, :3]) @ h)) for T, h in boxes) >= 0.5 * BOX_MIN_EXTENT_M
            if large and sum(float(np.prod(2.0 * h)) for _, h in boxes) <= BOX_VOLUME_RATIO * _union_volume(balls):
                fixed += [FixedBox(obj.name, M.homogeneous @ T_box, half) for T_box, half in boxes]
            else:
                fixed_balls += [Sphere(obj.name, 0, None, M.act(c), r) for c, r in balls]
            continue
        for centre, radius in cover_geometry(obj.geometry):
            spheres.append(Sphere(obj.name, int(obj.parentJoint), arm, obj.placement.act(centre), radius))
    origins, reach = {}, []
    for arm in robot.arms:
        origins[arm] = data.oMi[robot.arm_chain[arm][0]].translation.copy()
    offsets = {}
    for arm in robot.arms:
        chain = robot.arm_chain[arm]
        prismatic = False
        total = 0.0
        for k, j in enumerate(chain):
            prismatic |= model.joints[j].shortname().startswith("JointModelP")
            if k:
                total += float(np.linalg.norm(model.jointPlacements[j].translation))
            offsets[j] = math.inf if prismatic else total
    reach = tuple(offsets[s.joint] + float(np.linalg.norm(s.centre)) for s in spheres)
    return SphereModel(spheres=tuple(spheres), chain_index=chain_index, fixed=tuple(fixed),
                       fixed_spheres=tuple(fixed_balls), reach_m=reach, reach_origin=origins)
