"""Tests of thread safety (planner.threads): one planner shared by four threads plans bit for bit
what it plans alone, on all three robots; the pieces it is built from are safe to share.

Before issue 13, two threads calling one planner died with SIGSEGV or SIGABRT inside
``casadi.Function.call`` (one IPOPT ``nlpsol`` called twice at once), and the face IK's
``FramePoseEvaluator``, ``RobotModel.palm_poses`` and the collision checker wrote into one
shared buffer each.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from golden_plans import record

from planner import GraspPlanner, load_problem, load_robot, plan_grasp
from planner.box import Box
from planner.collision import CollisionChecker
from planner.exceptions import InputError
from planner.kinematics import FramePoseEvaluator
from planner.seeds import face_ik
from planner.threads import FunctionPool, default_pool_size
from planner.transforms import make_transform, rot_z

THREADS = 4
PROBLEMS = {  # per robot: problems without and with collision avoidance at work (a table)
    "baxter": ("baxter_carton", "baxter_rotated", "baxter_on_table"),
    "dual_ur5": ("dual_ur5_box",),
    "dual_panda": ("dual_panda_box",),
}


def _in_threads(work, jobs: list, n: int = THREADS) -> list:
    """``work(job)`` for every job from ``n`` threads at once, each taking the jobs in its own order."""
    start = threading.Barrier(n)

    def worker(k: int) -> list:
        start.wait()
        order = [(k + i) % len(jobs) for i in range(len(jobs))]
        return [(i, work(jobs[i])) for i in order]

    with ThreadPoolExecutor(n) as pool:
        return [r for future in [pool.submit(worker, k) for k in range(n)] for r in future.result()]


def test_four_threads_sharing_planners_plan_bit_for_bit_as_one():
    planners = {robot: GraspPlanner(robot) for robot in PROBLEMS}
    jobs = [(robot, load_problem(name)) for robot, names in PROBLEMS.items() for name in names]
    alone = [record(planners[robot].plan(problem)) for robot, problem in jobs]
    assert all(r["success"] for r in alone)
    results = _in_threads(lambda job: record(planners[job[0]].plan(job[1])), jobs + jobs)
    assert len(results) == THREADS * 2 * len(jobs)
    for index, rec in results:
        assert rec == alone[index % len(jobs)], jobs[index % len(jobs)][1].name
    built = max(nlp._functions.built for planner in planners.values() for nlp in planner._nlps.values())
    assert 1 <= built <= default_pool_size()  # the pools stay within their size


def test_plan_grasp_from_four_threads_uses_one_cached_planner():
    boxes = [Box((0.3, 0.4, 0.3), make_transform(rot_z(yaw), (0.75, 0.0, 0.1))) for yaw in (0.0, 0.1, -0.1)]
    alone = [record(plan_grasp(box, "baxter")) for box in boxes]
    for index, rec in _in_threads(lambda box: record(plan_grasp(box, "baxter")), boxes):
        assert rec == alone[index]


def test_frame_pose_evaluator_palm_poses_and_collisions_are_per_thread():
    robot = load_robot("baxter")
    problem = load_problem("baxter_carton")
    checker = CollisionChecker(robot)
    evaluate = FramePoseEvaluator(robot.palm_kinematics)
    rng = np.random.default_rng(3)
    thetas = [np.clip(robot.rest + 0.3 * rng.normal(size=robot.nv), robot.lower, robot.upper) for _ in range(40)]

    def everything(theta):
        views = evaluate(theta)
        kinematics = [v.copy() for v in views]
        poses = robot.palm_poses(theta)
        return kinematics, poses, checker.check(theta, problem, poses)

    alone = [everything(theta) for theta in thetas]
    for index, (kinematics, poses, report) in _in_threads(everything, thetas):
        ref_kinematics, ref_poses, ref_report = alone[index]
        for a, b in zip(kinematics, ref_kinematics, strict=True):
            np.testing.assert_array_equal(a, b)
        for arm in robot.arms:
            np.testing.assert_array_equal(poses[arm], ref_poses[arm])
        assert report == ref_report


def test_face_ik_runs_from_four_threads_bit_for_bit_as_alone():
    """The face IK binds its thread's step buffers once per run: runs from four threads at once, on
    reachable and unreachable faces, give what they give alone, bit for bit."""
    robot = load_robot("dual_ur5")
    box = load_problem("dual_ur5_box").box
    rng = np.random.default_rng(5)
    pairs = [(box.face(a), box.face(b)) for a, b in (("+y", "-y"), ("-y", "+y"), ("+x", "-x"), ("+z", "-z"))]
    jobs = [(pair, np.clip(robot.rest + 0.5 * rng.normal(size=robot.nv), robot.lower, robot.upper))
            for pair in pairs for _ in range(5)]

    def run(job):
        ik = face_ik(robot, job[0], job[1], 0.05)
        return ik.theta.tobytes(), ik.position_error_m, ik.normal_error, ik.iterations, ik.converged, ik.centred

    alone = [run(job) for job in jobs]
    assert any(r[4] for r in alone) and not all(r[4] for r in alone)  # both kinds of run
    results = _in_threads(run, jobs)
    assert len(results) == THREADS * len(jobs)
    for index, result in results:
        assert result == alone[index]


def _peak_use(pool: FunctionPool, calls: int, threads: int) -> tuple[int, bool]:
    """The most sets in use at once while ``threads`` threads check out ``calls`` sets, and whether
    one set was ever handed to two callers."""
    busy, shared, peak = set(), [False], [0]
    lock = threading.Lock()

    def use(_):
        with pool.checkout() as functions:
            with lock:
                shared[0] |= id(functions) in busy
                busy.add(id(functions))
                peak[0] = max(peak[0], len(busy))
            time.sleep(0.005)
            with lock:
                busy.discard(id(functions))

    _in_threads(use, list(range(calls)), n=threads)
    return peak[0], shared[0]


def test_a_function_pool_never_hands_one_set_to_two_callers():
    pool = FunctionPool(["first"], lambda: ["copy"], size=2)
    assert _peak_use(pool, 12, 6) == (2, False) and pool.built == 2


def test_a_pool_of_one_is_a_lock():
    pool = FunctionPool(["only"], lambda: pytest.fail("a pool of one never copies"), size=1)
    assert _peak_use(pool, 8, 4) == (1, False) and pool.built == 1


def test_reserve_builds_up_to_the_pool_size_before_any_caller():
    copies = []
    pool = FunctionPool(["first"], lambda: copies.append(1) or [f"copy {len(copies)}"], size=2)
    pool.reserve(3)
    assert pool.built == 2 and len(copies) == 1
    pool.reserve(2)  # already there: no more
    assert len(copies) == 1
    with pool.checkout() as a, pool.checkout() as b:  # two callers at once: no build left to wait for
        assert {a[0], b[0]} == {"first", "copy 1"} and len(copies) == 1

    def broken():
        raise RuntimeError("cannot build")

    failing = FunctionPool("first", broken, size=3)
    with pytest.raises(RuntimeError, match="cannot build"):
        failing.reserve(2)
    assert failing.built == 1


def test_a_failed_copy_is_not_counted_and_bad_sizes_are_refused():
    def broken():
        raise RuntimeError("cannot build")

    pool = FunctionPool("first", broken, size=3)
    with pool.checkout():  # the first set is busy: the next caller must copy, and the copy fails
        with pytest.raises(RuntimeError, match="cannot build"), pool.checkout():
            pass
        assert pool.built == 1
    for bad in (0, 1.5, "2", True):
        with pytest.raises(InputError, match="size"):
            FunctionPool("x", lambda: "y", size=bad)


def test_a_background_call_runs_in_its_worker_a_busy_worker_says_so_and_errors_reach_the_caller():
    """:class:`planner.threads.Background`: a call runs in the worker thread (the same thread for every call); while
    it runs, a second submit returns None (the caller runs its call itself: no thread queues behind another's); an
    exception raised in the worker is raised where the result is read."""
    from planner.threads import Background

    worker = Background("palmgrasp-test-worker")
    names = [worker.submit(lambda: threading.current_thread().name).result(timeout=10) for _ in range(3)]
    assert names == ["palmgrasp-test-worker"] * 3
    release = threading.Event()
    blocked = worker.submit(release.wait, 10.0)
    assert worker.submit(lambda: 1) is None
    release.set()
    assert blocked.result(timeout=10) is True
    failing = worker.submit(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        failing.result(timeout=10)
    assert worker.submit(lambda: 2).result(timeout=10) == 2  # free again after the error


def _child_submits(out) -> None:  # (module level: a forked multiprocessing target)
    from planner.load.selection import LOAD_WORKER

    future = LOAD_WORKER.submit(lambda: threading.current_thread().name)
    out.put(None if future is None else future.result(timeout=10))


def test_a_forked_child_starts_its_own_worker_even_if_the_parents_was_busy():
    """A process forked while the parent's worker runs a call has none of the parent's threads: its first submit
    starts its own worker (it neither waits for the parent's call nor hangs on its queue)."""
    import multiprocessing

    from planner.load.selection import LOAD_WORKER

    release = threading.Event()
    busy = LOAD_WORKER.submit(release.wait, 30.0)
    assert busy is not None
    try:
        context = multiprocessing.get_context("fork")
        out = context.Queue()
        child = context.Process(target=_child_submits, args=(out,))
        child.start()
        try:
            assert out.get(timeout=30) == "palmgrasp-load"
        finally:
            child.join(timeout=30)
            if child.is_alive():
                child.kill()
        assert child.exitcode == 0
    finally:
        release.set()
        busy.result(timeout=30)
