"""planner.compiled: the face IK's step compiled to machine code gives CasADi's virtual machine's numbers bit
for bit (hypothesis, on every built-in robot), and so the same plans; the settings, the cache, and the fall
backs to the virtual machine (no compiler, a compiler that fails, one whose code gives other numbers)."""

from __future__ import annotations

import dataclasses
import logging
import stat
import sys

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import GraspPlanner, load_problem, load_robot
from planner.benchmarks.suite import generate_suite
from planner.compiled import cache_dir, compiled, compiler, enabled, same_numbers
from planner.exceptions import InputError
from planner.seeds import _PARAMETERS, _parameters, face_ik, face_ik_step

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")

ROBOTS = ("baxter", "dual_ur5", "dual_panda")


def _square(name: str = "square") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.vertcat(ca.sumsqr(x), ca.sqrt(ca.fabs(x[0])) * ca.sin(x[1]))])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder of its own (and the default compiler, compiling on)."""
    monkeypatch.setenv("PALMGRASP_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("PALMGRASP_COMPILE", raising=False)
    monkeypatch.delenv("CC", raising=False)
    return tmp_path


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_the_compiled_face_ik_step_gives_the_virtual_machines_numbers_bit_for_bit(name, data):
    """The planner's step (compiled) against the same Function in CasADi's virtual machine, on random postures
    within the joint limits and random parameter blocks (aims, normals, frames, extents, the relaxed flag, the
    damping and the step bound at the scales the face IK uses): every output bit equal."""
    robot = load_robot(name)
    step = robot.face_ik_step
    assert step.function.class_name() == "External"
    vm = face_ik_step(robot, compile=False)
    assert vm.function.class_name() == "SXFunction"
    lower, upper = robot.sampling_limits
    theta = np.array([data.draw(st.floats(lo, hi)) for lo, hi in zip(lower, upper, strict=True)])
    params = np.array(data.draw(st.lists(st.floats(-2.0, 2.0), min_size=_PARAMETERS, max_size=_PARAMETERS)))
    params[-3] = float(data.draw(st.booleans()))  # relaxed
    params[-2] = data.draw(st.sampled_from([1e-7, 1e-3, 0.1, 10.0, 100.0]))  # lambda
    params[-1] = data.draw(st.sampled_from([0.05, 1.0]))  # the step bound
    x = np.concatenate([theta, params])
    assert step(x)[0].tobytes() == vm(x)[0].tobytes()


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_the_face_iks_loop_in_c_gives_the_python_loops_results_bit_for_bit(name, data):
    """The face IK's Levenberg-Marquardt loop in C (``robot.face_ik_step.run``, the planner's) against the same loop
    in Python (``run_python``, around the same compiled step) on whole runs: a random face pair of a random box of
    the robot's benchmark suite, aimed at the centres or at random offsets (the centre-of-mass seed's), from a random
    posture within the joint limits, relaxing or not, with the iteration limits the planner uses: the same posture,
    errors, iterations and relaxed flag, every bit. Most of these runs stall off their faces and relax, the branches
    a converging run never takes."""
    robot = load_robot(name)
    step = robot.face_ik_step
    assert step.loop is not None  # (a compiler is here: the module is skipped without one)
    problems = _suite(name)
    problem = problems[data.draw(st.integers(0, len(problems) - 1))]
    names = data.draw(st.sampled_from([("+x", "-x"), ("-x", "+x"), ("+y", "-y"), ("-y", "+y"), ("+z", "-z"),
                                       ("-z", "+z")]))
    faces = tuple(problem.box.face(n) for n in names)
    offsets = data.draw(st.none() | st.tuples(*[st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1))] * 2))
    lower, upper = robot.sampling_limits
    theta = np.array([data.draw(st.floats(lo, hi)) for lo, hi in zip(lower, upper, strict=True)])
    parameters = _parameters(faces, problem.inset_m, 1e-3, 1.0, offsets)
    args = (theta, parameters, data.draw(st.sampled_from([8, 30, 60])), 1e-10, 1e-3, data.draw(st.booleans()))
    native, python = step.run(*args), step.run_python(*args)
    assert native[0].tobytes() == python[0].tobytes() and native[1:] == python[1:]


def test_the_face_iks_loop_in_c_converges_where_the_python_loop_does():
    """Runs that converge (the built-in problems' own pairs from the rest posture and from their plans' postures, on
    every built-in robot) also agree bit for bit, and :func:`~planner.seeds.face_ik` reports them as converged: the
    loop's early exit and its count of iterations."""
    converged = 0
    for problem_name in ("baxter_carton", "dual_ur5_box", "dual_panda_box", "dual_ur5_crossed"):
        planner = GraspPlanner(load_problem(problem_name).robot)
        plan = planner.plan(load_problem(problem_name))
        robot, problem = planner.robot, plan.problem  # (its palm radius resolved)
        faces = tuple(problem.box.face(plan.faces[arm]) for arm in robot.arms)
        for start in (robot.rest, robot.joint_vector(plan.q)):
            parameters = _parameters(faces, problem.inset_m, 1e-3, 1.0)
            args = (np.clip(start, robot.lower, robot.upper), parameters, 30, 1e-10, 1e-3, True)
            native, python = robot.face_ik_step.run(*args), robot.face_ik_step.run_python(*args)
            assert native[0].tobytes() == python[0].tobytes() and native[1:] == python[1:]
            ik = face_ik(robot, faces, start, problem.inset_m)
            converged += ik.converged
            assert ik.theta.tobytes() == native[0].tobytes() and ik.iterations == native[3]
    assert converged >= 6


def test_a_loop_that_differs_from_pythons_is_not_used(cache, monkeypatch, caplog):
    """The check run when the library is loaded (:meth:`~planner.seeds.FaceIKStep.same_runs`) rejects a loop in C
    that is off by one iteration's damping (a loop whose ``lam * 0.3`` is ``lam * 0.31``): a WARNING, and the face
    IK runs its Python loop around the compiled step (compiled into a cache folder of its own)."""
    import planner.seeds as seeds

    monkeypatch.setattr(seeds, "_LOOP_SOURCE", seeds._LOOP_SOURCE.replace("lam * 0.3;", "lam * 0.31;"))
    with caplog.at_level(logging.WARNING, logger="planner.seeds"):
        step = face_ik_step(load_robot("dual_ur5"))
    assert step.function.class_name() == "External" and step.loop is None
    assert any("differs from its loop in Python" in r.getMessage() for r in caplog.records)


_SUITES: dict[str, list] = {}


def _suite(name: str) -> list:
    if name not in _SUITES:
        _SUITES[name] = [b.problem for b in generate_suite(name, 12, seed=5)]
    return _SUITES[name]


def test_plans_are_the_same_with_the_compiled_step_and_without(monkeypatch):
    """Ten dual_ur5 suite problems (two of them run the branch search: 0028 and 0053, 80-90 face IK runs each)
    and the built-in dual_ur5 problem, planned on a model whose face IK runs in the virtual machine
    (``PALMGRASP_COMPILE=0``) and on the default one: the same plans (joint targets, margins, faces, every
    candidate's outcome)."""
    compiled_robot = load_robot("dual_ur5")
    assert compiled_robot.face_ik_step.function.class_name() == "External"
    monkeypatch.setenv("PALMGRASP_COMPILE", "0")
    vm_robot = dataclasses.replace(compiled_robot)  # a fresh model: its face IK is built now, in the VM
    vm_planner = GraspPlanner(vm_robot)
    assert vm_robot.face_ik_step.function.class_name() == "SXFunction"
    monkeypatch.delenv("PALMGRASP_COMPILE")
    planner = GraspPlanner(compiled_robot)
    problems = [b.problem for b in generate_suite("dual_ur5", 54, seed=0) if b.id in (
        "dual_ur5-0004", "dual_ur5-0012", "dual_ur5-0020", "dual_ur5-0028", "dual_ur5-0033", "dual_ur5-0041",
        "dual_ur5-0045", "dual_ur5-0050", "dual_ur5-0051", "dual_ur5-0053")]
    assert len(problems) == 10
    for problem in [*problems, load_problem("dual_ur5_box")]:
        a, b = planner.plan(problem), vm_planner.plan(problem)
        assert a.success == b.success and a.faces == b.faces and a.margin == b.margin
        assert a.joint_targets == b.joint_targets
        assert [(c.faces, c.outcome, c.margin) for c in a.candidates] == [(c.faces, c.outcome, c.margin)
                                                                         for c in b.candidates]


def test_a_compiled_function_is_cached_and_loaded_again(cache):
    """The first build compiles into the cache folder (one library, named by the function); the second loads that
    library (not rebuilt: the same file, untouched) and gives the same numbers."""
    f = _square()
    first = compiled(f)
    libraries = list(cache.glob("square-*.so"))
    assert first.class_name() == "External" and len(libraries) == 1
    stamp = libraries[0].stat().st_mtime_ns
    second = compiled(_square())
    assert second.class_name() == "External"
    assert list(cache.glob("*.so")) == libraries and libraries[0].stat().st_mtime_ns == stamp
    assert not list(cache.glob(".build-*"))  # no build folder left behind
    assert same_numbers(f, second)
    np.testing.assert_array_equal(np.asarray(second([0.3, -1.2, 2.0])), np.asarray(f([0.3, -1.2, 2.0])))


def test_compiling_can_be_turned_off_and_its_setting_is_checked(cache, monkeypatch):
    """``PALMGRASP_COMPILE=0`` keeps the virtual machine's Function (nothing compiled); a value other than 0 or 1
    is a typed error naming the variable, its value and what is allowed."""
    f = _square()
    monkeypatch.setenv("PALMGRASP_COMPILE", "0")
    assert not enabled() and compiled(f) is f
    assert not list(cache.iterdir())
    monkeypatch.setenv("PALMGRASP_COMPILE", "yes")
    with pytest.raises(InputError, match=r"^PALMGRASP_COMPILE: 'yes' is not allowed: 1 \(compile .*\) or 0 "):
        compiled(f)


def test_without_a_compiler_the_virtual_machine_runs(cache, monkeypatch, caplog):
    """``CC`` naming no program: no compiler, the Function itself, said at INFO."""
    monkeypatch.setenv("CC", str(cache / "no-such-cc"))
    assert compiler() is None
    f = _square()
    with caplog.at_level(logging.INFO, logger="planner.compiled"):
        assert compiled(f) is f
    assert any("no C compiler found" in r.getMessage() and r.levelno == logging.INFO for r in caplog.records)


def _script(folder, name: str, body: str) -> str:
    path = folder / name
    path.write_text(f"#!{sys.executable}\n{body}")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return str(path)


def test_a_compiler_that_fails_leaves_the_virtual_machine(cache, monkeypatch, caplog):
    """A compiler that exits with an error: a WARNING with its first line of output, the Function itself, no
    library in the cache."""
    cc = _script(cache.parent, "failing-cc", "import sys\nprint('fatal: out of memory', file=sys.stderr)\n"
                                             "sys.exit(1)\n")
    monkeypatch.setenv("CC", cc)
    f = _square()
    with caplog.at_level(logging.WARNING, logger="planner.compiled"):
        assert compiled(f) is f
    assert any("could not compile square (fatal: out of memory)" in r.getMessage() and "PALMGRASP_COMPILE=0" in
               r.getMessage() for r in caplog.records)
    assert not list(cache.glob("*.so"))


def test_an_unwritable_cache_folder_leaves_the_virtual_machine(tmp_path, monkeypatch, caplog):
    """A cache folder that cannot be made (a file stands where it should be): a WARNING that names the remedies,
    the Function itself."""
    (tmp_path / "blocked").write_text("a file, not a folder")
    monkeypatch.setenv("PALMGRASP_CACHE_DIR", str(tmp_path / "blocked" / "cache"))
    monkeypatch.delenv("PALMGRASP_COMPILE", raising=False)
    monkeypatch.delenv("CC", raising=False)
    f = _square()
    with caplog.at_level(logging.WARNING, logger="planner.compiled"):
        assert compiled(f) is f
    assert any("could not compile square" in r.getMessage() and "PALMGRASP_CACHE_DIR" in r.getMessage()
               for r in caplog.records)


def test_compiled_code_that_gives_other_numbers_is_not_used(cache, monkeypatch, caplog):
    """A compiler whose code rounds differently (it compiles the generated C with ``sqrt`` replaced by a
    slightly larger one): the bit-for-bit check rejects it, with a WARNING, and the virtual machine's Function
    is used."""
    real = compiler()
    cc = _script(cache.parent, "sloppy-cc", f"""import subprocess, sys
args = sys.argv[1:]
for k, a in enumerate(args):
    if a.endswith('.c'):
        text = open(a).read().replace('sqrt(', '(1.0 + 1e-15) * sqrt(')
        open(a, 'w').write(text)
sys.exit(subprocess.run({real!r} + args).returncode)
""")
    monkeypatch.setenv("CC", cc)
    f = _square()
    with caplog.at_level(logging.WARNING, logger="planner.compiled"):
        assert compiled(f) is f
    assert any("differs from CasADi's virtual machine" in r.getMessage() for r in caplog.records)


def test_same_numbers_tells_a_last_bit_apart():
    """The check itself: ``x (1 + 2^-52)`` is not ``x`` in the last bit, and NaN where both give NaN (the square
    root of a negative input) counts as the same."""
    x = ca.SX.sym("x", 4)
    assert not same_numbers(ca.Function("a", [x], [x]), ca.Function("b", [x], [x * (1.0 + 2.0**-52)]))
    assert same_numbers(ca.Function("c", [x], [ca.sqrt(x)]), ca.Function("d", [x], [ca.sqrt(x)]))


def test_the_default_cache_folder(monkeypatch, tmp_path):
    """``PALMGRASP_CACHE_DIR``, else ``$XDG_CACHE_HOME/palmgrasp``, else ``~/.cache/palmgrasp``."""
    monkeypatch.setenv("PALMGRASP_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("PALMGRASP_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "palmgrasp"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "palmgrasp"
