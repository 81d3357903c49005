"""The collision check (planner/collision.py) on Baxter, against brute-force coal queries.

The reference places every collision geometry itself (pinocchio joint placements
``oMi[parentJoint] * placement``, not ``updateGeometryPlacements``) and asks
``coal.collide`` about every geometry against the box, every pair of one left and
one right geometry, and every checked pair of ``robot.collision_pairs`` (palm disks at the
plan's radius, contact face at the palm frame's z = 0 plane), one pair at a time.
``coal.distance`` on the primitive shapes confirms the verdicts where the shapes are
clearly apart or clearly overlapping (|distance| > 1e-6 m). Which pairs are checked is
tested in test_collision_pairs.py.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from planner.box import Box
from planner.collision import CollisionChecker, CollisionReport, bounding_balls
from planner.collision_pairs import PairKind
from planner.data import data_dir
from planner.obstacles import Obstacles
from planner.plan import plan_grasp
from planner.problem import GraspProblem, load_problem
from planner.robot_model import load_robot
from planner.transforms import make_transform

A = 0.06  # palm radius [m]


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def checker(robot):
    return CollisionChecker(robot)


@pytest.fixture(scope="module")
def carton_plan(robot):
    problem = load_problem("baxter_carton")
    plan = plan_grasp(problem.box, robot, problem.mu, problem.palm_radius)
    assert plan.success
    return plan


def problem_of(box: Box, palm_radius: float = A) -> GraspProblem:
    """A problem holding ``box`` (the checker reads its box, palm radius and obstacles)."""
    return GraspProblem(box=box, mu=0.5, palm_radius=palm_radius)


class Reference:
    """Brute-force collision queries for one robot."""

    def __init__(self, robot):
        self.robot = robot
        self.data = robot.model.createData()
        self.objects = list(robot.collision_model.geometryObjects)
        self.palms = {f"{arm}_palm" for arm in robot.arms}
        self.arm_of = {}
        for arm in robot.arms:
            for obj in self.objects:
                if obj.name.startswith(arm + "_") and obj.parentJoint != 0:
                    self.arm_of[obj.name] = arm

    def placements(self, theta) -> dict[str, np.ndarray]:
        pin.forwardKinematics(self.robot.model, self.data, self.robot.configuration(theta))
        return {o.name: (self.data.oMi[o.parentJoint] * o.placement).homogeneous for o in self.objects}

    @staticmethod
    def collide(g1, T1, g2, T2) -> bool:
        tf1 = coal.Transform3s(T1[:3, :3], T1[:3, 3])
        tf2 = coal.Transform3s(T2[:3, :3], T2[:3, 3])
        return coal.collide(g1, tf1, g2, tf2, coal.CollisionRequest(), coal.CollisionResult()) > 0

    @staticmethod
    def distance(g1, T1, g2, T2) -> float:
        tf1 = coal.Transform3s(T1[:3, :3], T1[:3, 3])
        tf2 = coal.Transform3s(T2[:3, :3], T2[:3, 3])
        result = coal.DistanceResult()
        return coal.distance(g1, tf1, g2, tf2, coal.DistanceRequest(), result)

    def disk(self, T_palm: np.ndarray, radius: float):
        t = self.robot.setup.palm_thickness_m
        offset = np.eye(4)
        offset[2, 3] = -0.5 * t  # body behind the contact face z = 0
        return coal.Cylinder(radius, t), T_palm @ offset

    def box_contacts(self, theta, box: Box) -> set[str]:
        where = self.placements(theta)
        shape = coal.Box(*box.size)
        hits = set()
        for o in self.objects:
            if o.name in self.palms:
                continue
            hit = self.collide(o.geometry, where[o.name], shape, box.pose)
            if isinstance(o.geometry, coal.ShapeBase):
                d = self.distance(o.geometry, where[o.name], shape, box.pose)
                if abs(d) > 1e-6:
                    assert hit == (d < 0), (o.name, d)
            if hit:
                hits.add(o.name)
        return hits

    def robot_contacts(self, theta, palm_poses, radius: float) -> set[tuple[str, str]]:
        """Every checked pair of the robot's own geometry that intersects, by coal, one pair at a time."""
        where = self.placements(theta)
        objs = {o.name: (o.geometry, where[o.name]) for o in self.objects}
        for arm in self.robot.arms:
            objs[f"{arm}_palm"] = self.disk(palm_poses[arm], radius)
        return {(p.first, p.second) for p in self.robot.collision_pairs.checked
                if self.collide(*objs[p.first], *objs[p.second])}

    def arm_contacts(self, theta, palm_poses, radius: float) -> set[tuple[str, str]]:
        where = self.placements(theta)
        parts = {arm: [] for arm in self.robot.arms}
        for o in self.objects:
            arm = self.arm_of.get(o.name)
            if arm is not None and o.name not in self.palms:
                parts[arm].append((o.name, o.geometry, where[o.name]))
        for arm in self.robot.arms:
            parts[arm].append((f"{arm}_palm", *self.disk(palm_poses[arm], radius)))
        first, second = self.robot.arms
        return {(n1, n2) for n1, g1, T1 in parts[first] for n2, g2, T2 in parts[second] if self.collide(g1, T1, g2, T2)}


@pytest.fixture(scope="module")
def reference(robot):
    return Reference(robot)


def test_reference_sees_every_arm_geometry(robot, reference):
    """The reference's arm split covers the arm links (a sanity check of the test itself)."""
    for arm in robot.arms:
        names = {n for n, a in reference.arm_of.items() if a == arm}
        assert {f"{arm}_lower_forearm_0", f"{arm}_wrist_0", f"{arm}_upper_shoulder_0", f"{arm}_palm"} <= names


def agreement_counts(robot, reference, carton: Box, n: int, seed: int) -> tuple[int, int]:
    """Check ``n`` random postures, each with a random box near a random arm link or ``carton``."""
    checker = CollisionChecker(robot)
    rng = np.random.default_rng(seed)
    seen_box = seen_arm = 0
    for k in range(n):
        theta = rng.uniform(robot.lower, robot.upper)
        if k % 3 == 0:
            box = carton
        else:
            where = reference.placements(theta)
            name = rng.choice(sorted(reference.arm_of))
            centre = where[name][:3, 3] + rng.normal(scale=0.08, size=3)
            q = rng.normal(size=4)
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = pin.Quaternion(*(q / np.linalg.norm(q))).matrix(), centre
            box = Box(size=tuple(rng.uniform(0.03, 0.3, size=3)), pose=pose)
        poses = robot.palm_poses(theta)
        report = checker.check(theta, problem_of(box, A), poses)
        assert isinstance(report, CollisionReport)
        assert set(report.box_contacts) == reference.box_contacts(theta, box)
        assert len(set(report.box_contacts)) == len(report.box_contacts)
        robot_contacts = reference.robot_contacts(theta, poses, A)
        assert {(c.pair.first, c.pair.second) for c in report.robot_contacts} == robot_contacts
        checked_arms = {(p.first, p.second) for p in robot.collision_pairs.of_kind(PairKind.ARMS)}
        assert set(report.arm_contacts) == reference.arm_contacts(theta, poses, A) & checked_arms
        assert all(c.distance_m <= 0.0 for c in report.robot_contacts)
        assert report.collision_free == (not report.box_contacts and not robot_contacts)
        seen_box += bool(report.box_contacts)
        seen_arm += bool(report.arm_contacts)
    return seen_box, seen_arm


def test_agrees_with_brute_force_on_random_postures_and_boxes(robot, reference):
    """60 random Baxter postures (seed 31)."""
    seen_box, seen_arm = agreement_counts(robot, reference, load_problem("baxter_carton").box, 60, 31)
    assert 10 <= seen_box <= 50 and seen_arm >= 1  # both verdicts occur (39 and 3 of 60 with this seed)


@pytest.mark.parametrize(("name", "problem"), [("dual_ur5", "dual_ur5_box"), ("dual_panda", "dual_panda_box")])
def test_agrees_with_brute_force_on_two_copy_setups(name, problem):
    """20 random postures (seed 33) of the two-copy setups (mesh geometry, prefixed names)."""
    other = load_robot(name)
    seen_box, _ = agreement_counts(other, Reference(other), load_problem(problem).box, 20, 33)
    assert 3 <= seen_box <= 18


def test_box_around_a_forearm_collides_and_far_box_does_not(robot, checker, reference):
    theta = robot.rest
    where = reference.placements(theta)
    poses = robot.palm_poses(theta)
    pose = np.eye(4)
    pose[:3, 3] = where["left_lower_forearm_0"][:3, 3]
    report = checker.check(theta, problem_of(Box(size=(0.04, 0.04, 0.04), pose=pose), A), poses)
    assert "left_lower_forearm_0" in report.box_contacts
    assert not any(n.startswith("right_") for n in report.box_contacts)
    assert not report.collision_free
    far = np.eye(4)
    far[:3, 3] = [10.0, 0.0, 0.0]
    report = checker.check(theta, problem_of(Box(size=(0.3, 0.4, 0.3), pose=far), A), poses)
    assert report.box_contacts == ()
    assert report.arm_contacts == ()  # the rest posture's arms are apart
    assert report.collision_free


def crossing_posture(robot, reference) -> tuple[np.ndarray, tuple[str, str]]:
    """A posture (seed 32 search) where a left and a right link of a checked pair overlap, and that pair
    (by coal.distance < 0)."""
    rng = np.random.default_rng(32)
    objs = {o.name: o for o in reference.objects}
    pairs = [(p.first, p.second) for p in robot.collision_pairs.of_kind(PairKind.ARMS)
             if not p.first.endswith("_palm") and not p.second.endswith("_palm")]
    for _ in range(2000):
        theta = rng.uniform(robot.lower, robot.upper)
        where = reference.placements(theta)
        for n1, n2 in pairs:
            d = reference.distance(objs[n1].geometry, where[n1], objs[n2].geometry, where[n2])
            if d < -1e-3:  # clearly interpenetrating [m]
                return theta, (n1, n2)
    raise AssertionError("no crossing posture found")


def test_arms_forced_into_each_other_report_an_arm_contact(robot, checker, reference):
    theta, pair = crossing_posture(robot, reference)
    far = np.eye(4)
    far[:3, 3] = [10.0, 0.0, 0.0]
    report = checker.check(theta, problem_of(Box(size=(0.1, 0.1, 0.1), pose=far), A), robot.palm_poses(theta))
    assert pair in report.arm_contacts
    assert not report.collision_free
    assert report.box_contacts == ()


def test_palm_disks_use_the_plans_radius(robot, checker, carton_plan):
    """Coplanar palms 0.1 m apart: overlapping disks at radius 0.06 m, apart at 0.04 m."""
    theta = robot.joint_vector(carton_plan.q)
    left = carton_plan.palm_poses["left"]
    right = left.copy()
    right[:3, 3] += 0.1 * left[:3, 0]
    poses = {"left": left, "right": right}
    far = Box(size=(0.1, 0.1, 0.1), pose=np.r_[np.c_[np.eye(3), [10.0, 0.0, 0.0]], [[0.0, 0.0, 0.0, 1.0]]])
    assert ("left_palm", "right_palm") in checker.check(theta, problem_of(far, 0.06), poses).arm_contacts
    assert ("left_palm", "right_palm") not in checker.check(theta, problem_of(far, 0.04), poses).arm_contacts


def test_palms_on_their_faces_are_not_box_contacts(robot, checker, reference, carton_plan):
    box = carton_plan.problem.box
    theta = robot.joint_vector(carton_plan.q)
    report = checker.check(theta, problem_of(box, A), carton_plan.palm_poses)
    assert report.collision_free
    assert not any(n.endswith("_palm") for n in report.box_contacts)
    for arm in robot.arms:
        # The palm disk does touch the box (it rests on the face) ...
        disk, T = reference.disk(carton_plan.palm_poses[arm], A)
        assert abs(reference.distance(disk, T, coal.Box(*box.size), box.pose)) <= 1e-6
        # ... and pushed 1 mm into it, coal sees the overlap, which the checker ignores by design.
        pushed = dict(carton_plan.palm_poses)
        pushed[arm] = pushed[arm].copy()
        pushed[arm][:3, 3] += 1e-3 * pushed[arm][:3, 2]
        disk, T = reference.disk(pushed[arm], A)
        assert reference.collide(disk, T, coal.Box(*box.size), box.pose)
        assert checker.check(theta, problem_of(box, A), pushed).box_contacts == ()


def test_each_palm_disk_has_its_own_arms_thickness(tmp_path):
    """A setup whose right palm is 3 cm thick (the default 2 cm): a block 2.5 cm behind each palm's contact
    face touches the right palm's disk only."""
    text = (data_dir("robots") / "baxter.toml").read_text()
    text = text.replace('parent = "right_hand_link"', 'parent = "right_hand_link"\nthickness_m = 0.03')
    path = tmp_path / "thick_right.toml"
    path.write_text(text)
    robot = load_robot(path)
    assert (robot.palms["left"].thickness_m, robot.palms["right"].thickness_m) == (0.02, 0.03)
    checker = CollisionChecker(robot)
    theta = robot.rest
    poses = robot.palm_poses(theta)
    blocks = []
    for arm in robot.arms:
        behind = poses[arm] @ make_transform(None, (0.0, 0.0, -0.025 - 0.005))  # its near side 2.5 cm behind
        blocks.append(Box(size=(0.02, 0.02, 0.01), pose=behind))
    far = Box(size=(0.1, 0.1, 0.1), pose=make_transform(None, (10.0, 0.0, 0.0)))
    problem = GraspProblem(box=far, mu=0.5, palm_radius=A, obstacles=Obstacles(boxes=tuple(blocks)))
    contacts = set(checker.check(theta, problem, poses).obstacle_contacts)
    assert ("right_palm", "obstacle 1") in contacts
    assert ("left_palm", "obstacle 0") not in contacts


@pytest.mark.parametrize("name", ["baxter", "dual_panda", "dual_ur5"])
def test_every_body_geometry_lies_inside_its_ball(name):
    """The balls ``fixed_body_contacts`` skips coal by (issue 12): a 1 mm sphere just outside a geometry's ball,
    in 40 directions, is at a positive coal distance from the geometry, for every geometry but the palms."""
    other = load_robot(name)
    palms = {palm.frame for palm in other.palms.values()}
    geometries = [obj.geometry for obj in other.collision_model.geometryObjects if obj.name not in palms]
    centres, radii = bounding_balls(geometries)
    rng = np.random.default_rng(5)
    probe = coal.Sphere(1e-3)
    for geometry, centre, radius in zip(geometries, centres, radii, strict=True):
        assert np.isfinite(radius) and radius > 0.0
        for u in rng.normal(size=(40, 3)):
            where = make_transform(None, centre + (radius + 2e-3) * u / np.linalg.norm(u))
            assert Reference.distance(geometry, np.eye(4), probe, where) > 0.0


def test_obstacles_agree_with_brute_force_on_random_postures(robot, reference):
    """40 random postures (seed 41), each with two obstacle boxes near random arm links and a table at a
    random height: the obstacle contacts are coal's over every arm geometry and palm disk, one at a time."""
    checker = CollisionChecker(robot)
    rng = np.random.default_rng(41)
    far = Box(size=(0.1, 0.1, 0.1), pose=make_transform(None, (10.0, 0.0, 0.0)))
    seen = 0
    for _ in range(40):
        theta = rng.uniform(robot.lower, robot.upper)
        where = reference.placements(theta)
        boxes = []
        for name in rng.choice(sorted(reference.arm_of), size=2):
            centre = where[name][:3, 3] + rng.normal(scale=0.1, size=3)
            boxes.append(Box(size=tuple(rng.uniform(0.02, 0.2, size=3)), pose=make_transform(None, centre)))
        height = float(rng.uniform(-0.3, 0.5))
        problem = GraspProblem(box=far, mu=0.5, palm_radius=A,
                               obstacles=Obstacles(boxes=tuple(boxes), table_height_m=height))
        poses = robot.palm_poses(theta)
        parts = [(name, objs.geometry, where[name]) for name, objs in
                 ((o.name, o) for o in reference.objects) if name in reference.arm_of and name not in reference.palms]
        parts += [(f"{arm}_palm", *reference.disk(poses[arm], A)) for arm in robot.arms]
        shapes = [(f"obstacle {i}", coal.Box(*b.size), b.pose) for i, b in enumerate(boxes)]
        shapes.append(("table", coal.Halfspace(np.array([0.0, 0.0, 1.0]), height), np.eye(4)))
        expected = {(n, label) for label, shape, T in shapes for n, g, Tg in parts
                    if Reference.collide(g, Tg, shape, T)}
        found = checker.check(theta, problem, poses).obstacle_contacts
        assert set(found) == expected and len(set(found)) == len(found)
        seen += bool(expected)
    assert seen >= 10  # both verdicts occur


@pytest.mark.parametrize("name", ["baxter", "dual_panda", "dual_ur5"])
def test_fixed_body_contacts_agree_with_brute_force(name):
    """``fixed_body_contacts`` (which skips coal where a geometry's ball misses the box, issue 12) names
    exactly the geometries no arm joint moves that coal finds in the box, each placed by pinocchio's joint
    placements at the rest posture and asked one at a time: 150 random boxes (seed 13) centred near those
    geometries, of 2-60 cm sides at random orientations; both verdicts occur."""
    from planner.collision import fixed_body_contacts
    from planner.transforms import rpy_to_matrix

    other = load_robot(name)
    reference = Reference(other)
    where = reference.placements(other.rest)
    moving = {j for chain in other.arm_chain.values() for j in chain}
    fixed = [o for o in reference.objects if int(o.parentJoint) not in moving]
    assert fixed
    rng = np.random.default_rng(13)
    hits = misses = 0
    for _ in range(150):
        o = fixed[rng.integers(len(fixed))]
        centre = where[o.name][:3, 3] + rng.normal(scale=0.3, size=3)
        box = Box(size=tuple(rng.uniform(0.02, 0.6, size=3)),
                  pose=make_transform(rpy_to_matrix(*rng.uniform(-np.pi, np.pi, size=3)), centre))
        shape = coal.Box(*box.size)
        expected = {g.name for g in fixed if Reference.collide(g.geometry, where[g.name], shape, box.pose)}
        got = fixed_body_contacts(other, box)
        assert set(got) == expected and len(got) == len(expected), (box, got, expected)
        hits, misses = hits + bool(expected), misses + (not expected)
    assert hits >= 10 and misses >= 10, (hits, misses)
