"""The load's solver process (:mod:`planner.load.solver_process`): a real child Python process, its answers against
new clarabel solvers in this process, its errors, its death, a fork, and its end with the planner's process."""

from __future__ import annotations

import dataclasses
import functools
import os
import select
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from palm_scenes import pid_gone

from planner import SolverError, load_problem
from planner.load import ContactModel, load_wrench
from planner.load.contact import palm_contacts
from planner.load.solver_process import PROGRAM_LIMIT, SOLVER_PROCESS, ProgramData, posture_bytes
from planner.load.statics import _program
from planner.transforms import make_transform, rpy_to_matrix

G = 9.81


@pytest.fixture
def process():
    """The solver process, up (started if it was not) and on; stopped after the test if the test broke it."""
    SOLVER_PROCESS.enabled = True
    assert SOLVER_PROCESS.wait_ready()
    yield SOLVER_PROCESS
    SOLVER_PROCESS.enabled = True
    if not SOLVER_PROCESS.ready:
        SOLVER_PROCESS.stop()


def posture(rng, radius_m: float):
    """A least squeeze's program (palm radius ``radius_m``: each radius its own program) at a random pair of
    facing palms, with a random load: the program, its entries and its right-hand side."""
    turn = rpy_to_matrix(*rng.normal(scale=0.3, size=3))
    palms = {}
    for arm, side in (("left", 1.0), ("right", -1.0)):
        R = turn @ np.array([[1.0, 0, 0], [0, 0, -side], [0, side, 0]])
        T = make_transform(R, turn @ np.array([0.0, 0.2 * side, 0.0]) + rng.normal(scale=0.02, size=3))
        palms[arm] = palm_contacts(T, radius_m, 0.6, ContactModel())
    load = load_wrench(rng.uniform(0.5, 6.0), np.array([0.0, 0.0, -G]), rng.normal(scale=1.0, size=6), 1.5)
    program = _program(palms, False, None)
    com = rng.normal(scale=0.03, size=3)
    values, b = program.posed(palms, com, None, -load)
    return Case(program, program._posture(palms, com, None, -load, None), values, b)


@dataclasses.dataclass
class Case:
    program: object
    raw: tuple  # (the posture: the arguments of ProgramData.entries)
    values: np.ndarray  # (its entries posed here)
    b: np.ndarray

    @property
    def posture(self) -> bytes:
        return posture_bytes(*self.raw)  # (what the child is sent)

    def send(self, process):
        return process.submit(self.program.key, self.program.definition, self.posture)

    def reference(self) -> tuple[str, np.ndarray]:
        """A new clarabel solver in this process, of the entries posed here (the planner's own solves are bit for
        bit this: tests/test_load.py)."""
        solution = self.program.definition.new_solver(self.values, self.b[self.program.b_at]).solve()
        return str(solution.status), np.asarray(solution.x)

    def check(self, answer) -> str:
        status, z = answer
        want_status, want_z = self.reference()
        assert status == want_status and np.array_equal(z, want_z)
        return status


def test_the_process_solves_as_a_new_solver_does_bit_for_bit_beyond_the_programs_it_keeps(process):
    """More programs than the child keeps (:data:`PROGRAM_LIMIT`), visited in an order that makes it drop and be
    sent again the ones it dropped: every answer is a new solver's in this process, status and solution bit for
    bit, and the child is the same process throughout."""
    rng = np.random.default_rng(3)
    pid = process.pid
    # each radius is a palm model, so a program (held here: the planner's own cache keeps fewer)
    cases = [posture(rng, 0.03 + 0.0005 * k) for k in range(PROGRAM_LIMIT + 6)]
    order = [*range(len(cases)), *range(8), *rng.integers(0, len(cases), size=40)]
    solved = set()
    for k in order:
        request = cases[k].send(process)
        assert request is not None  # (one request at a time, each read before the next: never busy)
        solved.add(cases[k].check(request()))
    assert "Solved" in solved and process.pid == pid and process.ready
    assert len(process._known) == PROGRAM_LIMIT


def test_an_unread_answer_is_kept_for_its_request_and_a_busy_process_declines(process):
    """A request left unread is read by the next submit (when its answer is there) and kept for its caller; while the
    child is still on it, the next submit is declined (None: the caller solves it itself), never queued."""
    rng = np.random.default_rng(5)
    first, second = posture(rng, 0.045), posture(rng, 0.046)
    early = first.send(process)
    assert early is not None
    later = second.send(process)
    if later is not None:  # (the child had answered already: that answer was read for its request)
        assert early.answer is not None
    deadline = time.monotonic() + 10.0
    while later is None and time.monotonic() < deadline:
        later = second.send(process)
    assert later is not None
    first.check(early())
    second.check(later())


def test_a_clarabel_error_in_the_process_is_the_librarys_and_the_process_goes_on(process):
    """clarabel raising in the child (a malformed program: its matrix's pattern is out of range) reaches the planner
    as a :class:`~planner.SolverError` naming clarabel's message; the child answers the next program."""
    rng = np.random.default_rng(7)
    case = posture(rng, 0.051)
    program = case.program
    broken = ProgramData(**{**program.definition.fields(), "indices": program.definition.indices + 10_000})
    request = process.submit(10**12, broken, case.posture)  # (a key no program of this process has)
    status, _ = request()
    assert status.startswith("error: ")
    with pytest.raises(SolverError, match="clarabel failed on the load statics: "):
        program._answer(lambda: (status, np.zeros(0)), None)
    case.check(case.send(process)())


def test_a_killed_process_leaves_the_solve_to_the_planner_and_a_plan_goes_on(process):
    """The child killed with a solve pending: reading it finds the child dead, the program is solved in the
    planner's process (the same bits), later solves stay there (``submit`` declines), and a plan with a mass
    succeeds; :meth:`~planner.load.solver_process.SolverProcess.stop` then lets a new child start."""
    from planner import GraspPlanner

    rng = np.random.default_rng(9)
    case = posture(rng, 0.052)
    pid = process.pid
    request = case.send(process)
    solved = functools.partial(case.program._answer, request, case.raw)
    os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 10.0
    while not pid_gone(pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    status, z, known = solved()  # (posed and solved here: nothing computed beside)
    case.check((status, z))
    assert known is None
    assert not process.ready and case.send(process) is None
    plan = GraspPlanner("dual_panda").plan(load_problem("dual_panda_box"))
    assert plan.success and plan.verification.load.within_limits
    process.stop()
    assert process.wait_ready() and process.pid != pid


def test_a_forked_child_starts_its_own_process_and_leaves_its_parents_alone(process):
    """A fork (a multiprocessing pool's, say) has its parent's solver process object but not its process: it starts
    its own for its solves, which answer right, and stops it; the parent's child still answers."""
    rng = np.random.default_rng(13)
    case = posture(rng, 0.053)
    parent_pid = process.pid
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # (the fork: report its own process and answer on the pipe, then leave without clean-up)
        code = 1
        try:
            os.close(read)
            before = SOLVER_PROCESS.pid
            ok = SOLVER_PROCESS.wait_ready()
            status, z = case.send(SOLVER_PROCESS)()
            want_status, want_z = case.reference()
            mine = SOLVER_PROCESS.pid
            SOLVER_PROCESS.stop()
            os.write(write, f"{before} {ok} {mine} {status == want_status and np.array_equal(z, want_z)}".encode())
            code = 0
        finally:
            os._exit(code)
    os.close(write)
    deadline = time.monotonic() + 60.0  # (a fork that hangs is killed, and the test fails, rather than wait forever)
    while (status := os.waitpid(child, os.WNOHANG)) == (0, 0):
        if time.monotonic() > deadline:
            os.kill(child, signal.SIGKILL)
            status = os.waitpid(child, 0)
            break
        time.sleep(0.05)
    with os.fdopen(read) as f:
        report = f.read().split()
    assert status[1] == 0 and len(report) == 4, (status, report)
    before, ok, mine, right = report
    assert before == "None" and ok == "True" and right == "True"
    assert int(mine) != parent_pid and pid_gone(int(mine))
    case.check(case.send(process)())
    assert process.pid == parent_pid


_PLANNER = """
import sys
from planner import GraspPlanner, load_problem
from planner.load.solver_process import SOLVER_PROCESS
planner = GraspPlanner("dual_panda")
plan = planner.plan(load_problem("dual_panda_box"))
SOLVER_PROCESS.wait_ready()
plan = planner.plan(load_problem("dual_panda_box"))
print(SOLVER_PROCESS.pid, plan.success, flush=True)
if sys.argv[1] == "wait":
    sys.stdin.read()
"""


@pytest.mark.parametrize("end", ["exits", "killed"])
def test_the_process_ends_with_the_planners_process(end):
    """A planner's process that exits stops its child (by its PID, at exit); one killed (no clean-up runs) leaves it
    the end of its pipe, and it ends too."""
    planner = subprocess.Popen([sys.executable, "-c", textwrap.dedent(_PLANNER), "wait" if end == "killed" else "go"],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert select.select([planner.stdout], [], [], 120.0)[0], "the planner printed nothing in 120 s"
        pid, success = planner.stdout.readline().split()
        assert success == "True" and pid != "None"
        if end == "killed":
            planner.kill()
        assert planner.wait(timeout=60) == (-signal.SIGKILL if end == "killed" else 0)
    finally:
        if planner.poll() is None:
            planner.kill()
            planner.wait()
    deadline = time.monotonic() + 10.0
    while not pid_gone(int(pid)) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert pid_gone(int(pid))


def test_the_environment_switch_keeps_every_solve_in_the_planners_process():
    """``PALMGRASP_SOLVER_PROCESS=0``: a plan with a mass starts no solver process (and still holds its load)."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(_PLANNER), "go"], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "PALMGRASP_SOLVER_PROCESS": "0"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["None", "True"]


def test_the_child_imports_neither_casadi_nor_pinocchio(process):
    """The child runs this module as a script: numpy, scipy and clarabel only (a pickle of the planner's own objects
    would import :mod:`planner`, and its casadi and pinocchio, there)."""
    with open(f"/proc/{process.pid}/maps") as f:
        maps = f.read()
    assert "clarabel" in maps and "casadi" not in maps and "pinocchio" not in maps
