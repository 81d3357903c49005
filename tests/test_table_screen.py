"""The table-aware face screen of the candidates (planner.candidates.table_screen): a box through
the table is refused with the depth, a face resting on the table is skipped before any solve."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner import Box, CandidateOutcome, GraspPlanner, GraspProblem, Obstacles, PlanStatus
from planner.candidates import TABLE_TOLERANCE_M, blocked_by_table, table_screen
from planner.cli import main
from planner.robot_model import load_robot
from planner.transforms import make_transform, rot_x, rot_z

TABLE = Obstacles(table_height_m=0.0)


def carton(z: float, *, size=(0.30, 0.40, 0.30), R=None, table=TABLE, **kwargs) -> GraspProblem:
    return GraspProblem(box=Box(size, make_transform(R, (0.72, 0.0, z))), mu=0.5, palm_radius=0.06,
                        obstacles=table, **kwargs)


@pytest.fixture(scope="module")
def planner():
    return GraspPlanner("baxter")


def test_a_box_through_the_table_is_refused_with_the_depth(planner):
    plan = planner.plan(carton(0.05))  # bottom at z = -0.10: 10 cm through the table top at 0
    why = ("the box passes 0.100 m through the table: its lowest corner is at z = -0.100 m, "
           "the table top at z = 0.000 m")
    assert not plan.success and plan.status is PlanStatus.NO_CANDIDATE
    assert plan.reason == f"no face pair can be grasped: {why}"
    assert plan.solver is None and plan.verification is None  # refused before any solve
    assert len(plan.candidates) == 6
    assert all(c.outcome is CandidateOutcome.SKIPPED and c.reason == why for c in plan.candidates)


def test_a_turned_box_through_the_table_reports_its_lowest_corner():
    robot = load_robot("baxter")
    R = rot_z(0.3) @ rot_x(0.2)
    problem = carton(0.15, R=R)
    half = 0.5 * np.array(problem.box.size)
    lowest = 0.15 + min(float((R @ (half * (2 * np.array(i) - 1)))[2]) for i in np.ndindex(2, 2, 2))
    assert lowest < -TABLE_TOLERANCE_M
    screen = table_screen(robot, problem)
    assert f"passes {-lowest:.3f} m through the table" in screen["left"]["+x"]


def test_a_box_standing_on_the_table_skips_its_bottom_face(planner):
    plan = planner.plan(carton(0.15))  # bottom face exactly on the table
    assert plan.success
    z_pairs = [c for c in plan.candidates if set(c.faces.values()) == {"+z", "-z"}]
    assert len(z_pairs) == 2
    for c in z_pairs:
        assert c.outcome is CandidateOutcome.SKIPPED
        assert c.reason == "face -z rests on the table (z = 0.000 m): no palm fits between them"
    forced = planner.plan(carton(0.15, faces=("+z", "-z")))  # not even tried by IPOPT
    assert not forced.success and forced.status is PlanStatus.NO_CANDIDATE and forced.solver is None
    assert "face -z rests on the table" in forced.reason


def test_within_the_tolerance_the_box_stands_on_the_table():
    robot = load_robot("baxter")
    for dz in (-0.5 * TABLE_TOLERANCE_M, 0.5 * TABLE_TOLERANCE_M):
        screen = table_screen(robot, carton(0.15 + dz))
        assert screen["left"] == {"-z": "face -z rests on the table (z = 0.000 m): no palm fits between them"}
    # 2 mm above the table: not resting on it, but the 2 cm thick palm cannot get under it either.
    assert table_screen(robot, carton(0.15 + 2 * TABLE_TOLERANCE_M))["left"] == {
        "-z": "face -z: the left palm would dip 0.018 m into the table wherever it touches the face"}
    assert table_screen(robot, carton(0.15 + 0.05)) == {"left": {}, "right": {}}  # room for the palm
    assert "through the table" in table_screen(robot, carton(0.15 - 2 * TABLE_TOLERANCE_M))["left"]["+y"]
    assert table_screen(robot, carton(0.0, table=Obstacles())) == {}  # no table, no screen


def test_faces_whose_palm_would_dip_into_the_table():
    """A 5 cm tall box with no inset: the highest palm centre on a side face is 5 cm up, the
    palm disk (radius 6 cm) would reach 1 cm into the table wherever it touches the face."""
    robot = load_robot("baxter")
    problem = carton(0.025, size=(0.30, 0.40, 0.05), face_inset_m=0.0)
    screen = table_screen(robot, problem)
    for arm in robot.arms:
        assert set(screen[arm]) == {"+x", "-x", "+y", "-y", "-z"}
        assert screen[arm]["+y"] == (f"face +y: the {arm} palm would dip 0.010 m into the table wherever it "
                                     "touches the face")
    assert blocked_by_table(screen, {"left": "+z", "right": "-z"}).startswith("face -z rests on the table")
    assert blocked_by_table(screen, {"left": "+z"}) == ""
    taller = table_screen(robot, dataclasses.replace(problem, box=Box((0.30, 0.40, 0.13), make_transform(
        None, (0.72, 0.0, 0.065)))))
    assert set(taller["left"]) == {"-z"}  # the palm fits above the table on the sides


def test_the_cli_refuses_the_box_through_the_table(capsys):
    status = main(["plan", "--box-size", "0.3", "0.4", "0.3", "--box-xyz", "0.72", "0", "0.05", "--table-height", "0"])
    out = capsys.readouterr().out
    assert status == 1
    assert "NO VERIFIED GRASP: no face pair can be grasped: the box passes 0.100 m through the table" in out
