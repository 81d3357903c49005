"""The load analysis (planner/load): contact model, statics SOCPs, joint torques, payload, the planner's filter.

Joint torques are checked against an independent computation, pinocchio's ``rnea`` on the
same posture with the contact wrenches as external forces on the palms' joints (1e-9);
the statics against closed-form cases (solver tolerance 1e-6 relative); equilibrium and
friction-cone residuals to 1e-6 N; the contact maps against their definitions (1e-9); optima of
two programs with the same optimum to 1e-4 N in their wrenches and 1e-6 relative in the squeeze
(clarabel's gap tolerance 1e-8 and the 1e-6 tie weight of the objective).
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading

import numpy as np
import pinocchio as pin
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import Box, GraspPlanner, GraspProblem, InputError, load_problem
from planner.load import ContactModel, LoadStatus, analyze_load, arm_statics, hold, load_wrench, max_payload
from planner.load.contact import palm_contacts
from planner.load.selection import LOAD_CHECK, com_seed_offsets
from planner.load.solver_process import SOLVER_PROCESS, posture_bytes, quiet_settings, turned_wrenches
from planner.load.statics import start_hold
from planner.transforms import make_transform, rpy_to_matrix

G = 9.81


@pytest.fixture(scope="module")
def planners():
    return {}


def plan_of(planners, name, **changes):
    problem = load_problem(name)
    if changes:
        problem = dataclasses.replace(problem, **changes)
    planner = planners.setdefault(problem.robot, GraspPlanner(problem.robot))
    return planner.robot, planner.plan(problem)


def aligned_palms(separation_m: float = 0.4) -> dict[str, np.ndarray]:
    """Two palms facing each other along world y, centred on the origin (palm z towards the object)."""
    left = make_transform(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), (0.0, 0.5 * separation_m, 0.0))
    right = make_transform(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), (0.0, -0.5 * separation_m, 0.0))
    assert np.allclose(left[:3, 2], [0, -1, 0]) and np.allclose(right[:3, 2], [0, 1, 0])
    return {"left": left, "right": right}


@pytest.mark.parametrize("name", ["baxter_carton", "dual_panda_box", "dual_ur5_box"])
def test_joint_torques_equal_rnea_with_the_contact_forces_as_external_forces(planners, name):
    robot, plan = plan_of(planners, name, mass_kg=3.0, com_box_m=(0.05, -0.03, 0.04), safety_factor=1.2,
                          disturbance_wrench=(1.0, -2.0, 0.5, 0.1, -0.2, 0.3))
    assert plan.success, plan.reason
    load = plan.load
    assert load is not None and load.status is LoadStatus.HOLDS
    model = robot.model
    data = model.createData()
    q = robot.configuration(robot.joint_vector(plan.q))
    pin.framesForwardKinematics(model, data, q)
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for arm, palm in robot.palms.items():
        w = load.wrenches[arm]  # the palm's wrench on the object, about the palm centre, world axes
        R = data.oMf[palm.frame_id].rotation
        on_palm = pin.Force(-(R.T @ w[:3]), -(R.T @ w[3:]))  # the object's reaction, palm frame
        fext[palm.joint_id] += model.frames[palm.frame_id].placement.act(on_palm)
    zero = np.zeros(model.nv)
    tau = pin.rnea(model, data, q, zero, zero, fext)
    ours = np.array([load.joint_torques[n] for n in robot.joint_names])
    np.testing.assert_allclose(ours, tau, atol=1e-9, rtol=0)


def test_the_forces_balance_the_load_inside_their_cones(planners):
    robot, plan = plan_of(planners, "baxter_rotated", mass_kg=2.5, com_box_m=(0.05, 0.02, -0.03))
    problem, load = plan.problem, plan.load
    model = ContactModel()
    palms = {arm: palm_contacts(plan.palm_poses[arm], problem.palm_radius, problem.mu, model) for arm in robot.arms}
    forces = hold(palms, problem.com_world, load.load, arm_statics(robot, robot.joint_vector(plan.q)),
                  mass_kg=2.5)
    total = load.load.copy()
    for arm, p in palms.items():
        f = forces.point_forces[arm]
        fn = f @ p.normal
        assert np.all(fn >= -1e-6)
        tangential = np.linalg.norm(f - np.outer(fn, p.normal), axis=1)
        assert np.all(tangential <= problem.mu / model.friction_margin * fn + 1e-6)
        arms = p.points - problem.com_world
        total += np.r_[f.sum(axis=0), np.cross(arms, f).sum(axis=0)]
        # the analysis's forces are this program's optimum (the torque-limited least squeeze), rebuilt here
        np.testing.assert_allclose(forces.wrenches[arm], load.wrenches[arm], rtol=0.0, atol=1e-4)
        assert forces.squeeze_n[arm] == pytest.approx(load.squeeze_n[arm], rel=1e-6)
    np.testing.assert_allclose(total, 0.0, atol=1e-6)


@settings(derandomize=True, database=None, max_examples=40, deadline=None)
@given(rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3), xyz=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
       radius=st.floats(0.01, 0.2), mu=st.floats(0.1, 1.5), affine=st.booleans(), rim=st.integers(3, 24),
       x=st.lists(st.floats(-10.0, 10.0), min_size=2 * 24 + 24, max_size=2 * 24 + 24))
def test_a_palms_contact_maps_follow_from_its_rim_points(rpy, xyz, radius, mu, affine, rim, x):
    """:func:`palm_contacts` (its maps built once in the palm frame and turned into the world) against the
    definitions, on random poses, radii, frictions and variables: the rim points on the palm's circle, each
    point's force with its normal part ``normal_rows x`` along the palm normal and its tangential part the cone
    rows', and the wrench the sum of the forces and of their moments ``(p_k - c) x f_k`` about the centre."""
    model = ContactModel(rim_points=rim, affine_pressure=affine)
    T = make_transform(rpy_to_matrix(*rpy), xyz)
    p = palm_contacts(T, radius, mu, model)
    x = np.array(x[:p.n])
    R, c = T[:3, :3], T[:3, 3]
    assert np.allclose(np.linalg.norm(p.points - c, axis=1), radius, atol=1e-12)
    assert np.allclose((p.points - c) @ R[:, 2], 0.0, atol=1e-12) and np.allclose(p.normal, R[:, 2])
    f = np.einsum("kin,n->ki", p.force_rows, x)
    np.testing.assert_allclose(f @ R[:, 2], p.normal_rows @ x, atol=1e-9)
    cones = np.einsum("kin,n->ki", p.cone_rows, x)  # (mu' f_n, f.t1, f.t2)
    np.testing.assert_allclose(cones[:, 0], mu / model.friction_margin * (p.normal_rows @ x), atol=1e-9)
    np.testing.assert_allclose(cones[:, 1:], f @ R[:, :2], atol=1e-9)
    np.testing.assert_allclose(p.wrench_rows @ x, np.r_[f.sum(axis=0), np.cross(p.points - c, f).sum(axis=0)],
                               atol=1e-9)


def test_squeeze_of_aligned_palms_with_the_mass_on_the_axis_is_mg_over_2_mu():
    mu, a, m = 0.5, 0.06, 2.0
    for margin in (1.0, 1.1):  # the model counts on mu / friction_margin
        model = ContactModel(friction_margin=margin)
        palms = {arm: palm_contacts(T, a, mu, model) for arm, T in aligned_palms().items()}
        forces = hold(palms, np.zeros(3), load_wrench(m, np.array([0, 0, -G]), None, 1.0))
        for n in forces.squeeze_n.values():
            assert n == pytest.approx(margin * m * G / (2 * mu), rel=1e-6)


@pytest.mark.parametrize("affine", [True, False])
def test_a_torque_about_the_grasp_axis_needs_tau_over_2_mu_a(affine):
    """The rim points carry the torsional friction mu N a in full (any number of them)."""
    mu, a, tau = 0.8, 0.05, 1.5
    palms = {arm: palm_contacts(T, a, mu, ContactModel(rim_points=7, affine_pressure=affine, friction_margin=1.0))
             for arm, T in aligned_palms().items()}
    forces = hold(palms, np.zeros(3), np.r_[0.0, 0.0, 0.0, 0.0, tau, 0.0])
    for n in forces.squeeze_n.values():
        assert n == pytest.approx(tau / (2 * mu * a), rel=1e-6)


def test_affine_pressure_is_more_conservative_than_free_pressure(planners):
    robot, plan = plan_of(planners, "baxter_edge_of_reach")  # its grasp axis passes far from the centre of mass
    theta = robot.joint_vector(plan.q)
    affine = analyze_load(robot, plan.problem, theta, mass_kg=1.0)
    free = analyze_load(robot, plan.problem, theta, mass_kg=1.0, model=ContactModel(affine_pressure=False))
    assert free.free_squeeze_n["left"] < affine.free_squeeze_n["left"]
    assert free.payload_kg >= affine.payload_kg - 1e-6


def test_payload_puts_its_limiting_joint_at_the_limit(planners):
    robot, plan = plan_of(planners, "baxter_carton")
    theta = robot.joint_vector(plan.q)
    load = plan.load
    assert 1.0 < load.payload_kg < 10.0
    at = analyze_load(robot, plan.problem, theta, mass_kg=load.payload_kg * (1 - 1e-4))
    over = analyze_load(robot, plan.problem, theta, mass_kg=load.payload_kg * (1 + 1e-3))
    assert at.status is LoadStatus.HOLDS and over.status is LoadStatus.EXCEEDS_LIMITS
    assert at.max_effort_use == pytest.approx(1.0, abs=1e-5)
    assert over.payload_kg == pytest.approx(load.payload_kg, rel=1e-6)  # the payload does not depend on the mass
    assert load.payload_limiting_joint in robot.joint_names


def test_payload_is_zero_when_even_no_load_breaks_a_limit(planners):
    robot, plan = plan_of(planners, "baxter_carton")
    problem = dataclasses.replace(plan.problem, disturbance_wrench=(0.0, 0.0, -2000.0, 0.0, 0.0, 0.0))
    load = analyze_load(robot, problem, robot.joint_vector(plan.q))
    assert load.payload_kg == 0.0 and load.status is LoadStatus.EXCEEDS_LIMITS
    statics = arm_statics(robot, robot.joint_vector(plan.q))
    palms = {arm: palm_contacts(plan.palm_poses[arm], 0.06, 0.5, ContactModel()) for arm in robot.arms}
    assert not max_payload(palms, problem.com_world, statics, np.array([0, 0, -G]),
                           np.array(problem.disturbance_wrench), 1.0).feasible


def test_a_mass_beyond_the_limits_fails_the_plan_naming_the_joint(planners):
    _, plan = plan_of(planners, "baxter_heavy_carton")
    assert not plan.success
    assert "effort limit" in plan.reason
    assert f"{plan.load.limiting_joint}'s effort limit" in plan.reason
    assert f"limited by {plan.load.payload_limiting_joint}" in plan.reason
    check = plan.verification.check(LOAD_CHECK)
    assert not check.passed and check.value > 1.0 and check.tolerance == 1.0
    assert plan.load.status is LoadStatus.EXCEEDS_LIMITS and plan.load.limiting_joint in check.detail
    assert plan.problem.expect["reason_contains"] in plan.reason


def test_tied_joints_name_the_first_in_the_joint_vector(planners):
    """baxter_heavy_carton's posture loads its mirrored shoulder joints alike: without the limits both s0 joints
    need 118 % (to 3e-11), and at the payload four joints sit at their limits. The analysis names the first of the
    tied joints in the joint vector, whichever the solver's rounding puts ahead."""
    robot, plan = plan_of(planners, "baxter_heavy_carton")
    theta = robot.joint_vector(plan.q)
    load = plan.load
    statics = arm_statics(robot, theta)
    palms = {arm: palm_contacts(plan.palm_poses[arm], plan.problem.contact_radius_m, plan.problem.mu, ContactModel())
             for arm in robot.arms}
    gravity = np.asarray(robot.model.gravity.linear)
    best = max_payload(palms, plan.problem.com_world, statics, gravity, None, plan.problem.safety_factor)
    for use, named in ((statics.use(statics.torques(load.wrenches)), load.limiting_joint),
                       (statics.use(statics.torques(best.wrenches)), load.payload_limiting_joint)):
        tied = [n for n, u in zip(robot.joint_names, use, strict=True) if u >= use.max() * (1 - 1e-6)]
        assert len(tied) >= 2 and named == tied[0]
    assert load.max_effort_use == pytest.approx(1.184, abs=1e-3)


def test_with_a_mass_the_plan_puts_the_grasp_axis_through_the_centre_of_mass(planners):
    """A centre of mass 6 cm off the face centre: the centre-of-mass seed's posture needs only m g / (2 mu)."""
    robot, plan = plan_of(planners, "baxter_carton", com_box_m=(0.06, 0.0, 0.0))
    assert plan.success and plan.solver.seed == "com"
    assert plan.load.free_squeeze_n["left"] == pytest.approx(1.1 * 2.0 * G / (2 * 0.5), rel=1e-4)  # friction margin
    faces = tuple(plan.problem.box.face(plan.faces[arm]) for arm in robot.arms)
    for face, offset in zip(faces, com_seed_offsets(plan.problem, faces), strict=True):
        T = face.T_world_face
        d = T[:3, 3] + T[:3, :2] @ offset - plan.problem.com_world
        assert np.linalg.norm(d - (d @ T[:3, 2]) * T[:3, 2]) < 1e-12  # aimed at the centre of mass's projection
    _, without = plan_of(planners, "baxter_carton", mass_kg=None, com_box_m=(0.06, 0.0, 0.0))
    assert without.load is None
    assert LOAD_CHECK not in [c.name for c in without.verification.checks]


def _numpy_com_seed_offsets(problem, faces):
    """The arrays version :func:`com_seed_offsets` replaced (the reference of its bits)."""
    com, inset, out = problem.com_world, problem.inset_m, []
    for face in faces:
        R, o = face.T_world_face[:3, :3], face.T_world_face[:3, 3]
        x, y = (R.T @ (com - o))[:2].tolist()
        hx, hy = (max(h - inset, 0.0) for h in face.half_extents)
        out.append((min(max(x, -hx), hx), min(max(y, -hy), hy)))
    return tuple(out)


@settings(max_examples=300, deadline=None)
@given(rpy=st.tuples(*[st.floats(-math.pi, math.pi)] * 3), xyz=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
       size=st.tuples(*[st.floats(0.05, 1.0)] * 3), com=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
       pair=st.sampled_from([("+x", "-x"), ("-y", "+y"), ("+z", "-z")]))
def test_com_seed_offsets_are_numpys_bit_for_bit(rpy, xyz, size, com, pair):
    """The centre of mass's projections onto a face pair, computed in floats, are the numpy products' bits (the
    centre of mass anywhere in or beyond the box: clipped to the inset faces or not)."""
    box = Box(size, make_transform(rpy_to_matrix(*rpy), xyz))
    problem = GraspProblem(box, 0.5, mass_kg=1.0, com_box_m=tuple(0.5 * s * c for s, c in zip(size, com, strict=True)),
                           palm_radius=0.02)
    faces = tuple(box.face(name) for name in pair)
    got, want = com_seed_offsets(problem, faces), _numpy_com_seed_offsets(problem, faces)
    assert np.array([got]).tobytes() == np.array([want]).tobytes()


def test_load_in_summary_and_json(planners):
    _, plan = plan_of(planners, "baxter_carton")
    text = plan.summary()
    assert "squeeze" in text and "payload" in text and "joint effort" in text
    data = json.loads(json.dumps(plan.to_dict(), allow_nan=False))
    assert data["load"]["status"] == "holds" and data["load"]["mass_kg"] == 2.0
    assert set(data["load"]["squeeze_n"]) == {"left", "right"}
    assert data["load"]["limiting_joint"] in data["joint_targets"]


@pytest.mark.parametrize(("kwargs", "key"), [({"rim_points": 2}, "rim_points"),
                                             ({"friction_margin": 0.9}, "friction_margin")])
def test_contact_model_validates_its_inputs(kwargs, key):
    with pytest.raises(InputError) as info:
        ContactModel(**kwargs)
    assert info.value.field == key


def test_the_viewer_label_shows_the_load_of_a_plan(planners, rec):
    from planner import viz
    from planner.viz.label import fit

    vis, window = rec
    _, plan = plan_of(planners, "baxter_carton")
    scene = viz.show_plan(plan, vis, meshes="none")
    assert scene.drawing.is_grasp
    detail = window.objects()["/meshcat/palmgrasp/label/detail"]["textures"][0]["text"]
    assert detail == fit(plan.load.label()) and detail.startswith("2 kg: squeeze")


def test_clarabel_and_highs_agree_on_the_least_squeeze():
    """The benchmark's evidence for the solver: the LP with 16-facet pyramids needs at most 1/cos(pi/16) more."""
    from planner.benchmarks.load import solver_comparison

    s = solver_comparison(repeats=1)
    assert s["clarabel_squeeze_n"] <= s["highs_squeeze_n"] <= s["clarabel_squeeze_n"] / np.cos(np.pi / 16) + 1e-6
    assert 0.0 < s["analyze_load_ms"] <= s["with_bounds_ms"] < np.inf  # (timed, never compared with a bound here)


def test_plan_command_takes_a_mass_and_a_centre_of_mass(capsys):
    from planner.cli import main

    assert main(["plan", "dual_ur5_box", "--mass", "5", "--com", "0,0,0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["problem"]["mass_kg"] == 5.0 and data["problem"]["com_box_m"] == [0.0, 0.0, 0.1]
    assert data["load"]["mass_kg"] == 5.0 and data["load"]["status"] == "holds"
    assert main(["plan", "dual_ur5_box", "--com", "1,2"]) == 2
    assert "com_box_m" in capsys.readouterr().err


def test_a_solver_that_stops_without_a_verdict_is_a_solver_error(monkeypatch):
    from planner import SolverError
    from planner.load import statics

    palms = {arm: palm_contacts(T, 0.06, 0.5, ContactModel()) for arm, T in aligned_palms().items()}
    monkeypatch.setattr(statics._Program, "_inline", lambda self, values, b: ("MaxIterations", np.zeros(self.size)))
    with pytest.raises(SolverError, match="MaxIterations"):
        hold(palms, np.zeros(3), load_wrench(1.0, np.array([0, 0, -G]), None, 1.0))


def test_a_clarabel_error_is_the_librarys_in_the_caller_and_from_the_worker(monkeypatch):
    """clarabel raising (a malformed program) reaches the caller as a :class:`~planner.SolverError`, whether it
    raises while building the solver or in a solve run by the load worker."""
    from planner import SolverError
    from planner.load import statics as module
    from planner.load.selection import LOAD_WORKER

    palms = {arm: palm_contacts(T, 0.0613, 0.47, ContactModel()) for arm, T in aligned_palms().items()}  # (new)
    load = -load_wrench(1.0, np.array([0, 0, -G]), None, 1.0)

    def broken(*args, **kwargs):
        raise ValueError("broken")

    program = module._program(palms, False, None)
    values, b = program.posed(palms, np.zeros(3), None, load)
    with monkeypatch.context() as patch:
        patch.setattr(module.clarabel, "DefaultSolver", broken)
        with pytest.raises(SolverError, match="clarabel failed on the load statics: broken"):
            program.solve(values, b)

    class Solver:  # a kept solver whose solve raises
        def update(self, **data):
            pass

        def solve(self):
            raise ValueError("broken in the worker")

    program._solvers.append(Solver())
    monkeypatch.setattr(SOLVER_PROCESS, "enabled", False)  # (the thread worker's path: the process has its own test)
    result = program.start(values, b, LOAD_WORKER)
    with pytest.raises(SolverError, match="broken in the worker"):
        result()  # (the worker gives the fake back to this program's pool: the palms' radius is this test's alone)


def test_a_kept_solver_solves_each_program_as_a_new_one_does_whatever_it_solved_before(planners):
    """Each program keeps the clarabel solvers it built and gives a free one each new posture's data
    (``solver.update``): the result must be a new solver's, bit for bit, whatever that solver solved before, or a
    plan would depend on what was planned before it. Postures of three robots, random loads, the least squeeze with
    and without the torque limits and the payload, interleaved; a new solver per program is the reference; a second
    thread, the load worker (:data:`planner.load.selection.LOAD_WORKER`) and the solver process
    (:data:`planner.load.solver_process.SOLVER_PROCESS`) give the same bits."""
    import clarabel

    from planner.load import statics as module

    rng = np.random.default_rng(11)
    cases = []
    for name in ("baxter_carton", "dual_panda_box", "dual_ur5_box"):
        robot, plan = plan_of(planners, name)
        for _ in range(3):
            theta = np.clip(robot.joint_vector(plan.q) + rng.normal(scale=0.02, size=robot.nv), robot.lower,
                            robot.upper)
            poses = robot.palm_poses(theta)
            palms = {arm: palm_contacts(poses[arm], plan.problem.contact_radius_m, plan.problem.mu, ContactModel())
                     for arm in robot.arms}
            statics = arm_statics(robot, theta)
            gravity = np.asarray(robot.model.gravity.linear, dtype=float)
            load = load_wrench(rng.uniform(0.5, 8.0), gravity, rng.normal(scale=2.0, size=6), 1.5)
            cases.append((palms, plan.problem.com_world, load, statics, gravity))
    calls = []
    for palms, com, load, statics, gravity in cases:
        unit, rest = load_wrench(1.0, gravity, None, 1.5), load_wrench(0.0, gravity, None, 1.5)
        payload = (True, palms, com, statics, -rest, unit)
        calls += [(False, palms, com, statics, -load, None), (False, palms, com, None, -load, None), payload]
    order = rng.permutation(len(calls))

    def updated(indices, out):
        for i in indices:
            payload, palms, com, statics, rhs, unit = calls[i]
            program = module._program(palms, payload, statics)
            values, b = program.posed(palms, com, statics, rhs, unit)
            out[i] = program.solve(values, b)

    def beside(indices, out, process):
        """Solved beside the caller: in the solver process (each must go there) or the load worker thread."""
        from planner.load.selection import LOAD_WORKER

        SOLVER_PROCESS.enabled = process
        try:
            assert not process or SOLVER_PROCESS.wait_ready()
            for i in indices:
                payload, palms, com, statics, rhs, unit = calls[i]
                program = module._program(palms, payload, statics)
                values, b = program.posed(palms, com, statics, rhs, unit)
                if process:  # (the child computes the entries itself, from the posture)
                    posture = posture_bytes(*program._posture(palms, com, statics, rhs, unit))
                    request = SOLVER_PROCESS.submit(program.key, program.definition, posture)
                    assert request is not None
                    status, x = request()
                    out[i] = status, x[:program.size]
                    extras[i] = x[program.size:]  # (solved with torque limits: the turned wrenches, the torques)
                else:
                    out[i] = program.start(values, b, LOAD_WORKER)()
        finally:
            SOLVER_PROCESS.enabled = True

    ours = {}
    updated(order, ours)
    worked, processed, extras = {}, {}, {}
    beside(order[::2], worked, False)
    beside(order[::-3], processed, True)
    theirs = {}
    worker = threading.Thread(target=updated, args=(order[::-1], theirs))
    worker.start()
    worker.join()
    statuses = set()
    for i, (payload, palms, com, statics, rhs, unit) in enumerate(calls):
        program = module._program(palms, payload, statics)
        values, b = program.posed(palms, com, statics, rhs, unit)
        data = program.matrix_data(values)
        cones = [clarabel.ZeroConeT(program.zero), clarabel.NonnegativeConeT(program.nonneg),
                 *[clarabel.SecondOrderConeT(3)] * program.cone_count]
        matrix = sp.csc_matrix((data, program.indices, program.indptr), shape=(b.size, program.size))
        new = clarabel.DefaultSolver(sp.csc_matrix((program.size, program.size)), program.q, matrix, b, cones,
                                     quiet_settings()).solve()
        statuses.add(str(new.status))
        if i in extras:  # what the process computed beside the solve: this process's own code, bit for bit
            turned = turned_wrenches([p.rotation for p in palms.values()],
                                     np.asarray(new.x)[program.w_at:program.w_at + 6 * len(palms)])
            want = ([] if statics is None or payload or str(new.status) not in ("Solved", "AlmostSolved")
                    else [*turned, statics.torques(dict(zip(palms, turned, strict=True)))])
            assert np.array_equal(extras[i], np.concatenate(want) if want else np.zeros(0))
        for status, z in (ours[i], theirs[i], *([worked[i]] if i in worked else []),
                          *([processed[i]] if i in processed else [])):
            assert status == str(new.status) and np.array_equal(z, np.asarray(new.x))
    assert "Solved" in statuses


def test_a_programs_matrix_is_its_rows_written_out_with_the_postures_zeros_kept(planners):
    """The program's sparse matrix holds the rows: the palms' wrench maps over ``x``, the equilibrium and the
    limited joints' torque rows over ``w`` (``T`` built here from the Jacobians and the palm axes), and their
    right-hand sides; its pattern is the same for two postures, one of them with the palms' axes the world's
    (``aligned_palms``: the entries exactly 0 there stay as explicit zeros)."""
    from planner.load import statics as module
    from planner.load.statics import _equilibrium_w

    robot, plan = plan_of(planners, "dual_panda_box")
    theta = robot.joint_vector(plan.q)
    statics = arm_statics(robot, theta)
    com = plan.problem.com_world
    load = load_wrench(3.0, np.array([0.0, 0.0, -G]), None, 1.5)
    patterns = []
    for poses in (robot.palm_poses(theta), aligned_palms()):
        palms = {arm: palm_contacts(poses[arm], 0.05, 0.5, ContactModel()) for arm in robot.arms}
        program = module._program(palms, False, statics)
        values, b = program.posed(palms, com, statics, -load)
        data = program.matrix_data(values)
        A = sp.csc_matrix((data, program.indices, program.indptr), shape=(b.size, program.size)).toarray()
        patterns.append((program.indices.copy(), program.indptr.copy()))
        n, w = program.n, program.w_at
        idx = statics.limited()
        T = np.hstack([statics.jacobians[arm].T[idx] @ np.block([[p.rotation, np.zeros((3, 3))],
                                                                  [np.zeros((3, 3)), p.rotation]])
                       for arm, p in palms.items()])
        rows = program.equilibrium_rows
        np.testing.assert_allclose(A[rows, w:w + 12], _equilibrium_w(palms, com), rtol=0, atol=1e-12)
        np.testing.assert_allclose(A[program.torque_rows, w:w + 12], T, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(b[rows], -load)
        np.testing.assert_array_equal(b[program.torque_rows], -statics.gravity[idx])
        x_rows = np.vstack([p.local_wrench_rows for p in palms.values()])
        np.testing.assert_array_equal(A[:12, :n], np.block([[x_rows[:6], np.zeros((6, palms["right"].n))],
                                                             [np.zeros((6, palms["left"].n)), x_rows[6:]]]))
    assert all(np.array_equal(a, b) for a, b in zip(patterns[0], patterns[1], strict=True))
    assert np.count_nonzero(data == 0.0) > 0  # the aligned palms' zeros, kept


@given(rpy=st.lists(st.floats(-3.2, 3.2), min_size=6, max_size=6),
       xyz=st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9), rim=st.integers(3, 20), affine=st.booleans())
@settings(max_examples=60, deadline=None)
def test_the_equilibrium_rows_are_numpys_cross_product_and_the_wrench_form_the_same_map(rpy, xyz, rim, affine):
    """The x-form of the equilibrium (the benchmark's linear program) writes the moment arm's cross product out
    (issue 12: 24 against numpy.cross's 60 us): its rows must be numpy's, entry for entry. The programs' form over
    the palms' wrenches in their own axes must be the same map (to 1e-12)."""
    from planner.load.statics import _equilibrium, _equilibrium_w

    model = ContactModel(rim_points=rim, affine_pressure=affine)
    palms = {arm: palm_contacts(make_transform(rpy_to_matrix(*rpy[3 * i:3 * i + 3]), xyz[3 * i:3 * i + 3]), 0.05,
                                0.4, model) for i, arm in enumerate(("left", "right"))}
    com = np.array(xyz[6:])
    expected = []
    for p in palms.values():
        W = p.wrench_rows.copy()
        W[3:] += np.cross(p.centre - com, W[:3].T).T
        expected.append(W)
    assert np.array_equal(_equilibrium(palms, com), np.hstack(expected))
    # the programs' form over the palms' wrenches in their own axes (w_i = W_i x_i) is the same map
    x = np.random.default_rng(rim).normal(size=sum(p.n for p in palms.values()))
    w = np.concatenate([p.local_wrench_rows @ xi for p, xi in zip(palms.values(), np.split(x, 2), strict=True)])
    np.testing.assert_allclose(_equilibrium_w(palms, com) @ w, np.hstack(expected) @ x, rtol=1e-12, atol=1e-12)


def written_out(palms, com, load, statics, objective):
    """The least squeeze (``objective="squeeze"``, with ``load``) or the largest payload (``"payload"``,
    ``load`` the unit-mass wrench) written out directly, as the statics' rows were before issue 12: every
    normal load >= 0 as a row, ``|T x + g| <= e`` as two rows per limited joint; clarabel on it. Returns
    the optimal value (the squeeze bound t, or the mass)."""
    import clarabel
    import scipy.sparse as sp

    ps = list(palms.values())
    n = sum(p.n for p in ps)
    blocks = []
    for p in ps:
        W = p.wrench_rows.copy()
        W[3:] += np.cross(p.centre - com, W[:3].T).T
        blocks.append(W)
    E = np.hstack(blocks)

    def diag(rows):
        out, at = np.zeros((sum(r.shape[0] for r in rows), n)), [0, 0]
        for r in rows:
            out[at[0]:at[0] + r.shape[0], at[1]:at[1] + r.shape[1]] = r
            at = [at[0] + r.shape[0], at[1] + r.shape[1]]
        return out

    idx = statics.limited()
    T = np.hstack([statics.jacobians[arm].T @ p.wrench_rows for arm, p in palms.items()])[idx]
    g, e = statics.gravity[idx], statics.effort[idx]
    col = lambda v: np.asarray(v, dtype=float).reshape(-1, 1)  # noqa: E731
    if objective == "squeeze":
        zero = (np.hstack([E, np.zeros((6, 1))]), -load)
        S = diag([p.normal_rows.sum(axis=0)[None, :] for p in ps])
        extra = [(np.hstack([S, -np.ones((len(ps), 1))]), np.zeros(len(ps)))]
        q = np.r_[1e-6 * S.sum(axis=0), 1.0]
    else:
        zero = (np.hstack([E, col(load)]), np.zeros(6))
        extra = [(np.hstack([np.zeros((2, n)), col([-1.0, 1.0])]), np.array([0.0, 1e4]))]
        q = np.r_[np.zeros(n), -1.0]
    k = sum(p.normal_rows.shape[0] for p in ps)
    nonneg = [(np.hstack([-diag([p.normal_rows for p in ps]), np.zeros((k, 1))]), np.zeros(k)),
              (np.hstack([T, np.zeros((len(idx), 1))]), e - g), (np.hstack([-T, np.zeros((len(idx), 1))]), e + g),
              *extra]
    cones = np.hstack([-diag([p.cone_rows.reshape(-1, p.n) for p in ps]), np.zeros((3 * k, 1))])
    A = np.vstack([zero[0], *(a for a, _ in nonneg), cones])
    b = np.concatenate([zero[1], *(v for _, v in nonneg), np.zeros(cones.shape[0])])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    kinds = [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(sum(a.shape[0] for a, _ in nonneg)),
             *[clarabel.SecondOrderConeT(3)] * (cones.shape[0] // 3)]
    solution = clarabel.DefaultSolver(sp.csc_matrix((n + 1, n + 1)), q, sp.csc_matrix(A), b, kinds, settings).solve()
    assert str(solution.status) == "Solved"
    return float(np.asarray(solution.x)[n])


@pytest.mark.parametrize("name", ["baxter_carton", "dual_panda_box", "dual_ur5_box"])
def test_the_statics_equal_the_program_written_out_with_every_row(planners, name):
    """The torque-limited least squeeze and the payload of a plan's posture: the statics' programs (issue 12:
    the limited torques as variables, no normal-load rows) reach the optimum of the program written out with
    those rows (:func:`written_out`) to 1e-6 relative."""
    robot, plan = plan_of(planners, name)
    problem, theta = plan.problem, robot.joint_vector(plan.q)
    palms = {arm: palm_contacts(plan.palm_poses[arm], problem.contact_radius_m, problem.mu, ContactModel())
             for arm in robot.arms}
    statics = arm_statics(robot, theta)
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    com, s = problem.com_world, problem.safety_factor
    for mass in (problem.mass_kg, 0.5 * plan.load.payload_kg):
        load = load_wrench(mass, gravity, None, s)
        limited = hold(palms, com, load, statics, mass_kg=mass)
        assert limited.feasible
        assert max(limited.squeeze_n.values()) == pytest.approx(written_out(palms, com, load, statics, "squeeze"),
                                                                rel=1e-6)
        assert np.max(statics.use(statics.torques(limited.wrenches))) <= 1.0 + 1e-6
    payload = max_payload(palms, com, statics, gravity, None, s)
    unit = load_wrench(1.0, gravity, None, s)
    assert payload.mass_kg == pytest.approx(written_out(palms, com, unit, statics, "payload"), rel=1e-6)


def test_least_squeeze_is_reached_by_coaxial_palms_and_bounds_every_other_hold():
    """:func:`least_squeeze` (issue 12: the floor under which no posture on a pair of faces can go): two
    aligned palms through the centre of mass need exactly it (1e-6); 60 random loads (seed 3) on random
    palm offsets and tilts within the faces' planes never need less (the least squeeze by clarabel)."""
    from planner.load import LoadAnalysis, LoadBounds
    from planner.load.selection import least_squeeze

    def analysis(load):  # what least_squeeze reads of an analysis: the load and the contact model
        return LoadAnalysis(status=None, mass_kg=1.0, safety_factor=1.0, com_world=np.zeros(3), load=load,
                            contact_radius_m=0.05, squeeze_n={}, wrenches={}, joint_torques={}, effort_limits={},
                            limiting_joint="", max_effort_use=0.0, bounds=LoadBounds({}, 0.0, ""))

    mu, model, normal = 0.5, ContactModel(), np.array([0.0, -1.0, 0.0])  # the left palm's inward normal
    poses = aligned_palms()
    palms = {arm: palm_contacts(T, 0.05, mu, model) for arm, T in poses.items()}
    load = load_wrench(2.0, np.array([0.0, 0.0, -G]), None, 1.5)
    forces = hold(palms, np.zeros(3), load)
    assert np.mean(list(forces.squeeze_n.values())) == pytest.approx(least_squeeze(analysis(load), normal, mu),
                                                                      rel=1e-6)
    rng, held = np.random.default_rng(3), 0
    for _ in range(60):
        load = np.r_[rng.normal(scale=20.0, size=3), rng.normal(scale=0.5, size=3)]
        shifted = {arm: T @ make_transform(None, (*rng.uniform(-0.05, 0.05, 2), 0.0)) for arm, T in poses.items()}
        palms = {arm: palm_contacts(T, 0.05, mu, model) for arm, T in shifted.items()}
        forces = hold(palms, rng.uniform(-0.05, 0.05, 3), load)
        if forces.feasible:
            squeeze = np.mean(list(forces.squeeze_n.values()))
            assert squeeze >= least_squeeze(analysis(load), normal, mu) * (1.0 - 1e-7)
            held += 1
    assert held >= 40


def test_a_tied_pair_is_not_solved_once_the_squeeze_is_the_least_its_faces_admit(planners):
    """dual_ur5_box (a mass on the grasp axis): the swapped assignment ties the verified margin, but the
    verified squeeze already is :func:`least_squeeze` of those faces, so it is not solved (issue 12: it cost
    two NLP solves, 40-60 ms); with a moment about the grasp axis the squeeze is above it and the pair is
    solved again."""
    from planner.candidates import CandidateOutcome
    from planner.load.selection import least_squeeze

    robot, plan = plan_of(planners, "dual_ur5_box")
    normal = plan.problem.box.face(plan.faces[robot.arms[0]]).T_world_face[:3, 2]
    assert plan.load.squeeze == pytest.approx(least_squeeze(plan.load, normal, plan.problem.mu), rel=1e-6)
    swapped = {tuple(c.faces.values()): c for c in plan.candidates}[("-y", "+y")]
    assert swapped.outcome is CandidateOutcome.NOT_NEEDED and "least any posture" in swapped.reason
    assert plan.solver.total_solves == 0  # the centre-of-mass posture, aligned, verified as it is

    _, twisted = plan_of(planners, "dual_ur5_box", disturbance_wrench=(0.0, 0.0, 0.0, 0.0, 3.0, 0.0))
    assert twisted.success and twisted.faces == plan.faces
    assert twisted.load.squeeze > 1.5 * least_squeeze(twisted.load, normal, plan.problem.mu)
    swapped = {tuple(c.faces.values()): c for c in twisted.candidates}[("-y", "+y")]
    assert swapped.outcome is CandidateOutcome.FAILED and twisted.solver.total_solves >= 1


@pytest.mark.parametrize(("name", "mass_scale"), [("baxter_carton", 1.0), ("dual_panda_box", 1.0),
                                                  ("dual_ur5_box", 1.0), ("baxter_carton", 0.05)])
def test_the_analysis_defers_what_only_a_report_reads(planners, monkeypatch, name, mass_scale):
    """The verdict, the squeeze to command and its torques come from one program (the torque-limited least
    squeeze); the free squeeze and the payload (:class:`LoadBounds`) are solved when first read, once, and equal
    the programs solved directly (1e-6 relative). The free squeeze is the limited one, with no program, where no
    torque is at its limit (a light carton: 5 % of its mass), and its own program where one is. A pickle (a plan
    sent to another process) holds the values."""
    import pickle

    import planner.load.analysis as analysis
    from planner.load import DeferredBounds, LoadBounds

    calls = []

    def counted(function):
        def run(*args, **kwargs):
            calls.append((function.__name__.removeprefix("start_"),
                          "statics" if len(args) > 3 and args[3] is not None else "free"))
            return function(*args, **kwargs)
        return run

    robot, plan = plan_of(planners, name)
    problem = dataclasses.replace(plan.problem, mass_kg=plan.problem.mass_kg * mass_scale)
    theta = robot.joint_vector(plan.q)
    monkeypatch.setattr(analysis, "hold", counted(hold))
    monkeypatch.setattr(analysis, "start_hold", counted(start_hold))
    monkeypatch.setattr(analysis, "max_payload", counted(max_payload))
    load = analyze_load(robot, problem, theta)
    assert load.status is LoadStatus.HOLDS and calls == [("hold", "statics")]
    assert isinstance(load.bounds, DeferredBounds)
    statics = arm_statics(robot, theta)
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    palms = {arm: palm_contacts(plan.palm_poses[arm], problem.contact_radius_m, problem.mu, ContactModel())
             for arm in robot.arms}
    tau = statics.torques(load.wrenches)
    at_limit = bool(np.max(statics.use(tau)) > 1.0 - 1e-6)
    assert at_limit == (mass_scale == 1.0 and name == "baxter_carton")  # the carton's 2 kg load its shoulder
    payload = load.payload_kg
    assert calls[1:] == [*([("hold", "free")] if at_limit else []), ("max_payload", "statics")]
    assert load.free_squeeze_n and load.payload_limiting_joint in robot.joint_names and len(calls) == 2 + at_limit
    free = hold(palms, problem.com_world, load.load)
    for arm in robot.arms:
        assert load.free_squeeze_n[arm] == pytest.approx(free.squeeze_n[arm], rel=1e-6, abs=1e-9)
        assert load.free_squeeze_n[arm] <= load.squeeze_n[arm] * (1 + 1e-6)
    assert payload == pytest.approx(max_payload(palms, problem.com_world, statics, gravity, None,
                                                problem.safety_factor).mass_kg, rel=1e-6)
    copy = pickle.loads(pickle.dumps(load))
    assert isinstance(copy.bounds, LoadBounds) and copy.payload_kg == payload
    assert copy.free_squeeze_n == load.free_squeeze_n and copy.to_dict() == load.to_dict()


@pytest.mark.parametrize("name", ["baxter", "dual_ur5", "dual_panda"])
def test_the_statics_name_and_limit_every_joint_vector_entry_from_the_urdf(name):
    """arm_statics' names against a walk over the pinocchio model's joints (a name per degree of freedom), and its
    effort limits against each arm's URDF file read as XML (``<limit effort>``, inf where it is 0 or absent): the
    same at two postures, and read-only. The joints it says move each palm are the palm Jacobian's non-zero columns
    and the arm's own joint-vector entries (the built-in robots share no joint between the arms)."""
    import xml.etree.ElementTree as ET

    from planner.robot_model import load_robot

    robot = load_robot(name)
    model = robot.model
    names = tuple(model.names[j] for j in range(1, model.njoints) for _ in range(model.joints[j].nv))
    rng = np.random.default_rng(5)
    lower, upper = robot.sampling_limits
    for theta in (robot.rest, rng.uniform(lower, upper)):
        statics = arm_statics(robot, theta)
        assert statics.joint_names == names
        for arm in robot.setup.arms:
            limits = {j.get("name"): j.find("limit") for j in ET.parse(arm.urdf.file).getroot().findall("joint")}
            expected = []
            for joint in arm.joints:
                effort = float(limits[joint].get("effort", "0")) if limits[joint] is not None else 0.0
                expected.append(effort if 0.0 < effort < math.inf else math.inf)
            assert robot.split(statics.effort)[arm.name].tolist() == expected
            arm_names = robot.split(np.arange(robot.nv))[arm.name]
            assert all(statics.joint_names[int(k)].endswith(joint) for k, joint in zip(arm_names, arm.joints,
                                                                                   strict=True))
        assert np.isfinite(statics.effort).any()
        with pytest.raises(ValueError):
            statics.effort[0] = 1.0
        for arm, J in statics.jacobians.items():  # the joints that move a palm: its Jacobian's non-zero columns
            assert np.array_equal(statics.palm_joints[arm], np.any(J != 0.0, axis=0))
            assert np.array_equal(statics.palm_joints[arm], np.isin(np.arange(robot.nv),
                                                                    robot.split(np.arange(robot.nv))[arm]))


@pytest.mark.parametrize("beside", ["process", "thread"])
@pytest.mark.parametrize("name", ["baxter_carton", "dual_panda_box", "baxter_heavy_carton"])
def test_the_verifications_load_solved_beside_its_checks_is_the_analysis_bit_for_bit(planners, monkeypatch, name,
                                                                                     beside):
    """A verification with a mass solves the least squeeze beside its geometric checks
    (:func:`planner.load.selection.start_carry_check`): in the solver process, or (the process off) in the load
    worker thread. The report's analysis equals :func:`analyze_load` of the same posture in the calling thread,
    entry for entry, for a load that holds and one beyond the limits; the program went where it should."""
    from planner.load.selection import LOAD_WORKER
    from planner.verification import verify_grasp

    robot, plan = plan_of(planners, name)
    theta = robot.joint_vector(plan.q)
    went = []
    if beside == "thread":
        monkeypatch.setattr(SOLVER_PROCESS, "enabled", False)
        submit = LOAD_WORKER.submit

        def spied(call, *args):
            def run(*a):
                went.append(threading.current_thread().name)
                return call(*a)
            return submit(run, *args)

        monkeypatch.setattr(LOAD_WORKER, "submit", spied)
        expected = "palmgrasp-load"
    else:
        assert SOLVER_PROCESS.wait_ready()
        send = SOLVER_PROCESS.submit

        def sent(*args):
            request = send(*args)
            went.append(None if request is None else SOLVER_PROCESS.pid)
            return request

        monkeypatch.setattr(SOLVER_PROCESS, "submit", sent)
        expected = SOLVER_PROCESS.pid
    report = verify_grasp(robot, plan.problem, plan.faces, theta, "Solve_Succeeded", True,
                          planners[plan.problem.robot].collisions)
    assert report.load is not None and went[:1] == [expected]
    alone = analyze_load(robot, plan.problem, theta)
    assert report.load.to_dict() == alone.to_dict() and report.load.status is alone.status
    assert all(np.array_equal(report.load.wrenches[arm], alone.wrenches[arm]) for arm in robot.arms)
