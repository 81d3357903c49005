"""Property campaign (issue 13): random problems, files and API values give a result or a
:class:`~planner.PlannerError`, never another exception, never a false success, never a hang.

- problems: boxes around each robot's workspace and far from it, over the whole accepted
  range of mu and palm radii, with forced faces, insets, a table and obstacle boxes, planned on
  all three robots; every success is re-verified by the independent audit
  (:mod:`planner.benchmarks.audit`: the URDFs' own pinocchio models, the box alone) and every
  plan must finish within :data:`PLAN_TIME_BOUND_S`;
- files: the built-in problem, setup and pose files and a small robot's URDF, mutated (bytes
  flipped, cut, inserted, numbers swapped for other tokens), read by ``load_problem``,
  ``load_setup`` / ``load_robot`` and ``palmgrasp check``, with nothing printed by the C++
  libraries;
- API values: anything (numbers of every kind, strings, bytes, booleans, complex numbers,
  containers, numpy arrays of every dtype) in every argument of ``GraspProblem``, ``Box``,
  ``Obstacles``, ``GraspPlanner.plan``, ``PlannerOptions`` and the geometry functions.

Hypothesis runs derandomized (a fixed seed, no example database): the default run takes a few
hundred examples; ``python -m pytest -m campaign tests/test_properties.py`` runs ten thousand
per property (hours; run it before a release, not in CI).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from setup_files import two_arm_setup, two_arm_urdf, write_setup

from planner import (
    Box,
    GraspPlanner,
    GraspProblem,
    Obstacles,
    PlannerError,
    check_fcgc,
    check_fcgc_2d,
    closure_margin,
    load_problem,
    required_friction,
)
from planner.benchmarks.audit import Auditor
from planner.cli import main
from planner.commands.check import EXAMPLE_TOML
from planner.data import data_dir
from planner.geometry.paper3d import fcgc_verdict
from planner.plan import PlannerOptions
from planner.robot_model import clear_cache, load_robot
from planner.robot_setup import load_setup
from planner.transforms import make_transform, rpy_to_matrix
from planner.validation import LENGTH_RANGE_M, MU_RANGE, POSITION_LIMIT_M

PLAN_TIME_BOUND_S = 120.0
"""Longest a single plan may take (IPOPT's iteration limit bounds every solve; this catches a hang)."""


def _settings(examples: int) -> settings:
    return settings(derandomize=True, database=None, max_examples=examples, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                           HealthCheck.data_too_large, HealthCheck.filter_too_much])


# --------------------------------------------------------------------------------------
# Strategies

def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


MUS = st.one_of(st.sampled_from([0.3, 0.5, 0.8, 1.0]), _log_uniform(*MU_RANGE))
RADII = st.one_of(st.floats(0.03, 0.08), _log_uniform(*LENGTH_RANGE_M))
ANGLES = st.floats(-math.pi, math.pi)

ANYTHING = st.one_of(
    st.none(), st.booleans(), st.just(np.True_), st.integers(-10, 10), st.just(10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.complex_numbers(max_magnitude=10), st.text(max_size=4),
    st.binary(max_size=4), st.lists(st.floats(-2, 2), max_size=5), st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    st.frozensets(st.integers(0, 3), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    *(hnp.arrays(dtype, hnp.array_shapes(min_dims=0, max_dims=2, max_side=5))
      for dtype in (np.float64, np.int64, np.bool_, np.complex128, "<U2")),
    hnp.arrays(object, hnp.array_shapes(max_dims=2, max_side=4), elements=st.integers(0, 3)),
    st.just(np.eye(4)), st.just(np.zeros((200_000,))), st.just([["+y", "-y"]]), st.just(("+y", "-y")),
    st.just({"left": "+y", "right": "-y"}), st.just({"+y", "-y"}),
    st.builds(lambda: Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))),
)
"""Any value, good or bad, for any argument."""


def poses(limit: float = 2.0) -> st.SearchStrategy[np.ndarray]:
    """Rigid transforms with positions in ``[-limit, limit]^3`` [m]."""
    return st.builds(lambda rpy, xyz: make_transform(rpy_to_matrix(*rpy), xyz),
                     st.tuples(ANGLES, ANGLES, ANGLES), st.tuples(*[st.floats(-limit, limit)] * 3))


CARTON = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
HOME = {robot: load_problem(name).box.pose[:3, 3] for robot, name in
        (("baxter", "baxter_carton"), ("dual_ur5", "dual_ur5_box"), ("dual_panda", "dual_panda_box"))}


PALM_RADII = st.none() | st.floats(0.005, 0.06)
"""Contact radii the built-in robots' 6 cm palms admit (None: the palm's own)."""


@st.composite
def problems(draw) -> tuple[str, GraspProblem]:
    """A robot and a problem for it: mostly near the robot's default box, sometimes anywhere."""
    robot = draw(st.sampled_from(sorted(HOME)))
    near = draw(st.booleans()) or draw(st.booleans())
    if near:
        centre = HOME[robot] + np.array(draw(st.tuples(*[st.floats(-0.15, 0.15)] * 3)))
        size = draw(st.tuples(*[st.floats(0.15, 0.5)] * 3))
        rpy = draw(st.tuples(*[st.floats(-0.4, 0.4)] * 3))
        mu, radius = draw(st.sampled_from([0.3, 0.5, 0.8, 1.0])), draw(PALM_RADII)
    else:
        centre = np.array(draw(st.tuples(*[st.floats(-POSITION_LIMIT_M, POSITION_LIMIT_M)] * 3)))
        size = draw(st.tuples(*[_log_uniform(*LENGTH_RANGE_M)] * 3))
        rpy = draw(st.tuples(ANGLES, ANGLES, ANGLES))
        mu, radius = draw(MUS), draw(PALM_RADII)
    box = Box(size, make_transform(rpy_to_matrix(*rpy), centre))
    faces = draw(st.one_of(st.none(), st.sampled_from([("+y", "-y"), ("-y", "+y"), ("+x", "-x"), ("+z", "-z")])))
    inset = draw(st.one_of(st.none(), st.floats(0.0, 0.1)))
    table = draw(st.one_of(st.none(), st.floats(-0.5, 0.2)))
    boxes = draw(st.lists(st.builds(lambda xyz, s: Box((s, s, s), make_transform(None, xyz)),
                                    st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-0.5, 1.5)),
                                    st.floats(0.02, 0.3)), max_size=2))
    return robot, GraspProblem(box=box, mu=mu, palm_radius=radius, face_inset_m=inset, faces=faces,
                               obstacles=Obstacles(table_height_m=table, boxes=tuple(boxes)))


_PLANNERS: dict[str, GraspPlanner] = {}
_AUDITORS: dict[str, Auditor] = {}


def _planner(robot: str) -> GraspPlanner:
    if robot not in _PLANNERS:
        _PLANNERS[robot] = GraspPlanner(robot)
        _AUDITORS[robot] = Auditor(robot)
    return _PLANNERS[robot]


# --------------------------------------------------------------------------------------
# Problems


def _plan_and_audit(case: tuple[str, GraspProblem], capfd) -> None:
    """Random problems on the three robots: a plan in time, nothing printed by the C++ libraries, and
    a success passes the independent audit."""
    robot, problem = case
    planner = _planner(robot)
    capfd.readouterr()
    t0 = time.perf_counter()
    plan = planner.plan(problem)
    assert time.perf_counter() - t0 < PLAN_TIME_BOUND_S
    assert capfd.readouterr().err == ""
    assert plan.success == (plan.status.name == "VERIFIED") and (plan.success or plan.reason)
    if plan.success:
        audit = _AUDITORS[robot].audit(plan.joint_targets, plan.faces, plan.problem, plan.margin, plan.palm_mounts)
        assert audit.passed, audit.failures
        assert all(c.passed for c in plan.verification.checks)


def test_random_problems_plan_in_time_and_every_success_passes_the_audit(capfd):
    _settings(30)(given(problems())(lambda case: _plan_and_audit(case, capfd)))()


@pytest.mark.campaign
def test_random_problems_plan_in_time_and_every_success_passes_the_audit_campaign(capfd):
    _settings(10_000)(given(problems())(lambda case: _plan_and_audit(case, capfd)))()


# --------------------------------------------------------------------------------------
# Files

_MUTATIONS = st.lists(st.tuples(st.sampled_from(["flip", "cut", "insert", "swap"]), st.integers(0, 10**6),
                                st.sampled_from([b"", b"0", b"-", b"1e999", b"nan", b"[", b"]", b"{", b"=", b'"',
                                                 b"\n", b"\xff", b"true", b"[[obstacles]]\n", b"9" * 400,
                                                 b"\x00", b"#", b".", b"robot = 'x'\n", b"[box]\n", b"x" * 300])),
                      min_size=1, max_size=4)


def _mutate(data: bytes, mutations) -> bytes:
    for op, where, token in mutations:
        i = where % (len(data) + 1)
        if op == "flip" and data:
            i %= len(data)
            data = data[:i] + bytes([data[i] ^ 0x5A]) + data[i + 1:]
        elif op == "cut":
            data = data[:i]
        elif op == "insert":
            data = data[:i] + token + data[i:]
        else:  # swap a number for the token
            numbers = [k for k in range(len(data)) if data[k:k + 1].isdigit()]
            if numbers:
                k = numbers[where % len(numbers)]
                data = data[:k] + token + data[k + 1:]
    return data


PROBLEM_FILES = sorted(data_dir("problems").glob("*.toml"))
SETUP_FILES = sorted(data_dir("robots").glob("*.toml"))


def _mutated_problem_file(tmp_path_factory, source: Path, mutations, suffix: str) -> None:
    """Mutated problem files (TOML, or the same problem as JSON): a problem or a PlannerError."""
    data = source.read_bytes() if suffix == ".toml" else load_problem(source).to_json().encode()
    path = tmp_path_factory.mktemp("problem") / f"p{suffix}"
    path.write_bytes(_mutate(data, mutations))
    try:
        problem = load_problem(path)
    except PlannerError as e:
        assert "\n" not in str(e) and len(str(e)) < 2000
        return
    assert GraspProblem.from_toml(problem.to_toml()).mu == problem.mu  # what was read can be written back


def _mutated_setup_file(tmp_path_factory, source: Path, mutations, build: bool, capfd) -> None:
    """Mutated robot setup files: a setup (and a model) or a PlannerError; nothing printed by the C++ libraries."""
    path = tmp_path_factory.mktemp("setup") / "s.toml"
    path.write_bytes(_mutate(source.read_bytes(), mutations))
    capfd.readouterr()
    try:
        load_setup(path)
        if build:
            load_robot(path)
    except PlannerError as e:
        assert "\n" not in str(e)
    finally:
        clear_cache()
    assert capfd.readouterr().err == ""


def _mutated_urdf(tmp_path_factory, mutations, capfd) -> None:
    """Mutated URDFs of a small two-arm robot: a model or a one-line RobotError; urdfdom's own
    complaints go into that line, not to the terminal."""
    folder = tmp_path_factory.mktemp("urdf")
    urdf = two_arm_urdf(folder)
    urdf.write_bytes(_mutate(urdf.read_bytes(), mutations))
    setup = write_setup(folder, two_arm_setup(urdf))
    capfd.readouterr()
    try:
        load_robot(setup)
    except PlannerError as e:
        assert "\n" not in str(e)
    finally:
        clear_cache()
    assert capfd.readouterr().err == ""


def _mutated_pose_file(tmp_path_factory, mutations, capsys) -> None:
    """Mutated ``palmgrasp check`` pose files: exit 0, or exit 2 with one line on stderr."""
    path = tmp_path_factory.mktemp("poses") / "poses.toml"
    path.write_bytes(_mutate(EXAMPLE_TOML.encode(), mutations))
    status = main(["check", str(path)])
    err = capsys.readouterr().err
    assert status in (0, 2) and (status == 0 or err.count("\n") == 1), err


@pytest.fixture
def tmp_factory(tmp_path_factory):
    return tmp_path_factory


def test_mutated_problem_files(tmp_factory):
    _settings(150)(given(st.sampled_from(PROBLEM_FILES), _MUTATIONS, st.sampled_from([".toml", ".json"]))(
        lambda source, mutations, suffix: _mutated_problem_file(tmp_factory, source, mutations, suffix)))()


@pytest.mark.campaign
def test_mutated_problem_files_campaign(tmp_factory):
    _settings(10_000)(given(st.sampled_from(PROBLEM_FILES), _MUTATIONS, st.sampled_from([".toml", ".json"]))(
        lambda source, mutations, suffix: _mutated_problem_file(tmp_factory, source, mutations, suffix)))()


def test_mutated_setup_files(tmp_factory, capfd):
    _settings(60)(given(st.sampled_from(SETUP_FILES), _MUTATIONS, st.booleans())(
        lambda source, mutations, build: _mutated_setup_file(tmp_factory, source, mutations, build, capfd)))()


@pytest.mark.campaign
def test_mutated_setup_files_campaign(tmp_factory, capfd):
    _settings(10_000)(given(st.sampled_from(SETUP_FILES), _MUTATIONS, st.booleans())(
        lambda source, mutations, build: _mutated_setup_file(tmp_factory, source, mutations, build, capfd)))()


def test_mutated_urdfs(tmp_factory, capfd):
    _settings(60)(given(_MUTATIONS)(lambda mutations: _mutated_urdf(tmp_factory, mutations, capfd)))()


@pytest.mark.campaign
def test_mutated_urdfs_campaign(tmp_factory, capfd):
    _settings(10_000)(given(_MUTATIONS)(lambda mutations: _mutated_urdf(tmp_factory, mutations, capfd)))()


def test_mutated_pose_files(tmp_factory, capsys):
    _settings(100)(given(_MUTATIONS)(lambda mutations: _mutated_pose_file(tmp_factory, mutations, capsys)))()


@pytest.mark.campaign
def test_mutated_pose_files_campaign(tmp_factory, capsys):
    _settings(10_000)(given(_MUTATIONS)(lambda mutations: _mutated_pose_file(tmp_factory, mutations, capsys)))()


# --------------------------------------------------------------------------------------
# API values


def _valid_or_planner_error(call) -> object:
    try:
        return call()
    except PlannerError as e:
        assert "\n" not in str(e) and len(str(e)) < 2000, str(e)[:300]
        return None


@st.composite
def corrupted(draw, good: dict) -> dict:
    """``good`` arguments (each a strategy) with none, one or two of them replaced by anything."""
    values = {key: draw(strategy) for key, strategy in good.items()}
    for key in draw(st.lists(st.sampled_from(sorted(good)), max_size=2, unique=True)):
        values[key] = draw(ANYTHING)
    return values


PROBLEM_ARGUMENTS = corrupted({
    "box": st.just(CARTON), "mu": MUS, "palm_radius": RADII, "face_inset_m": st.none() | st.floats(0.0, 1e3),
    "obstacles": st.none() | st.just(Obstacles(table_height_m=0.0)), "faces": st.none() | st.just(("+y", "-y")),
    "robot": st.none() | st.just("baxter"), "name": st.text(max_size=3), "description": st.text(max_size=3),
    "labels": st.just({}), "expect": st.just({})})


def _problem_from_anything(kwargs: dict) -> None:
    """GraspProblem from any arguments: a validated problem (numbers as floats) or a PlannerError."""
    problem = _valid_or_planner_error(lambda: GraspProblem(**kwargs))
    if problem is not None:
        assert type(problem.mu) is float and (problem.palm_radius is None or type(problem.palm_radius) is float)
        assert problem.faces is None or all(type(f) is str for f in (
            problem.faces.values() if isinstance(problem.faces, dict | type(problem.labels)) else problem.faces))
        _valid_or_planner_error(lambda: GraspProblem.from_toml(problem.to_toml()))


def _geometry_from_anything(kwargs: dict) -> None:
    """The geometry functions on any arguments: finite results or a PlannerError."""
    T1, T2, a, mu, grasp = (kwargs[k] for k in ("T1", "T2", "a", "mu", "grasp"))
    margin = _valid_or_planner_error(lambda: closure_margin(T1, T2, a, mu, grasp=grasp))
    if margin is not None:
        assert math.isfinite(margin)
        report = check_fcgc(T1, T2, a, mu, grasp=grasp)
        assert report.is_fcgc in (True, False) and math.isfinite(report.margin)
        assert fcgc_verdict(T1, T2, a, mu, grasp=grasp) == (report.is_fcgc, report.failed_step)
        mu_star = required_friction(T1, T2, a, grasp=grasp)
        assert mu_star > 0.0


def _box_obstacles_options_from_anything(kwargs: dict) -> None:
    """Box, Obstacles and PlannerOptions from any arguments: valid objects or a PlannerError."""
    size, pose, table, boxes, option = (kwargs[k] for k in ("size", "pose", "table", "boxes", "option"))
    box = _valid_or_planner_error(lambda: Box(size, pose))
    if box is not None:
        assert all(type(s) is float for s in box.size) and box.pose.dtype == float
    _valid_or_planner_error(lambda: Obstacles(table_height_m=table, boxes=boxes))
    _valid_or_planner_error(lambda: PlannerOptions(stop_tolerance_m=option))
    _valid_or_planner_error(lambda: PlannerOptions(ik_iterations=option))
    _valid_or_planner_error(lambda: check_fcgc_2d(option, 1.0, 0.0, 0.1, 0.5))


def _plan_call_from_anything(q_start, faces) -> None:
    """GraspPlanner.plan with any q_start and faces: a plan or a PlannerError."""
    planner = _planner("baxter")
    problem = _valid_or_planner_error(lambda: GraspProblem(box=CARTON, mu=0.5, palm_radius=0.06, faces=faces))
    if problem is not None:
        _valid_or_planner_error(lambda: planner.plan(problem, q_start=q_start))


GEOMETRY_ARGUMENTS = corrupted({"T1": poses(POSITION_LIMIT_M) | poses(), "T2": poses(POSITION_LIMIT_M) | poses(),
                                "a": RADII, "mu": MUS, "grasp": st.sampled_from(["outside-in", "inside-out"])})
BOX_ARGUMENTS = corrupted({"size": st.tuples(*[RADII] * 3), "pose": poses(POSITION_LIMIT_M),
                           "table": st.none() | st.floats(-POSITION_LIMIT_M, POSITION_LIMIT_M),
                           "boxes": st.sampled_from([(), (CARTON,), [CARTON] * 40]), "option": st.floats(0, 1)})
Q_STARTS = st.one_of(ANYTHING, st.fixed_dictionaries({"left": ANYTHING, "right": ANYTHING}),
                     st.fixed_dictionaries({"left": st.lists(st.floats(-4, 4), min_size=7, max_size=7),
                                            "right": st.lists(st.floats(-4, 4), min_size=7, max_size=7)}))


def test_problem_from_anything():
    _settings(300)(given(PROBLEM_ARGUMENTS)(_problem_from_anything))()


@pytest.mark.campaign
def test_problem_from_anything_campaign():
    _settings(10_000)(given(PROBLEM_ARGUMENTS)(_problem_from_anything))()


def test_geometry_from_anything():
    _settings(300)(given(GEOMETRY_ARGUMENTS)(_geometry_from_anything))()


@pytest.mark.campaign
def test_geometry_from_anything_campaign():
    _settings(10_000)(given(GEOMETRY_ARGUMENTS)(_geometry_from_anything))()


def test_box_obstacles_options_from_anything():
    _settings(300)(given(BOX_ARGUMENTS)(_box_obstacles_options_from_anything))()


@pytest.mark.campaign
def test_box_obstacles_options_from_anything_campaign():
    _settings(10_000)(given(BOX_ARGUMENTS)(_box_obstacles_options_from_anything))()


def test_plan_call_from_anything():
    _settings(100)(given(Q_STARTS, ANYTHING)(_plan_call_from_anything))()


@pytest.mark.campaign
def test_plan_call_from_anything_campaign():
    _settings(10_000)(given(Q_STARTS, ANYTHING)(_plan_call_from_anything))()
