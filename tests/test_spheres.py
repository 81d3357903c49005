"""Tests of planner.spheres: the sphere (and box) covers contain the real collision geometry, and fit it
(checked with coal)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from custom_robots import DUAL_KINOVA, TALOS

from planner.robot_model import load_robot
from planner.spheres import bulge_m, cover_boxes, cover_geometry, enclosing_balls, palm_spheres, sphere_model

ROBOTS = ("baxter", "dual_ur5", "dual_panda")
ALL_ROBOTS = (*ROBOTS, str(TALOS), str(DUAL_KINOVA))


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


def inside_spheres(points: np.ndarray, spheres) -> np.ndarray:
    inside = np.zeros(len(points), dtype=bool)
    for centre, radius in spheres:
        inside |= np.linalg.norm(points - centre, axis=1) <= radius + 1e-9
    return inside


@pytest.mark.parametrize("name", ALL_ROBOTS)
def test_every_geometry_lies_inside_its_spheres(name):
    """Every collision geometry (arms and fixed body; 400 random points of its surface, seed 5) is inside the
    union of its cover."""
    robot = load_robot(name)
    rng = np.random.default_rng(5)
    model = sphere_model(robot)
    covered = {s.geometry for s in model.spheres}
    assert covered and not any(g.endswith("_palm") for g in covered)
    for obj in robot.collision_model.geometryObjects:
        if obj.name.endswith("_palm"):
            continue
        spheres = cover_geometry(obj.geometry)
        points = surface_points(obj.geometry, rng)
        inside = inside_spheres(points, spheres)
        assert inside.all(), f"{obj.name}: {np.count_nonzero(~inside)} surface points outside its spheres"
        # Not vacuous: the spheres are not much larger than the geometry.
        extent = float(np.max(np.linalg.norm(points - points.mean(axis=0), axis=1)))
        assert max(r for _, r in spheres) <= 1.2 * extent, obj.name


@pytest.mark.parametrize("name", ALL_ROBOTS)
def test_the_fixed_body_is_covered_where_it_stands(name):
    """The fixed body (geometry no arm joint moves) is in the model: its spheres and boxes, in the world frame,
    hold 400 surface points of each of its geometries placed at the rest posture."""
    robot = load_robot(name)
    model = robot.spheres
    rng = np.random.default_rng(8)
    names = {n for n, _, _ in robot.fixed_geometry}
    assert names == {s.geometry for s in model.fixed_spheres} | {b.geometry for b in model.fixed}
    assert all(s.arm is None and s.joint == 0 for s in model.fixed_spheres)
    for geometry_name, geometry, T in robot.fixed_geometry:
        points = surface_points(geometry, rng) @ T[:3, :3].T + T[:3, 3]
        inside = inside_spheres(points, [(s.centre, s.radius) for s in model.fixed_spheres
                                         if s.geometry == geometry_name])
        for box in model.fixed:
            if box.geometry == geometry_name:
                local = (points - box.T_world_box[:3, 3]) @ box.T_world_box[:3, :3]
                inside |= np.all(np.abs(local) <= box.half_size + 1e-9, axis=1)
        assert inside.all(), f"{geometry_name}: {np.count_nonzero(~inside)} points outside"


def test_baxters_pedestal_is_held_by_boxes_and_the_ur5_base_by_spheres():
    """Boxes where spheres fit a large blunt part badly (Baxter's 0.9 m pedestal), spheres elsewhere."""
    assert {b.geometry for b in load_robot("baxter").spheres.fixed} == {"pedestal_0"}
    ur5 = load_robot("dual_ur5").spheres
    assert not ur5.fixed and {s.geometry for s in ur5.fixed_spheres} == {"left_base_link_0", "right_base_link_0"}


def test_cover_boxes_hold_a_mesh_turned_in_its_frame():
    """A long box mesh turned 0.5 rad in its frame: the principal-axes boxes are far smaller than the
    frame-aligned ones and still hold every vertex."""
    from planner.transforms import rot_z

    corners = np.array([[x, y, z] for x in (-0.3, 0.3) for y in (-0.05, 0.05) for z in (-0.04, 0.04)])
    turned = corners @ rot_z(0.5).T
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(12, 8)
    mesh.addVertices(turned)
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    mesh.addTriangles(np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]))
    mesh.endModel()
    boxes = cover_boxes(mesh)
    volume = sum(float(np.prod(2 * h)) for _, h in boxes)
    assert volume <= 1.05 * 0.6 * 0.1 * 0.08  # the frame-aligned bounding box: 0.35 x 0.25 x 0.08 m (4.8x)
    inside = np.zeros(len(turned), dtype=bool)
    for T, h in boxes:
        inside |= np.all(np.abs((turned - T[:3, 3]) @ T[:3, :3]) <= h + 1e-9, axis=1)
    assert inside.all()


def test_palm_spheres_hold_the_palm_disk():
    """The seven palm spheres hold 2000 random points of a disk of radius a and thickness t behind its face."""
    rng = np.random.default_rng(9)
    for a, t in ((0.04, 0.01), (0.06, 0.02), (0.1, 0.005)):
        r = a * np.sqrt(rng.uniform(size=2000))
        phi = rng.uniform(0, 2 * np.pi, 2000)
        points = np.c_[r * np.cos(phi), r * np.sin(phi), -t * rng.uniform(size=2000)]
        spheres = [(np.array(c), float(radius)) for c, radius in palm_spheres(a, t)]
        assert len(spheres) == 7 and inside_spheres(points, spheres).all()
        assert max(radius for _, radius in spheres) <= 0.5 * a + t


def test_enclosing_balls_hold_their_points_and_are_nearly_the_smallest():
    """Random clouds: every point inside; the radius within 5 % of the largest half-distance of two points
    (a lower bound of the smallest ball's radius) times 2/sqrt(3)."""
    rng = np.random.default_rng(10)
    clouds = [rng.normal(size=(n, 3)) * rng.uniform(0.01, 0.3, 3) for n in (4, 30, 500)]
    for cloud, (centre, radius) in zip(clouds, enclosing_balls(clouds), strict=True):
        assert np.all(np.linalg.norm(cloud - centre, axis=1) <= radius + 1e-12)
        diameter = max(np.linalg.norm(p - q) for p in cloud for q in cloud[:50])
        assert radius <= 1.05 * diameter / np.sqrt(3.0)


@pytest.mark.parametrize(("name", "limit_m"), [("dual_ur5", 0.012), ("dual_panda", 0.025), (str(TALOS), 0.02)])
def test_the_covers_fit_the_links(name, limit_m):
    """The union of a link's spheres reaches little beyond it: the median over the arm links of the median
    coal distance from the link to its cover's surface is below ``limit_m`` (measured: 9.9 mm, 21.8 mm and
    15.8 mm; the slabs of the first version: 16.8 mm and 31.7 mm on the two built-in arms)."""
    robot = load_robot(name)
    arm = robot.arms[0]
    chain = set(robot.arm_chain[arm])
    medians = [float(np.median(bulge_m(o.geometry, cover_geometry(o.geometry), directions=40)))
               for o in robot.collision_model.geometryObjects
               if int(o.parentJoint) in chain and not o.name.endswith("_palm")]
    assert float(np.median(medians)) <= limit_m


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
