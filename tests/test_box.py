"""Box and its faces (planner/box.py) against an independent construction from the 8 corners.

Reference: the box corners ``pose @ (+-sx/2, +-sy/2, +-sz/2, 1)``, grouped per face by the
sign of one box coordinate. Every face frame must be a right-handed rotation whose z axis
points from the face into the box, with its origin at the centroid of the face's 4
corners, all 4 corners on its z = 0 plane and at exactly its half extents. Tolerance
1e-12 m (a few ulps of metre-sized numbers).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import InputError
from planner.box import FACE_NAMES, FACE_PAIRS, Box

TOL = 1e-12


def quaternion_pose(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 pose from an (unnormalized) quaternion (w, x, y, z) and a translation (independent of planner)."""
    w, x, y, z = q / np.linalg.norm(q)
    R = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def corners_world(size, pose) -> dict[tuple[int, int, int], np.ndarray]:
    """World positions of the 8 corners, keyed by their signs along the box axes."""
    half = 0.5 * np.asarray(size)
    return {s: (pose @ np.r_[np.array(s) * half, 1.0])[:3] for s in itertools.product((-1, 1), repeat=3)}


def check_faces_against_corners(box: Box) -> None:
    corners = corners_world(box.size, box.pose)
    centre = box.pose[:3, 3]
    for name in FACE_NAMES:
        face = box.face(name)
        assert face.name == name
        T = face.T_world_face
        R, o = T[:3, :3], T[:3, 3]
        # Right-handed orthonormal frame, last row [0 0 0 1].
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=TOL)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=TOL)
        np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2], atol=TOL)
        np.testing.assert_array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
        axis = "xyz".index(name[1])
        sign = 1 if name[0] == "+" else -1
        own = [p for s, p in corners.items() if s[axis] == sign]
        assert len(own) == 4
        # Origin at the face centre (centroid of its 4 corners).
        np.testing.assert_allclose(o, np.mean(own, axis=0), atol=TOL)
        # Corners on the face plane, at exactly the half extents along the face's x and y.
        local = np.array([R.T @ (p - o) for p in own])
        np.testing.assert_allclose(local[:, 2], 0.0, atol=TOL)
        ex, ey = face.half_extents
        np.testing.assert_allclose(np.abs(local[:, 0]), ex, atol=TOL)
        np.testing.assert_allclose(np.abs(local[:, 1]), ey, atol=TOL)
        # The four corners are the four sign combinations of (x, y) in the face frame.
        assert {(int(np.sign(u)), int(np.sign(v))) for u, v, _ in local} == set(itertools.product((-1, 1), repeat=2))
        # z is the inward normal: the box centre and the other 4 corners are at +width along z.
        assert R[:, 2] @ (centre - o) == pytest.approx(0.5 * face.width, abs=TOL)
        others = [p for s, p in corners.items() if s[axis] == -sign]
        np.testing.assert_allclose([R[:, 2] @ (p - o) for p in others], face.width, atol=TOL)
        # The inward normal is minus the box axis it is named after.
        np.testing.assert_allclose(R[:, 2], -sign * box.pose[:3, axis], atol=TOL)
        # Width is the box size along that axis; half extents are the two other half sizes.
        assert face.width == box.size[axis]
        assert sorted(face.half_extents) == sorted(0.5 * box.size[k] for k in range(3) if k != axis)
    # Opposite faces: origins exactly width apart, antiparallel normals.
    for p, m in FACE_PAIRS:
        fp, fm = box.face(p), box.face(m)
        assert fp.width == fm.width
        assert np.linalg.norm(fp.T_world_face[:3, 3] - fm.T_world_face[:3, 3]) == pytest.approx(fp.width, abs=TOL)
        np.testing.assert_allclose(fp.T_world_face[:3, 2], -fm.T_world_face[:3, 2], atol=TOL)


def test_faces_of_an_axis_aligned_box_by_hand():
    """Identity pose: face +x has its origin at (sx/2, 0, 0) and normal -x; half extents (sy/2, sz/2) in some order."""
    box = Box(size=(0.3, 0.4, 0.5))
    f = box.face("+x")
    np.testing.assert_allclose(f.T_world_face[:3, 3], [0.15, 0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(f.T_world_face[:3, 2], [-1.0, 0.0, 0.0], atol=TOL)
    assert sorted(f.half_extents) == [0.2, 0.25]
    assert f.width == 0.3
    assert box.face("-z").T_world_face[2, 3] == pytest.approx(-0.25, abs=TOL)
    np.testing.assert_allclose(box.face("-z").T_world_face[:3, 2], [0.0, 0.0, 1.0], atol=TOL)
    np.testing.assert_allclose(box.half_size, [0.15, 0.2, 0.25], atol=0.0)
    check_faces_against_corners(box)


def test_faces_of_rotated_boxes_match_the_corners():
    """50 random rotated, translated, elongated boxes (seed 4)."""
    rng = np.random.default_rng(4)
    for _ in range(50):
        pose = quaternion_pose(rng.normal(size=4), rng.uniform(-2.0, 2.0, size=3))
        size = tuple(rng.uniform(0.01, 1.5, size=3))
        check_faces_against_corners(Box(size=size, pose=pose))


@settings(max_examples=60, deadline=None)
@given(q=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1),
       size=st.tuples(*[st.floats(1e-3, 10.0)] * 3),
       t=st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_faces_property(q, size, t):
    check_faces_against_corners(Box(size=size, pose=quaternion_pose(np.array(q), np.array(t))))


def test_faces_returns_all_six_in_order():
    box = Box(size=(0.1, 0.2, 0.3), pose=quaternion_pose(np.array([1.0, 0.2, -0.3, 0.4]), np.array([1.0, 2.0, 3.0])))
    faces = box.faces()
    assert tuple(f.name for f in faces) == FACE_NAMES
    for f in faces:
        np.testing.assert_array_equal(f.T_world_face, box.face(f.name).T_world_face)


def _axis_aligned_pose(rng: np.random.Generator) -> np.ndarray:
    """A pose whose rotation is a signed permutation (a box standing square, as most built-in boxes do), its zeros
    signed at random (-0.0 or 0.0), and a translation with a signed zero."""
    while True:
        R = np.zeros((3, 3))
        R[np.arange(3), rng.permutation(3)] = rng.choice([-1.0, 1.0], size=3)
        if np.linalg.det(R) > 0.0:
            break
    R[R == 0.0] = rng.choice([-0.0, 0.0], size=6)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, rng.uniform(-1.0, 1.0, size=3)
    T[rng.integers(3), 3] = -0.0
    return T


def test_faces_are_built_once_read_only_and_equal_to_the_cross_product_frame():
    """A box builds its faces once (issue 12: a plan asked for them eight times); their poses are
    read-only, and bit for bit (signed zeros too) ``pose @ [x, z cross x, z | c]`` with z the inward normal, the
    product numpy computes for each face alone (the box computes the six in one product: issue 12), on rotated and
    on square-standing boxes."""
    rng = np.random.default_rng(9)
    for k in range(60):
        pose = (quaternion_pose(rng.normal(size=4), rng.uniform(-1.0, 1.0, size=3)) if k % 2 else
                _axis_aligned_pose(rng))
        box = Box(size=tuple(rng.uniform(0.05, 1.0, size=3)), pose=pose)
        for name in FACE_NAMES:
            face = box.face(name)
            assert face is box.face(name) and face in box.faces()
            with pytest.raises(ValueError):
                face.T_world_face[0, 3] = 1.0
            axis, sign = "xyz".index(name[1]), 1.0 if name[0] == "+" else -1.0
            z, x = np.zeros(3), np.zeros(3)
            z[axis], x[(axis + 1) % 3] = -sign, 1.0
            T = np.eye(4)
            T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            T[axis, 3] = sign * box.half_size[axis]
            assert face.T_world_face.tobytes() == (box.pose @ T).tobytes()
            half = box.half_size
            assert face.half_extents == (float(half[(axis + 1) % 3]), float(half[(axis + 2) % 3]))
            assert face.width == box.size[axis] and all(type(v) is float for v in (*face.half_extents, face.width))
    moved = dataclasses.replace(box, pose=quaternion_pose(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)))
    assert moved.face("+x") is not box.face("+x")  # a new box, its own faces


def test_distance_is_coals_from_outside_and_zero_inside():
    """``Box.distance`` of 200 random points (seed 12) around random boxes: coal's distance to a 1 um sphere
    outside (+ its radius, 1e-9), 0 for convex combinations of the corners; one point gives a float."""
    import coal

    rng = np.random.default_rng(12)
    probe = coal.Sphere(1e-6)
    for _ in range(10):
        box = Box(size=tuple(rng.uniform(0.05, 0.6, size=3)),
                  pose=quaternion_pose(rng.normal(size=4), rng.uniform(-1.0, 1.0, size=3)))
        points = box.pose[:3, 3] + rng.normal(scale=0.5, size=(20, 3))
        got = box.distance(points)
        assert got.shape == (20,)
        for p, d in zip(points, got, strict=True):
            result = coal.DistanceResult()
            want = coal.distance(coal.Box(*box.size), coal.Transform3s(box.pose[:3, :3], box.pose[:3, 3]), probe,
                                 coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), result)
            if want > 1e-5:
                assert d == pytest.approx(want + 1e-6, abs=1e-9)
            assert isinstance(box.distance(p), float) and box.distance(p) == pytest.approx(d, abs=1e-15)
        corners = np.array([box.pose[:3, :3] @ (np.array(c) * box.half_size) + box.pose[:3, 3]
                            for c in itertools.product((-1.0, 1.0), repeat=3)])
        inside = rng.dirichlet(np.ones(8), size=10) @ corners
        np.testing.assert_array_equal(box.distance(inside), 0.0)


def test_box_is_frozen_and_its_pose_read_only():
    pose = np.eye(4)
    box = Box(size=[0.1, 0.2, 0.3], pose=pose)
    assert box.size == (0.1, 0.2, 0.3) and all(type(v) is float for v in box.size)
    with pytest.raises(dataclasses.FrozenInstanceError):
        box.size = (1.0, 1.0, 1.0)  # type: ignore[misc]
    with pytest.raises(ValueError):
        box.pose[0, 3] = 1.0
    pose[0, 3] = 5.0  # the caller's array is copied, not kept
    assert box.pose[0, 3] == 0.0


@pytest.mark.parametrize(("size", "field"), [
    ((0.0, 0.2, 0.3), "size[0]"),
    ((0.1, -0.2, 0.3), "size[1]"),
    ((0.1, 0.2, math.nan), "size[2]"),
    ((0.1, math.inf, 0.3), "size[1]"),
    ((0.1, 0.2), "size"),
    ((0.1, 0.2, 0.3, 0.4), "size"),
    ("abc", "size"),
    ((0.1, None, 0.3), "size[1]"),
])
def test_bad_sizes_raise_input_error_naming_the_field(size, field):
    with pytest.raises(InputError, match=r"^" + field.replace("[", r"\[").replace("]", r"\]") + ": ") as info:
        Box(size=size)
    assert info.value.field == field


def test_bool_size_is_rejected():
    # A bool is not a length (as_finite refuses bools); numpy would turn True into 1.0.
    with pytest.raises(InputError, match=r"^size\[1\]: "):
        Box(size=(0.1, True, 0.3))


@pytest.mark.parametrize("pose", [
    np.diag([1.0, 1.0, 2.0, 1.0]),                                   # scaled
    np.diag([1.0, 1.0, -1.0, 1.0]),                                  # reflection
    np.eye(3),                                                       # wrong shape
    np.full((4, 4), np.nan),                                         # not finite
    np.r_[np.eye(4)[:3], [[0.0, 0.0, 1.0, 1.0]]],                    # bad last row
    "identity",                                                      # not numeric
])
def test_non_rigid_pose_raises_input_error_naming_pose(pose):
    with pytest.raises(InputError, match=r"^pose: ") as info:
        Box(size=(0.1, 0.2, 0.3), pose=pose)
    assert info.value.field == "pose"


@pytest.mark.parametrize("name", ["x", "+w", "y+", "", "+X", None])
def test_bad_face_name_lists_the_valid_ones(name):
    with pytest.raises(InputError, match=r"^face: .*\+x, -x, \+y, -y, \+z, -z"):
        Box(size=(0.1, 0.2, 0.3)).face(name)


def test_to_dict_is_json_and_round_trips():
    box = Box(size=(0.3, 0.4, 0.5), pose=quaternion_pose(np.array([0.9, 0.1, 0.2, 0.3]), np.array([0.7, -0.1, 0.2])))
    d = box.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    again = Box(size=back["size"], pose=np.array(back["pose"]))
    assert again.size == box.size
    np.testing.assert_array_equal(again.pose, box.pose)  # JSON floats round-trip exactly


def test_lowest_z_is_the_lowest_corner():
    """``Box.lowest_z`` against the eight corners, on random sizes and poses."""
    from planner.transforms import make_transform

    rng = np.random.default_rng(4)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        box = Box(tuple(rng.uniform(0.01, 1.0, 3)), make_transform(R, rng.uniform(-1.0, 1.0, 3)))
        signs = np.array(np.meshgrid(*[(-1.0, 1.0)] * 3)).reshape(3, -1)
        corners = box.pose[:3, :3] @ (signs * box.half_size[:, None]) + box.pose[:3, 3:4]
        assert box.lowest_z == pytest.approx(float(corners[2].min()), abs=1e-12)
