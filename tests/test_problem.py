"""Grasp problem files (planner/problem.py): the built-in problems and every load error.

The built-in files are checked against what the issue asks of them (an easy problem per
built-in robot, a rotated box, a too-narrow box); the box poses of written files against
an independent roll-pitch-yaw construction (tolerance 1e-15). Every error must be an
InputError whose message names the file and the offending key.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from planner import InputError
from planner.box import FACE_NAMES, FACE_PAIRS
from planner.problem import DEFAULT_PROBLEM, GraspProblem, available_problems, load_problem, problem_path
from planner.transforms import pose_from_xyz_rpy

BASE = """\
description = "a test problem"
robot = "baxter"
mu = 0.5
palm_radius_m = 0.06

[box]
size_m = [0.30, 0.40, 0.30]
position_m = [0.75, 0.0, 0.10]
"""


def write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def rpy_reference(r: float, p: float, y: float) -> np.ndarray:
    """URDF convention R = Rz(y) Ry(p) Rx(r), written out independently of planner.transforms."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


# --------------------------------------------------------------------------------------
# Built-in problems


def test_builtin_problems_exist_and_include_the_default():
    names = available_problems()
    assert names, "no built-in problems"
    assert list(names) == sorted(names)
    assert DEFAULT_PROBLEM in names


@pytest.mark.parametrize("name", available_problems())
def test_every_builtin_problem_loads_and_is_sane(name):
    problem = load_problem(name)
    assert isinstance(problem, GraspProblem)
    assert problem.name == name
    assert problem.source_file is not None and problem.source_file.is_file() and problem.source_file.stem == name
    assert problem.robot in planner.available_robots() or Path(problem.robot).is_file()
    assert problem.mu > 0.0 and math.isfinite(problem.mu)
    assert problem.palm_radius is None, "built-in problems use the robot's palm (one palm)"
    assert all(s > 0.0 for s in problem.box.size)
    assert isinstance(problem.description, str) and problem.description
    assert isinstance(problem.expect.get("success"), bool), "every built-in problem says whether it must succeed"
    if not problem.expect["success"]:
        assert isinstance(problem.expect.get("reason_contains"), str) and problem.expect["reason_contains"]
    if problem.faces is not None:
        assert all(f in FACE_NAMES for f in problem.faces)
    # Loading by path gives the same problem as loading by name.
    again = load_problem(problem.source_file)
    assert again.box.size == problem.box.size
    np.testing.assert_array_equal(again.box.pose, problem.box.pose)


def test_builtin_problems_cover_what_the_issue_asks_for():
    """An expected success per built-in robot, a rotated box, a box narrower than 2a/mu on every pair."""
    problems = [load_problem(n) for n in available_problems()]
    succeeding = {p.robot for p in problems if p.expect["success"]}
    assert set(planner.available_robots()) <= succeeding
    assert any(not np.allclose(p.box.pose[:3, :3], np.eye(3)) for p in problems if p.expect["success"])
    narrow = [p for p in problems if "narrow" in p.expect.get("reason_contains", "")]
    assert narrow
    for p in narrow:  # the paper's necessary condition w > 2a/mu fails on every pair (eq 45a)
        a = p.for_robot(planner.load_robot(p.robot)).palm_radius
        assert all(p.box.face(f).width <= 2.0 * a / p.mu for f, _ in FACE_PAIRS)
        assert p.expect["success"] is False


def test_problem_path_of_a_builtin_name_and_of_a_file(tmp_path):
    assert problem_path(DEFAULT_PROBLEM) == planner.data.data_dir("problems") / f"{DEFAULT_PROBLEM}.toml"
    path = write(tmp_path, BASE)
    assert problem_path(path) == path
    assert problem_path(str(path)) == path


# --------------------------------------------------------------------------------------
# Problems written to files


def test_a_written_problem_loads_with_every_key(tmp_path):
    text = BASE.replace('robot = "baxter"', 'robot = "dual_ur5"\nfaces = ["-x", "+x"]') + (
        'rpy_rad = [0.2, -0.1, 0.7]\n\n[expect]\nsuccess = false\nreason_contains = "narrow"\n')
    problem = load_problem(write(tmp_path, text, "mine.toml"))
    assert problem.name == "mine"
    assert problem.description == "a test problem"
    assert problem.robot == "dual_ur5"
    assert problem.mu == 0.5 and problem.palm_radius == 0.06
    assert problem.faces == ("-x", "+x")
    assert problem.expect == {"success": False, "reason_contains": "narrow"}
    assert problem.box.size == (0.30, 0.40, 0.30)
    np.testing.assert_allclose(problem.box.pose[:3, :3], rpy_reference(0.2, -0.1, 0.7), atol=1e-15)
    np.testing.assert_array_equal(problem.box.pose[:3, 3], [0.75, 0.0, 0.10])


def test_optional_keys_default(tmp_path):
    text = "\n".join(line for line in BASE.splitlines() if not line.startswith("description"))
    problem = load_problem(write(tmp_path, text))
    assert problem.description == ""
    assert problem.faces is None
    assert problem.expect == {}
    np.testing.assert_array_equal(problem.box.pose[:3, :3], np.eye(3))


def test_integer_values_are_accepted(tmp_path):
    problem = load_problem(write(tmp_path, BASE.replace("mu = 0.5", "mu = 1").replace(
        "position_m = [0.75, 0.0, 0.10]", "position_m = [1, 0, 0]")))
    assert problem.mu == 1.0
    np.testing.assert_array_equal(problem.box.pose[:3, 3], [1.0, 0.0, 0.0])


def test_a_relative_robot_path_is_resolved_against_the_problem_file(tmp_path):
    (tmp_path / "sub" / "setups").mkdir(parents=True)
    (tmp_path / "sub" / "setups" / "two_arms.toml").touch()  # the reader checks that the robot exists
    path = write(tmp_path / "sub", BASE.replace('"baxter"', '"setups/two_arms.toml"'))
    problem = load_problem(path)
    assert Path(problem.robot) == (tmp_path / "sub" / "setups" / "two_arms.toml").resolve()


def test_a_bare_toml_robot_file_is_resolved_against_the_problem_file(tmp_path):
    (tmp_path / "two_arms.toml").touch()
    path = write(tmp_path, BASE.replace('"baxter"', '"two_arms.toml"'))
    assert Path(load_problem(path).robot) == (tmp_path / "two_arms.toml").resolve()


# --------------------------------------------------------------------------------------
# Errors: each an InputError naming the file and the key


def assert_names(info: pytest.ExceptionInfo, path: Path, key: str) -> None:
    message = str(info.value)
    assert str(path) in message, message
    assert key in message, message


def test_unknown_name_lists_the_builtin_problems():
    with pytest.raises(InputError, match=r"^problem: unknown problem 'no_such_problem'") as info:
        load_problem("no_such_problem")
    for name in available_problems():
        assert name in str(info.value)


def test_a_problem_file_without_a_robot_is_for_any_robot(tmp_path):
    problem = load_problem(write(tmp_path, BASE.replace('robot = "baxter"\n', "")))
    assert problem.robot is None and problem.mu == 0.5


@pytest.mark.parametrize("name", ["missing.toml", "dir/missing"])
def test_missing_file(tmp_path, name):
    path = tmp_path / name
    with pytest.raises(InputError, match=r"^problem: no such problem file") as info:
        load_problem(path)
    assert str(path) in str(info.value)


def test_invalid_toml_names_the_file(tmp_path):
    path = write(tmp_path, BASE + "mu = \n")
    with pytest.raises(InputError, match=r"not valid TOML") as info:
        load_problem(path)
    assert info.value.field == str(path)


def test_duplicate_key_is_invalid_toml(tmp_path):
    path = write(tmp_path, BASE + "[box]\nsize_m = [1, 1, 1]\n")
    with pytest.raises(InputError, match=r"not valid TOML"):
        load_problem(path)


# (edit applied to BASE, key the message must name)
ERRORS = [
    (lambda t: t + "colour = 'red'\n", "box.colour"),
    (lambda t: "colour = 'red'\n" + t, "colour"),
    (lambda t: t.replace("mu = 0.5\n", ""), "mu"),
    (lambda t: t.split("[box]")[0], "box"),
    (lambda t: t.split("[box]")[0] + "box = 3\n", "box"),
    (lambda t: t.replace("size_m = [0.30, 0.40, 0.30]\n", ""), "box.size_m"),
    (lambda t: t.replace("position_m = [0.75, 0.0, 0.10]\n", ""), "box.position_m"),
    (lambda t: t.replace("[0.30, 0.40, 0.30]", "[0.30, 0.40]"), "box.size_m"),
    (lambda t: t.replace("[0.30, 0.40, 0.30]", '"big"'), "box.size_m"),
    (lambda t: t.replace("[0.75, 0.0, 0.10]", "[0.75, 0.0]"), "box.position_m"),
    (lambda t: t.replace("[0.75, 0.0, 0.10]", "[0.75, true, 0.10]"), "box.position_m[1]"),
    (lambda t: t + "rpy_rad = [0.1, 0.2]\n", "box.rpy_rad"),
    (lambda t: t + 'rpy_rad = ["a", 0.0, 0.0]\n', "box.rpy_rad[0]"),
    (lambda t: t + "rpy_rad = [true, 0.0, 0.0]\n", "box.rpy_rad[0]"),
    (lambda t: t + "rpy_rad = 0.3\n", "box.rpy_rad"),
    (lambda t: t.replace("mu = 0.5", "mu = 0.0"), "mu"),
    (lambda t: t.replace("mu = 0.5", "mu = -0.5"), "mu"),
    (lambda t: t.replace("mu = 0.5", "mu = nan"), "mu"),
    (lambda t: t.replace("mu = 0.5", 'mu = "high"'), "mu"),
    (lambda t: t.replace("mu = 0.5", "mu = true"), "mu"),
    (lambda t: t.replace("palm_radius_m = 0.06", "palm_radius_m = 0"), "palm_radius_m"),
    (lambda t: t.replace("palm_radius_m = 0.06", "palm_radius_m = inf"), "palm_radius_m"),
    (lambda t: t.replace('robot = "baxter"', "robot = 3"), "robot"),
    (lambda t: t.replace('robot = "baxter"', 'robot = ""'), "robot"),
    (lambda t: t.replace('description = "a test problem"', "description = 3"), "description"),
    (lambda t: 'faces = ["+y", "+y"]\n' + t, "faces"),
    (lambda t: 'faces = ["+y", "-q"]\n' + t, "faces[1]"),
    (lambda t: 'faces = { left = "+y", right = "-x" }\n' + t, "faces"),
    (lambda t: 'faces = { left = "+y", right = "-q" }\n' + t, "faces.right"),
    (lambda t: 'faces = ["+y"]\n' + t, "faces"),
    (lambda t: 'faces = "+y"\n' + t, "faces"),
    (lambda t: 'faces = ["+y", "-y", "+x"]\n' + t, "faces"),
    (lambda t: t + "[expect]\nsucess = true\n", "expect.sucess"),
    (lambda t: t + "[expect]\nsuccess = 1\n", "expect.success"),
    (lambda t: t + "[labels]\nclass = 3\n", "labels.class"),
    (lambda t: t + "pose = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n", "box.pose"),
    (lambda t: t.replace("position_m = [0.75, 0.0, 0.10]", "pose = [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], "
                                                           "[0, 0, 0, 1]]"), "box.pose"),
    (lambda t: t.replace("position_m = [0.75, 0.0, 0.10]", "pose = [[1, 0, 0, 0], [0, 1, 0, 0]]"), "box.pose"),
    (lambda t: "face_inset_m = -0.01\n" + t, "face_inset_m"),
    (lambda t: "mass_kg = -1.0\n" + t, "mass_kg"),
    (lambda t: 'mass_kg = "heavy"\n' + t, "mass_kg"),
    (lambda t: "com_box_m = [0.0, 0.0]\n" + t, "com_box_m"),
    (lambda t: "com_box_m = [0.0, 0.5, 0.0]\n" + t, "com_box_m"),
    (lambda t: "safety_factor = 0.9\n" + t, "safety_factor"),
    (lambda t: "disturbance_wrench = [1.0, 2.0, 3.0]\n" + t, "disturbance_wrench"),
    (lambda t: "expect = true\n" + t, "expect"),
]


@pytest.mark.parametrize(("edit", "key"), ERRORS, ids=[f"{k}-{i}" for i, (_, k) in enumerate(ERRORS)])
def test_bad_file_raises_input_error_naming_file_and_key(tmp_path, edit, key):
    path = write(tmp_path, edit(BASE))
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert_names(info, path, key)
    assert info.value.field == f"{path}: {key}"


@pytest.mark.parametrize(("value", "index"), [("[0.30, -0.40, 0.30]", 1), ("[0.0, 0.40, 0.30]", 0),
                                              ("[0.30, 0.40, nan]", 2), ("[0.30, inf, 0.30]", 1)])
def test_bad_box_size_is_refused_naming_the_file_and_the_entry(tmp_path, value, index):
    path = write(tmp_path, BASE.replace("[0.30, 0.40, 0.30]", value))
    with pytest.raises(InputError, match=rf"box\.size_m\[{index}\]") as info:
        load_problem(path)
    assert str(path) in str(info.value)


def test_bad_box_size_names_the_file_key(tmp_path):
    path = write(tmp_path, BASE.replace("[0.30, 0.40, 0.30]", "[0.30, -0.40, 0.30]"))
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert info.value.field == f"{path}: box.size_m[1]"


@pytest.mark.parametrize(("edit", "key"), [
    (lambda t: t + "rpy_rad = [nan, 0.0, 0.0]\n", "box.rpy_rad"),
    (lambda t: t.replace("[0.75, 0.0, 0.10]", "[inf, 0.0, 0.10]"), "box.position_m"),
    (lambda t: t.replace("[0.30, 0.40, 0.30]", "[0.30, 0.40, nan]"), "box.size_m"),
])
def test_non_finite_pose_entries_name_the_file_key(tmp_path, edit, key):
    path = write(tmp_path, edit(BASE))
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert_names(info, path, key)


@pytest.mark.parametrize(("table", "key"), [('success = "yes"', "expect.success"),
                                            ("reason_contains = 3", "expect.reason_contains")])
def test_badly_typed_expect_values_are_refused(tmp_path, table, key):
    path = write(tmp_path, BASE + f"[expect]\n{table}\n")
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert info.value.field == f"{path}: {key}"


def test_faces_must_be_opposite(tmp_path):
    path = write(tmp_path, 'faces = ["+x", "+y"]\n' + BASE)
    with pytest.raises(InputError) as info:
        load_problem(path)
    assert_names(info, path, "faces")


# --------------------------------------------------------------------------------------
# The problem object: constructed in code, validated once, round-tripped through files


def test_a_problem_in_code_needs_only_box_mu_and_palm_radius():
    box = planner.Box((0.3, 0.4, 0.3))
    problem = GraspProblem(box=box, mu=0.5, palm_radius=0.06)
    assert problem.inset_m == 0.06 and problem.face_inset_m is None
    assert problem.obstacles == planner.Obstacles() and problem.faces is None and problem.robot is None
    assert (problem.name, problem.description, problem.source_file) == ("", "", None)
    assert GraspProblem(box=box, mu=1, palm_radius=0.05, face_inset_m=0).inset_m == 0.0
    with pytest.raises(AttributeError):
        problem.mu = 0.6  # type: ignore[misc]
    mapping = GraspProblem(box=box, mu=0.5, palm_radius=0.06, faces={"left": "+y", "right": "-y"})
    assert mapping.forced_faces(("left", "right")) == {"left": "+y", "right": "-y"}
    assert GraspProblem(box=box, mu=0.5, palm_radius=0.06, faces=["-x", "+x"]).forced_faces(("a", "b")) == \
        {"a": "-x", "b": "+x"}
    with pytest.raises(InputError, match=r"^faces: a mapping must name exactly the arms \['a', 'b'\]"):
        mapping.forced_faces(("a", "b"))


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"box": (0.3, 0.4, 0.3)}, "box"),
    ({"mu": 0.0}, "mu"), ({"mu": "0.5"}, "mu"), ({"mu": math.nan}, "mu"),
    ({"palm_radius": -0.06}, "palm_radius"),
    ({"face_inset_m": -1e-3}, "face_inset_m"),
    ({"obstacles": "table"}, "obstacles"),
    ({"faces": ("+y", "+y")}, "faces"), ({"faces": ("+y",)}, "faces"), ({"faces": {"left": "+y"}}, "faces"),
    ({"robot": ""}, "robot"), ({"robot": 3}, "robot"),
    ({"name": 3}, "name"), ({"description": None}, "description"),
    ({"labels": {"class": 3}}, "labels"), ({"expect": ["success"]}, "expect"),
])
def test_a_bad_field_is_a_typed_error_naming_it(kwargs, field):
    values = {"box": planner.Box((0.3, 0.4, 0.3)), "mu": 0.5, "palm_radius": 0.06} | kwargs
    with pytest.raises(InputError) as info:
        GraspProblem(**values)
    assert info.value.field == field


@pytest.mark.parametrize("name", available_problems())
def test_every_builtin_problem_round_trips_through_toml_and_json(tmp_path, name):
    problem = load_problem(name)
    for suffix, text in ((".toml", problem.to_toml()), (".json", problem.to_json())):
        path = tmp_path / f"{name}{suffix}"
        path.write_text(text)
        again = load_problem(path)
        assert again == dataclasses.replace(problem, source_file=path)
        np.testing.assert_array_equal(again.box.pose, problem.box.pose)  # bit for bit
    assert GraspProblem.from_dict(problem.to_dict(), source_file=problem.source_file) == problem


angles = st.floats(-math.pi, math.pi, allow_nan=False)
lengths = st.floats(0.01, 2.0, allow_nan=False)
boxes = st.builds(lambda size, xyz, rpy: planner.Box(tuple(size), pose_from_xyz_rpy(xyz, rpy)),
                  st.lists(lengths, min_size=3, max_size=3),
                  st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3),
                  st.lists(angles, min_size=3, max_size=3))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(box=boxes, mu=st.floats(0.05, 5.0), a=st.floats(0.005, 0.2), inset=st.none() | st.floats(0.0, 0.1),
       faces=st.none() | st.sampled_from([("+x", "-x"), ("-z", "+z"), {"left": "+y", "right": "-y"}]),
       table=st.none() | st.floats(-1.0, 1.0), obstacles=st.lists(boxes, max_size=3),
       labels=st.dictionaries(st.text(min_size=1, max_size=4), st.text(max_size=8)))
def test_random_problems_round_trip_exactly(box, mu, a, inset, faces, table, obstacles, labels):
    problem = GraspProblem(box=box, mu=mu, palm_radius=a, face_inset_m=inset, faces=faces, labels=labels,
                           obstacles=planner.Obstacles(table_height_m=table, boxes=tuple(obstacles)),
                           robot="baxter", name="random", description='a "quoted" \\ line')
    assert GraspProblem.from_toml(problem.to_toml()) == problem
    assert GraspProblem.from_json(problem.to_json()) == problem


# --------------------------------------------------------------------------------------
# One palm, and the load fields


def test_palm_radius_defaults_to_the_robots_palm_and_an_explicit_one_must_fit():
    robot = planner.load_robot("baxter")
    base = load_problem("baxter_carton")
    assert base.palm_radius is None
    with pytest.raises(InputError, match="not resolved"):
        _ = base.inset_m
    resolved = base.for_robot(robot)
    assert resolved.palm_radius == robot.palms["left"].radius_m == resolved.inset_m
    # a copy (not re-validated) equal to the validated replacement, the original untouched
    assert resolved == dataclasses.replace(base, palm_radius=robot.palms["left"].radius_m)
    assert base.palm_radius is None and resolved is not base
    smaller = dataclasses.replace(base, palm_radius=0.04)
    assert smaller.for_robot(robot) is smaller and smaller.inset_m == 0.04
    with pytest.raises(InputError) as info:
        dataclasses.replace(base, palm_radius=0.1).for_robot(robot)
    assert info.value.field == "palm_radius" and "exceeds the robot's palm radius 0.06 m" in str(info.value)


def test_load_fields_round_trip_and_default(tmp_path):
    text = BASE + ""
    text = text.replace("mu = 0.5\n", "mu = 0.5\nmass_kg = 2.5\ncom_box_m = [0.0, 0.1, -0.05]\n"
                                       "safety_factor = 1.5\ndisturbance_wrench = [0.0, 0.0, -5.0, 0.0, 0.2, 0.0]\n")
    problem = load_problem(write(tmp_path, text))
    assert problem.mass_kg == 2.5 and problem.com_box_m == (0.0, 0.1, -0.05) and problem.safety_factor == 1.5
    assert problem.disturbance_wrench == (0.0, 0.0, -5.0, 0.0, 0.2, 0.0)
    np.testing.assert_allclose(problem.com_world, [0.75, 0.1, 0.05], atol=1e-15)
    assert GraspProblem.from_toml(problem.to_toml(), source_file=problem.source_file, name="p") == problem
    assert GraspProblem.from_json(problem.to_json(), source_file=problem.source_file, name="p") == problem
    plain = load_problem(write(tmp_path, BASE, "q.toml"))
    assert plain.mass_kg is None and plain.com_box_m is None and plain.safety_factor == 1.0
    assert "mass_kg" not in plain.to_dict() and "safety_factor" not in plain.to_dict()
    np.testing.assert_array_equal(plain.com_world, plain.box.pose[:3, 3])


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"mass_kg": -0.1}, "mass_kg"), ({"mass_kg": math.nan}, "mass_kg"), ({"com_box_m": (0.0, 0.0, 0.2)}, "com_box_m"),
    ({"com_box_m": (0.0, 0.0)}, "com_box_m"), ({"safety_factor": 0.5}, "safety_factor"),
    ({"disturbance_wrench": (0.0,) * 5}, "disturbance_wrench"), ({"palm_radius": 0.0}, "palm_radius"),
])
def test_bad_load_fields_raise_naming_the_field(kwargs, key):
    box = load_problem("baxter_carton").box
    with pytest.raises(InputError) as info:
        GraspProblem(box=box, mu=0.5, **kwargs)
    assert info.value.field == key


@pytest.mark.parametrize("faces", [None, ("+y", "-y"), {"left": "+y", "right": "-y"}])
def test_a_problem_and_its_plan_go_through_the_standard_pickle(faces):
    """multiprocessing and concurrent.futures pickle what they send: a problem (its labels, expectations and faces by
    arm held as read-only mappings, which the standard pickler refuses) comes back equal and still read-only, and so
    does a plan made from it."""
    import pickle
    from types import MappingProxyType

    from planner import GraspPlanner

    problem = dataclasses.replace(load_problem("baxter_carton"), faces=faces, labels={"source": "camera 2"})
    back = pickle.loads(pickle.dumps(problem))
    assert back == problem and isinstance(back.labels, MappingProxyType) and isinstance(back.expect, MappingProxyType)
    assert back.faces == problem.faces and type(back.faces) is type(problem.faces)
    with pytest.raises(TypeError):
        back.labels["source"] = "camera 3"
    plan = GraspPlanner(problem.robot).plan(problem)
    assert plan.success, plan.reason
    moved = pickle.loads(pickle.dumps(plan))
    assert moved.problem == plan.problem and moved.faces == plan.faces and moved.margin == plan.margin
    assert moved.joint_targets == plan.joint_targets and moved.required_friction == plan.required_friction
    assert moved.verification.checks == plan.verification.checks
