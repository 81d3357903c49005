"""The physics check (planner/sim, MuJoCo): the statics' squeeze against the simulation.

Short horizons in the default run (0.2 s ramps, 0.2 s hold: about 1 000 steps of 0.5 ms per
simulation); the full disturbance set on every built-in plan, at two time steps, is a
campaign (``python -m pytest -m campaign tests/test_sim.py``). "Held": slip <= 2 mm and
<= 0.02 rad (SimulationOptions' tolerances); a slip is hundreds of mm.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from planner import GraspPlanner, load_problem
from planner.cli import main
from planner.problem import available_problems
from planner.transforms import make_transform

sim = pytest.importorskip("mujoco") and pytest.importorskip("planner.sim")

SHORT = sim.SimulationOptions(ramp_s=0.2, hold_s=0.2)
SUCCEEDING = [n for n in available_problems() if load_problem(n).expect.get("success")]


@pytest.fixture(scope="module")
def plans():
    planners, out = {}, {}
    for name in SUCCEEDING:
        problem = load_problem(name)
        planner = planners.setdefault(problem.robot, GraspPlanner(problem.robot))
        out[name] = planner.plan(problem)
    return out


def axis_distance(plan) -> float:
    """Distance [m] of the centre of mass from the grasp axis (the line through the palm centres)."""
    c1, c2 = (plan.palm_poses[arm][:3, 3] for arm in plan.arm_joints)
    e = (c2 - c1) / np.linalg.norm(c2 - c1)
    d = plan.problem.com_world - c1
    return float(np.linalg.norm(d - (d @ e) * e))


@pytest.mark.parametrize("name", SUCCEEDING)
def test_every_builtin_plan_holds_its_mass_at_the_computed_squeeze(plans, name):
    plan = plans[name]
    assert plan.success and plan.problem.mass_kg > 0
    result = sim.simulate_plan(plan, disturbance_fraction=0.0, options=SHORT)
    assert result.held, result.summary()
    assert result.squeeze_n == pytest.approx(sim.plan_squeeze(plan), rel=1e-12)
    assert result.min_contacts >= 2 * 10  # the rings touch the box all along


def test_half_the_squeeze_slips_where_the_centre_of_mass_is_off_the_axis(plans):
    """Every built-in plan whose grasp axis passes more than 5 cm from the centre of mass (e.g.
    baxter_edge_of_reach: its palms sit at the near edge of their faces) slips at half its squeeze."""
    off_axis = [name for name in SUCCEEDING if axis_distance(plans[name]) > 0.05]
    assert len(off_axis) >= 2, {name: axis_distance(plans[name]) for name in SUCCEEDING}
    for name in off_axis:
        slipped = sim.simulate_plan(plans[name], disturbance_fraction=0.0, squeeze_scale=0.5, options=SHORT)
        assert not slipped.held, name
        assert slipped.final_slip_m > 0.02 or slipped.final_rotation_rad > 0.2, name  # it falls, it does not creep


def test_the_disturbance_set_is_held_and_stable_under_halving_the_time_step(plans):
    plan = plans["baxter_carton"]
    options = sim.SimulationOptions(ramp_s=0.1, hold_s=0.1, disturbance_s=0.05)
    results = [sim.simulate_plan(plan, disturbance_fraction=0.2, options=options),
               sim.simulate_plan(plan, disturbance_fraction=0.2,
                                 options=sim.SimulationOptions(timestep_s=2.5e-4, ramp_s=0.1, hold_s=0.1,
                                                               disturbance_s=0.05))]
    for r in results:
        assert r.held, r.summary()
        assert len(r.phases) == 13
    assert abs(results[0].final_slip_m - results[1].final_slip_m) < 0.5e-3


def parallel_palms(offset_m: float, separation_m: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Facing palms along world y; the second shifted by ``offset_m`` along x (the FCGC boundary at mu D - 2a)."""
    T1 = make_transform(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), (0.0, 0.5 * separation_m, 0.0))
    T2 = make_transform(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), (offset_m, -0.5 * separation_m, 0.0))
    return T1, T2


@pytest.mark.parametrize("timestep_s", [5e-4, 2.5e-4])
def test_the_worst_case_object_slips_exactly_past_the_fcgc_boundary(timestep_s):
    """mu 0.5, a 6 cm, 30 cm apart: the boundary is at an offset of mu D - 2a = 3 cm (margin 0)."""
    mu, a = 0.5, 0.06
    options = sim.SimulationOptions(timestep_s=timestep_s, ramp_s=0.2, hold_s=0.2)
    verdicts = {}
    for offset in (0.025, 0.035):
        T1, T2 = parallel_palms(offset)
        p1, p2, margin = sim.critical_pair(T1, T2, a, mu)
        assert margin == pytest.approx((mu * 0.3 - 2 * a - offset) / np.sqrt(1 + mu * mu), abs=1e-9)
        np.testing.assert_allclose(p1, [-a, 0.15, 0.0], atol=1e-9)  # the opposite rim points
        np.testing.assert_allclose(p2, [offset + a, -0.15, 0.0], atol=1e-9)
        verdicts[offset] = sim.simulate(sim.worst_case_spec(T1, T2, a, mu), 10.0, np.zeros(6), (), options)
    assert verdicts[0.025].held, verdicts[0.025].summary()
    assert not verdicts[0.035].held and verdicts[0.035].final_rotation_rad > 0.5


def test_simulate_command_exit_status_and_json(capsys, tmp_path):
    assert main(["simulate", "dual_ur5_box", "--disturbances", "0", "--hold", "0.1"]) == 0
    assert "HELD" in capsys.readouterr().out
    assert main(["simulate", "baxter_edge_of_reach", "--disturbances", "0", "--hold", "0.1",
                 "--squeeze-scale", "0.5", "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["held"] is False and data["phases"][0]["name"] == "load"
    assert main(["plan", "dual_ur5_box", "--json"]) == 0
    saved = tmp_path / "plan.json"
    saved.write_text(capsys.readouterr().out)
    assert main(["simulate", str(saved), "--disturbances", "0", "--hold", "0.1", "--mass", "1.0"]) == 0
    assert main(["simulate", "dual_ur5_box", "--mass", "-1"]) == 2
    assert "mass" in capsys.readouterr().err


def test_without_mujoco_simulate_names_the_extra_in_one_line():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from planner.cli import main\n"
            "sys.exit(main(['simulate', 'baxter_carton']))\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'palmgrasp[sim]'" in lines[0], run.stderr


@pytest.mark.campaign
@pytest.mark.parametrize("timestep_s", [5e-4, 2.5e-4])
@pytest.mark.parametrize("name", SUCCEEDING)
def test_campaign_every_builtin_plan_holds_under_the_disturbance_set(plans, name, timestep_s):
    result = sim.simulate_plan(plans[name], disturbance_fraction=0.2,
                               options=sim.SimulationOptions(timestep_s=timestep_s))
    assert result.held, result.summary()
    half = sim.simulate_plan(plans[name], disturbance_fraction=0.0, squeeze_scale=0.5,
                             options=sim.SimulationOptions(timestep_s=timestep_s))
    assert not half.held


def test_simulating_a_plan_without_palm_poses_or_without_a_mass_is_an_input_error(plans):
    import dataclasses

    from planner import InputError

    narrow = load_problem("baxter_too_narrow")
    refused = GraspPlanner(narrow.robot).plan(narrow)
    with pytest.raises(InputError, match="no palm poses"):
        sim.simulate_plan(refused)
    plan = plans["dual_ur5_box"]
    massless = dataclasses.replace(plan, problem=dataclasses.replace(plan.problem, mass_kg=None))
    with pytest.raises(InputError) as info:
        sim.simulate_plan(massless)
    assert info.value.field == "mass_kg"


# --- the lift of a pick (simulate_pick) ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def carton_pick():
    problem = load_problem("baxter_carton")
    pick = GraspPlanner(problem.robot).plan_pick(problem)
    assert pick.success, pick.reason
    return pick


def peak_lift_acceleration(pick) -> float:
    """The palms' largest upward acceleration during the lift [m/s^2], by finite differences of the motion."""
    motion = sim.lift_motion(pick)
    z, t = motion.poses[:, 0, 2, 3], motion.times_s
    return float(np.max(np.gradient(np.gradient(z, t), t)))


def test_the_carton_pick_holds_its_mass_through_the_lift_and_rises_with_the_palms(carton_pick):
    result = sim.simulate_pick(carton_pick, disturbance_fraction=0.0, options=SHORT)
    assert [p.name for p in result.phases] == ["load", "lift"]
    lift = result.phases[-1]
    assert result.held and lift.held, result.summary()
    assert lift.slip_m < 1e-3 and lift.rotation_rad < 0.005, result.summary()  # drift bound: 1 mm, 0.3 deg
    lift_m = carton_pick.parameters.lift_m
    assert lift.palm_rise_m == pytest.approx(lift_m, abs=1e-6)  # the lift's own palm poses (tracked to 1e-9)
    assert lift.object_rise_m == pytest.approx(lift_m, abs=3e-3), result.summary()
    assert result.min_contacts >= 2 * 10
    assert result.squeeze_n == pytest.approx(sim.grasp_squeeze(carton_pick.problem, carton_pick.contact_poses))
    assert "lift" in result.summary() and result.to_dict()["phases"][-1]["object_rise_m"] > 0.09


def test_a_mass_beyond_the_squeezes_friction_slips_and_the_lifts_acceleration_matters(carton_pick):
    """Coulomb, independently of the statics: two palms squeezed with S carry at most 2 mu S along their
    faces. Three times that slips (in the load phase or the lift); 95 % of it holds still, and slides while
    the lift accelerates it upwards by more than 5 % of g (m (g + a) > 2 mu S): briefly, a millimetre or so,
    where the built-in mass drifts a third of that."""
    squeeze = sim.grasp_squeeze(carton_pick.problem, carton_pick.contact_poses)
    capacity_kg = 2.0 * carton_pick.problem.mu * squeeze / 9.81
    heavy = sim.simulate_pick(carton_pick, mass_kg=3.0 * capacity_kg, squeeze_n=squeeze, disturbance_fraction=0.0,
                              options=SHORT)
    assert not heavy.held and not heavy.phases[-1].held and heavy.final_slip_m > 0.02, heavy.summary()
    assert peak_lift_acceleration(carton_pick) > 0.05 * 9.81 * 1.2  # the premise, with room
    near = sim.simulate_pick(carton_pick, mass_kg=0.95 * capacity_kg, squeeze_n=squeeze, disturbance_fraction=0.0,
                             options=SHORT)
    load, lift = near.phases
    assert load.held and load.slip_m < 1e-4, near.summary()
    assert lift.slip_m > 1e-3 and lift.slip_m > 100 * load.slip_m, near.summary()
    assert lift.object_rise_m < lift.palm_rise_m - 5e-4, near.summary()  # it stays behind the palms


def test_simulate_command_on_a_saved_pick_prints_the_lift(carton_pick, capsys, tmp_path):
    saved = tmp_path / "pick.json"
    carton_pick.save(saved)
    assert main(["simulate", str(saved), "--disturbances", "0", "--hold", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "saved pick" in out and "HELD" in out
    assert any(line.split()[:2] == ["held", "lift"] for line in out.splitlines()), out
    assert main(["simulate", str(saved), "--disturbances", "0", "--hold", "0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["pick_success"] is True and data["phases"][-1]["name"] == "lift"
    assert data["phases"][-1]["object_rise_m"] == pytest.approx(0.10, abs=3e-3)


def test_simulating_a_failed_pick_is_a_one_line_error(carton_pick, capsys, tmp_path):
    assert main(["simulate", "baxter_too_narrow", "--pick"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "the pick failed" in lines[0] and "too narrow" in lines[0], lines
    failed = carton_pick.to_dict() | {"success": False, "reason": "lift: a stand-in reason"}
    saved = tmp_path / "failed.json"
    saved.write_text(json.dumps(failed))
    assert main(["simulate", str(saved)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "the pick failed" in lines[0] and "a stand-in reason" in lines[0], lines


def test_palm_motion_and_simulate_pick_input_errors(carton_pick, tmp_path):
    import dataclasses

    from planner import InputError
    from planner.pick import load_pick
    from planner.robot_model import load_robot

    still = np.repeat(np.eye(4)[None, None], 2, axis=1)
    with pytest.raises(InputError, match="times_s"):
        sim.PalmMotion([0.5, 1.0], np.repeat(still, 2, axis=0))
    with pytest.raises(InputError, match="poses"):
        sim.PalmMotion([0.0, 1.0], still)
    up = np.repeat(still, 2, axis=0)
    up[1, :, 2, 3] = 0.1
    qpos, qvel = sim.PalmMotion([0.0, 2.0], up).state(0.5)
    np.testing.assert_allclose(qpos[:, :3], [[0, 0, 0.025]] * 2, atol=1e-12)
    np.testing.assert_allclose(qvel, [[0, 0, 0.05, 0, 0, 0]] * 2, atol=1e-12)
    spec = sim.grasp_scene(carton_pick.problem, carton_pick.contact_poses)
    with pytest.raises(InputError, match="motion"):
        sim.simulate(spec, 10.0, np.zeros(6), motion=sim.PalmMotion([0.0, 2.0], up))
    with pytest.raises(InputError, match="the pick failed"):
        sim.simulate_pick(dataclasses.replace(carton_pick, success=False))
    carton_pick.save(tmp_path / "pick.json")
    saved = load_pick(tmp_path / "pick.json")
    np.testing.assert_allclose(saved.contact_poses["left"], carton_pick.contact_poses["left"], atol=1e-12)
    with pytest.raises(InputError, match="no lift"):
        sim.lift_motion(dataclasses.replace(saved, stages=saved.stages[:2]))
    with pytest.raises(InputError, match="contact_poses"):
        sim.lift_motion(dataclasses.replace(saved, contact_poses={}))
    with pytest.raises(InputError, match="joints"):
        sim.lift_motion(saved, load_robot("dual_ur5"))
