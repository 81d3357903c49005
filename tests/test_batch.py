"""plan_many: the plans of a sequential loop, bit for bit, on 2 processes and on a 2-worker Dask
LocalCluster; any executor; a custom setup file in the workers; errors as BatchError naming the
problem (a raising problem, a dead worker), never a hang; workers stopped on every exit (the
end, an error, Ctrl-C, a killed caller); bad arguments refused at the call.

The stored benchmark subset (24 problems, three robots) is the workload; records compare
every field of ``plan.to_dict()`` but the times, floats as ``float.hex``.
"""

from __future__ import annotations

import concurrent.futures as cf
import copyreg
import dataclasses
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from types import MappingProxyType

import pytest
from batch_helpers import die_on, record, worker_planner_ids
from palm_scenes import pid_gone

from planner import GraspPlanner, InputError, PlannerError, RobotError, batch, load_problem, load_robot
from planner.batch import BatchError, plan_many
from planner.benchmarks.suite import load_subset
from planner.nlp import NLPOptions
from planner.plan import PlannerOptions

SUBSET = [b.problem for b in load_subset()]
STOP_S = 15.0  # [s] longest wait for a stopped process to be gone


@pytest.fixture(scope="module")
def sequential() -> list[dict]:
    """The subset planned in a plain loop, one planner per robot (as tests/golden_plans.py does)."""
    planners: dict[str, GraspPlanner] = {}
    out = []
    for p in SUBSET:
        if p.robot not in planners:
            planners[p.robot] = GraspPlanner(p.robot)
        out.append(record(planners[p.robot].plan(p)))
    return out


def all_gone(pids, timeout_s: float = STOP_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while not all(pid_gone(p) for p in pids):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def new_children(before: set[int]) -> set[int]:
    return {p.pid for p in multiprocessing.active_children()} - before


def children() -> set[int]:
    return {p.pid for p in multiprocessing.active_children()}


def test_two_processes_give_the_plans_of_a_sequential_loop(sequential):
    before = children()
    plans = plan_many(SUBSET, workers=2, progress=False)  # robot None: each problem's own
    first = next(plans)
    started = new_children(before)
    assert len(started) == 2
    plans = [first, *plans]
    assert [record(p) for p in plans] == sequential
    assert all(plan.problem == problem.for_robot(load_robot(problem.robot))
               for plan, problem in zip(plans, SUBSET, strict=True))
    assert all_gone(started)


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker dask.distributed.LocalCluster (one thread per worker process) and its client;
    every worker and nanny process is gone after the module."""
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as lc, \
            Client(lc) as client:
        pids = set(client.run(os.getpid).values())
        pids |= {n.process.pid for n in lc.workers.values()}  # the nannies
        yield client
    assert all_gone(pids)


def test_local_cluster_gives_the_plans_of_a_sequential_loop(cluster, sequential):
    plans = list(plan_many(SUBSET, None, cluster, progress=False))
    assert [record(p) for p in plans] == sequential
    assert all(plan.problem == problem.for_robot(load_robot(problem.robot))
               for plan, problem in zip(plans, SUBSET, strict=True))
    unordered = list(plan_many(SUBSET[:6], None, cluster, ordered=False, progress=False))
    assert sorted(i for i, _ in unordered) == list(range(6))
    assert all(record(plan) == sequential[i] for i, plan in unordered)


def test_map_command_on_a_dask_scheduler(cluster, tmp_path):
    from planner.cli import main

    out = tmp_path / "map"
    address = cluster.scheduler.address
    assert main(["map", "baxter_carton", "--grid", "2", "--half-width", "0.05", "--scheduler", address,
                 "--out", str(out), "--no-html", "--quiet"]) == 0
    data = json.loads((out / "map.json").read_text())
    assert data["cells_total"] == 4 and data["workers"] == f"dask {address}"


def test_throughput_benchmark_runs_every_mode(cluster):
    """Two suite problems, once, sequential and a 1-process pool, and the cluster by its address."""
    import io

    from planner.benchmarks.throughput import run

    text = io.StringIO()
    report = run("baxter", 2, [1], 1, ["sequential", "pool"], scheduler=cluster.scheduler.address, out=text)
    rows = {(r["mode"], r["workers"]): r for r in report["rows"]}
    assert set(rows) == {("sequential", 1), ("pool", 1), (f"dask {cluster.scheduler.address}", 2)}
    assert all(r["same_plans_as_sequential"] and r["plans_per_s_median"] > 0 for r in rows.values())
    assert "load average" in text.getvalue()


def test_custom_setup_file_works_in_the_workers(tmp_path):
    """A setup file of the user's (here a copy of Baxter's, elsewhere): the workers load it by its path."""
    from planner.data import data_dir

    path = tmp_path / "my_cell.toml"
    path.write_text((data_dir("robots") / "baxter.toml").read_text())
    problems = [dataclasses.replace(load_problem(n), robot=None)
                for n in ("baxter_carton", "baxter_out_of_reach", "baxter_rotated")]
    planner = GraspPlanner(path)
    expected = [record(planner.plan(p)) for p in problems]
    plans = list(plan_many(problems, path, workers=2, progress=False))
    assert [record(p) for p in plans] == expected
    assert {p.robot for p in plans} == {str(path.resolve())}


def test_a_held_pool_builds_its_planner_once_for_every_call():
    carton, rotated = load_problem("baxter_carton"), load_problem("baxter_rotated")
    with batch.process_pool(1, "baxter") as pool:
        assert [p.success for p in plan_many([carton], "baxter", pool, progress=False)] == [True]
        held = pool.submit(worker_planner_ids).result()
        assert [p.success for p in plan_many([rotated, carton], "baxter", pool, progress=False)] == [True, True]
        assert pool.submit(worker_planner_ids).result() == held and [r for r, _ in held] == ["baxter"]


def test_forkserver_workers_plan_too(sequential):
    """Their parent is the fork server, not the caller: they must not take it for a dead caller.
    (fork is not tested here: the test process runs threads, e.g. the Dask client's.)"""
    plans = list(plan_many(SUBSET[:2], workers=1, start_method="forkserver", progress=False))
    assert [record(p) for p in plans] == sequential[:2]


def test_warm_worker_builds_the_planner_plan_many_uses():
    key = (batch.robot_source("baxter"), batch.dumps(PlannerOptions()))
    assert batch.warm_worker("baxter") == os.getpid()
    assert key in batch._WORKER_PLANNERS


def test_any_executor_also_threads_which_share_no_running_planner(sequential):
    """A thread pool: the plans of the loop (plans in one process run one at a time)."""
    baxter = [i for i, p in enumerate(SUBSET) if p.robot == "baxter"]
    with cf.ThreadPoolExecutor(2) as pool:
        done = dict(plan_many([SUBSET[i] for i in baxter], "baxter", pool, ordered=False, progress=False))
    assert sorted(done) == list(range(len(baxter)))
    assert [record(done[k]) for k in range(len(baxter))] == [sequential[i] for i in baxter]


def test_a_raising_problem_is_a_batch_error_naming_it_after_the_plans_before_it():
    carton = load_problem("baxter_carton")
    other = dataclasses.replace(load_problem("dual_ur5_box"), name="")  # meant for another robot
    before = children()
    plans = plan_many([carton, other, carton], "baxter", workers=1, progress=False)
    assert next(plans).success
    started = new_children(before)
    with pytest.raises(BatchError) as info:
        next(plans)
    e = info.value
    assert isinstance(e, PlannerError)
    assert (e.index, e.problem, e.error_type) == (1, other, "InputError")
    assert str(e).startswith("problems[1] (unnamed, box at (0.600, 0.000, 0.300) m): InputError: robot: "
                             "the problem is meant for robot 'dual_ur5'")
    assert "Traceback" in e.worker_traceback and "planner.plan(problem)" in e.worker_traceback
    assert all_gone(started)


def test_a_dead_worker_is_a_batch_error_not_a_hang():
    carton = load_problem("baxter_carton")
    problems = [dataclasses.replace(carton, name=n) for n in ("a", "b", "crash", "d")]
    spawn = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(1, mp_context=spawn, initializer=die_on, initargs=("crash",)) as pool:
        got = []
        with pytest.raises(BatchError) as info:
            for plan in plan_many(problems, "baxter", pool, progress=False):
                got.append(plan.problem.name)
    assert got == ["a", "b"]
    assert (info.value.index, info.value.error_type) == (2, "BrokenProcessPool")
    assert "the task ended without a plan" in str(info.value)


def test_leaving_the_loop_early_stops_the_pool():
    before = children()
    plans = plan_many([load_problem("baxter_carton")] * 1000, "baxter", workers=1, progress=False)
    next(plans)
    started = new_children(before)
    plans.close()  # what a `break` out of a for loop does
    assert all_gone(started)


_CALLER = """
import multiprocessing
from planner import load_problem, plan_many
if __name__ == "__main__":
    plans = plan_many([load_problem("baxter_carton")] * 100000, "baxter", workers=2, progress=False)
    next(plans)
    print(" ".join(str(p.pid) for p in multiprocessing.active_children()), flush=True)
    for _ in plans:
        pass
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_workers_stop_with_their_caller(sig, tmp_path):
    """Ctrl-C: the caller terminates its workers and exits; SIGKILL (no clean-up runs): the
    workers notice their parent is gone and exit on their own."""
    script = tmp_path / "caller.py"
    script.write_text(_CALLER)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline()
        pids = [int(p) for p in line.split()]
        assert len(pids) == 2, proc.stderr.read() if proc.poll() is not None else line
        assert not any(pid_gone(p) for p in pids)
        proc.send_signal(sig)
        proc.wait(STOP_S)
        assert all_gone(pids)
        if sig == signal.SIGINT:
            assert "KeyboardInterrupt" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_problems_and_options_cross_the_wire_exactly():
    problem = dataclasses.replace(load_problem("baxter_elbow_obstacle"), labels={"k": "v"})
    back = batch.loads(batch.dumps(problem))
    assert back == problem and isinstance(back.labels, MappingProxyType) and isinstance(back.expect, MappingProxyType)
    options = PlannerOptions(nlp=NLPOptions(ipopt={"print_level": 0}))
    assert batch.loads(batch.dumps(options)).key() == options.key()
    assert MappingProxyType not in copyreg.dispatch_table  # pickling elsewhere is unchanged
    assert len(batch.dumps(problem)) < 3000  # [bytes] a task: the problem (with an obstacle box) ...
    assert len(batch.dumps(options)) < 1500  # ... and the options


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"executor": object()}, "executor"),
    ({"executor": cf.ThreadPoolExecutor(1), "workers": 2}, "workers"),
    ({"workers": 0}, "workers"),
    ({"chunk_size": 0}, "chunk_size"),
    ({"max_in_flight": 0}, "max_in_flight"),
    ({"start_method": "thread"}, "start_method"),
    ({"options": "fast"}, "options"),
    ({"ordered": "yes"}, "ordered"),
    ({"progress": 1}, "progress"),
])
def test_bad_arguments_are_refused_at_the_call(kwargs, field):
    with pytest.raises(InputError) as info:
        plan_many(SUBSET, "baxter", **kwargs)
    assert info.value.field == field
    if isinstance(kwargs.get("executor"), cf.Executor):
        kwargs["executor"].shutdown()


def test_unknown_robot_is_refused_at_the_call():
    with pytest.raises(RobotError, match="unknown robot setup 'baxterr'"):
        plan_many(SUBSET, "baxterr")


def test_a_problem_that_is_none_or_names_no_robot_is_refused_before_any_process_starts():
    before = children()
    with pytest.raises(InputError, match=r"problems\[0\]: expected a planner.GraspProblem, got dict"):
        next(plan_many([{"mu": 0.5}], "baxter", progress=False))
    carton = dataclasses.replace(load_problem("baxter_carton"), robot=None)
    with pytest.raises(InputError, match=r"problems\[0\].robot: missing \('baxter_carton'\)"):
        next(plan_many([carton], progress=False))
    assert not new_children(before)


def test_process_pool_refuses_a_bad_start_method():
    with pytest.raises(InputError, match="start_method"):
        batch.process_pool(1, start_method="threads")


def _child_commands(parents: set[int]) -> list[str]:
    """The command lines of the running processes whose parent is one of ``parents`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            if ppid in parents:
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    out.append(f.read().replace(b"\0", b" ").decode(errors="replace"))
        except (OSError, ValueError, IndexError):
            continue
    return out


def test_the_pools_workers_keep_the_loads_solves_in_their_own_processes():
    """The default pool's workers plan one problem per core: they start no load solver process of their own
    (:mod:`planner.load.solver_process`), while plans with a mass verify their loads as the caller's do."""
    before = children()
    plans = plan_many([load_problem("baxter_carton")] * 4, "baxter", workers=2, progress=False)
    first = next(plans)
    workers = new_children(before)
    assert len(workers) == 2 and first.success and first.verification.load is not None
    assert not [c for c in _child_commands(workers) if "solver_process" in c]
    rest = list(plans)
    assert [p.faces for p in rest] == [first.faces] * 3 and all(p.verification.load.within_limits for p in rest)
    assert all_gone(workers)
