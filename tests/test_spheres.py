"""Tests of planner.spheres: the sphere covers contain the real collision geometry (checked with coal)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from planner.robot_model import load_robot
from planner.spheres import cover_geometry, sphere_model

ROBOTS = ("baxter", "dual_ur5", "dual_panda")


def surface_points(geometry: coal.CollisionGeometry, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Points on the geometry's surface, in its frame: mesh vertices and points inside its triangles,
    or random points on a primitive's boundary."""
    if isinstance(geometry, coal.BVHModelBase):
        v = np.asarray(geometry.vertices())
        tris = np.array([[t[0], t[1], t[2]] for t in (geometry.tri_indices(i) for i in range(geometry.num_tris))])
        pick = tris[rng.integers(0, len(tris), n)]
        w = rng.dirichlet(np.ones(3), n)
        return np.concatenate([v, np.einsum("nk,nkd->nd", w, v[pick])])
    if isinstance(geometry, coal.Cylinder):
        phi, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(-geometry.halfLength, geometry.halfLength, n)
        r = geometry.radius * np.sqrt(rng.uniform(0, 1, n))
        side = np.c_[geometry.radius * np.cos(phi), geometry.radius * np.sin(phi), z]
        caps = np.c_[r * np.cos(phi), r * np.sin(phi), np.where(rng.uniform(size=n) < 0.5, -1, 1) * geometry.halfLength]
        return np.concatenate([side, caps])
    if isinstance(geometry, coal.Sphere):
        d = rng.normal(size=(n, 3))
        return geometry.radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    if isinstance(geometry, coal.Box):
        return rng.uniform(-1, 1, (n, 3)) * np.asarray(geometry.halfSide)
    raise AssertionError(f"no sampler for {type(geometry).__name__}")


@pytest.mark.parametrize("name", ROBOTS)
def test_every_arm_geometry_lies_inside_its_spheres(name):
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    model = sphere_model(robot)
    covered = {s.geometry for s in model.spheres}
    assert covered and not any(g.endswith("_palm") for g in covered)
    for obj in robot.collision_model.geometryObjects:
        if obj.name not in covered:
            continue
        spheres = cover_geometry(obj.geometry)
        points = surface_points(obj.geometry, rng)
        inside = np.zeros(len(points), dtype=bool)
        for centre, radius in spheres:
            inside |= np.linalg.norm(points - centre, axis=1) <= radius + 1e-9
        assert inside.all(), f"{obj.name}: {np.count_nonzero(~inside)} surface points outside its spheres"
        # Not vacuous: the spheres are not much larger than the geometry.
        extent = float(np.max(np.linalg.norm(points - points.mean(axis=0), axis=1)))
        assert max(r for _, r in spheres) <= 1.2 * extent, obj.name


@pytest.mark.parametrize("name", ROBOTS)
def test_sphere_distances_never_exceed_coal_distances(name):
    """For random postures and boxes: min over a link's spheres of (centre-box distance - R) <= coal's distance."""
    robot = load_robot(name)
    rng = np.random.default_rng(6)
    model = sphere_model(robot)
    gm = robot.collision_model
    gd, data = pin.GeometryData(gm), robot.model.createData()
    by_geometry: dict[str, list[int]] = {}
    for i, s in enumerate(model.spheres):
        by_geometry.setdefault(s.geometry, []).append(i)
    lower, upper = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    for _ in range(20):
        theta = rng.uniform(lower, upper)
        pin.updateGeometryPlacements(robot.model, data, gm, gd, robot.configuration(theta))
        centres = model.world_centres(robot, theta)
        box_size = rng.uniform(0.05, 0.3, 3)
        box_pos = rng.uniform([-0.2, -0.8, -0.3], [1.0, 0.8, 0.8])
        half = box_size / 2
        box = coal.Box(*box_size)
        tf_box = coal.Transform3s(np.eye(3), box_pos)
        for geometry, idx in by_geometry.items():
            gid = gm.getGeometryId(geometry)
            M = gd.oMg[gid]
            true = coal.distance(gm.geometryObjects[gid].geometry, coal.Transform3s(M.rotation, M.translation), box,
                                 tf_box, coal.DistanceRequest(), coal.DistanceResult())
            # Exact point-to-box distance of each centre (outside: Euclidean; inside: minus the depth).
            q = np.abs(centres[idx] - box_pos) - half
            outside = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
            bound = float(np.min(outside - np.array([model.spheres[i].radius for i in idx])))
            if true > 0:  # coal's distance is exact when separated (a penetration depth is not)
                assert bound <= true + 1e-9, f"{geometry}: spheres {bound:.4f} m vs coal {true:.4f} m"
            else:
                assert bound <= 0.0, f"{geometry} intersects the box but its spheres do not"
