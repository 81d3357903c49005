"""Solves run ahead of the search in a second thread (planner/speculation.py): the same plans, no thread left."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from planner import InputError
from planner.batch import worker_planner
from planner.benchmarks.suite import generate_suite
from planner.candidates import CandidateOutcome
from planner.nlp import DEADLINE_STATUS
from planner.plan import GraspPlanner, PlannerOptions
from planner.speculation import Replay, Speculation

CASES = [("dual_ur5", 0, "dual_ur5-0050"), ("dual_ur5", 0, "dual_ur5-0034"), ("dual_ur5", 0, "dual_ur5-0053"),
         ("dual_panda", 0, "dual_panda-0035"), ("baxter", 0, "baxter-0010")]
"""Suite problems whose candidates fail seed after seed (capped solves from off the faces, the rest posture)."""


def suite_problem(robot: str, seed: int, problem_id: str):
    index = int(problem_id.rsplit("-", 1)[1])
    return next(p.problem for p in generate_suite(robot, index + 1, seed=seed) if p.id == problem_id)


def speculation_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("palmgrasp-speculation")]


def without_times(plan) -> dict:
    d = plan.to_dict()
    d.pop("time_s")
    d["solver"].pop("time_s")
    return d


@pytest.fixture(scope="module")
def planners():
    """Per robot: the planner with solves run ahead (forced on: the machine may have one core) and without."""
    out = {}
    for robot in {robot for robot, *_ in CASES}:
        ahead = GraspPlanner(robot, PlannerOptions(time_budget_s=None))
        ahead._speculate = True
        out[robot] = ahead, GraspPlanner(robot, PlannerOptions(time_budget_s=None, speculative_solves=False))
    return out


@pytest.mark.parametrize(("robot", "seed", "problem_id"), CASES)
def test_plans_are_the_same_with_solves_run_ahead(planners, monkeypatch, robot, seed, problem_id):
    """The plan, bit for bit but for its times, with and without the solves run ahead (each of these problems
    starts some of its solves ahead, in the worker threads), and no worker thread left when it returns."""
    ahead, alone = planners[robot]
    problem = suite_problem(robot, seed, problem_id)
    runs = []
    close = Speculation.close

    def spy(self):
        runs.append(self.started)
        close(self)

    monkeypatch.setattr(Speculation, "close", spy)
    with_ahead = ahead.plan(problem)
    assert runs and runs[0] >= 1, runs
    assert without_times(with_ahead) == without_times(alone.plan(problem))
    assert len(runs) == 1  # (the planner without it made none)
    assert not speculation_threads()


def test_no_thread_outlives_a_plan_that_runs_out_of_time(monkeypatch):
    """The budget runs out (forced: at the first check after a solve started ahead) while that solve runs: the
    plan says what the budget cut short, every solve started ahead is done (stopped at its next iteration, or dropped
    before it ran), and no worker thread is left when the plan returns."""
    import planner.plan as plan_module

    planner = GraspPlanner("dual_ur5", PlannerOptions(time_budget_s=None))
    planner._speculate = True
    runs = []
    start, close, check = Speculation._start, Speculation.close, plan_module._Run.check_time

    def started(self, *args):
        runs.append(self)
        return start(self, *args)

    def out_of_time(self):
        if runs and runs[-1].started:
            raise plan_module._OutOfTime()
        check(self)

    stopped = []

    def closing(self):
        futures = list(self._futures.values())
        close(self)
        stopped.extend(f.done() for f in futures)  # none still running (or waiting to run) after the close

    monkeypatch.setattr(Speculation, "_start", started)
    monkeypatch.setattr(Speculation, "close", closing)
    monkeypatch.setattr(plan_module._Run, "check_time", out_of_time)
    plan = planner.plan(suite_problem("dual_ur5", 0, "dual_ur5-0014"))
    assert runs and stopped and all(stopped)
    assert any(c.outcome == CandidateOutcome.NOT_TRIED or "time budget" in c.reason for c in plan.candidates)
    assert not speculation_threads()


def test_a_cancelled_solve_stops_at_its_first_iteration():
    planner = GraspPlanner("dual_ur5", PlannerOptions(speculative_solves=False))
    problem = suite_problem("dual_ur5", 0, "dual_ur5-0050").for_robot(planner.robot)
    faces = {f.name: f for f in problem.box.faces()}
    pair = (faces["-z"], faces["+z"])
    free = planner._relaxation.solve(problem, pair, planner.robot.rest, max_iter=30)
    assert free.iterations > 5
    cancel = threading.Event()
    cancel.set()
    stopped = planner._relaxation.solve(problem, pair, planner.robot.rest, max_iter=30, cancel=cancel)
    assert stopped.status == DEADLINE_STATUS and stopped.iterations == 0 and not stopped.converged
    again = planner._relaxation.solve(problem, pair, planner.robot.rest, max_iter=30)  # the event was the solve's
    assert again.iterations == free.iterations and np.array_equal(again.theta, free.theta)


def test_the_batch_workers_do_not_run_solves_ahead():
    """They run one plan per core already (planner/batch.py)."""
    from planner.batch import _WORKER_LOCK, _wire

    robot_key, blob = _wire("dual_ur5", PlannerOptions())
    with _WORKER_LOCK:
        planner = worker_planner(robot_key, blob)
    assert planner.options.speculative_solves is False and not planner._speculate


@pytest.mark.parametrize("value", ["yes", 1, None, math.nan])
def test_a_bad_speculative_solves_option_is_an_input_error(value):
    with pytest.raises(InputError, match=r"^speculative_solves: expected True or False"):
        PlannerOptions(speculative_solves=value)


def test_a_replay_computes_each_item_once_for_every_reader():
    computed = []

    def items():
        for k in range(4):
            computed.append(k)
            yield k

    replay = Replay(items())
    first = iter(replay)
    assert [next(first), next(first)] == [0, 1] and computed == [0, 1]
    assert list(replay) == [0, 1, 2, 3] and computed == [0, 1, 2, 3]  # a second reader, to the end
    assert list(first) == [2, 3] and list(replay) == [0, 1, 2, 3] and computed == [0, 1, 2, 3]


def test_one_set_of_functions_means_no_solves_ahead(monkeypatch):
    """``planner.threads.pool_size = 1`` (a lock): the workers could not solve beside the search."""
    import planner.threads as threads

    monkeypatch.setattr(threads, "pool_size", 1)
    assert not GraspPlanner("dual_ur5")._speculate
