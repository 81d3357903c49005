"""planner.grasp_rows against independent references.

- The rows (written in six invariants per cone) against the rim-point rows of planner.nlp's docstring, written
  here from the rim polygon's vertices, in numpy on pinocchio's forward kinematics (1e-12).
- Their Jacobian and Lagrangian Hessian (through the kinematic chain, no AD of the kinematics) against casadi's
  AD of those rim-point rows built on ``frame_pose_expressions`` (1e-10 relative to the largest entry), on the
  built-in setups' palms and on pairs of frames of models with every joint type, mimic joints and a shared
  joint (tests/test_kinematics.py's models).
- The NLP: IPOPT's ``hess_lag`` against central differences of its ``jac_g``, and a solve with the chained
  derivatives against one with casadi's derivatives of the same rows.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from rim_rows import grasp_rows
from test_kinematics import MODELS, _sample_theta

from planner.exceptions import InputError
from planner.grasp_rows import GraspRows
from planner.kinematics import configuration_from_angles, frame_expressions, frame_pose_expressions
from planner.nlp import GraspNLP, NLPOptions
from planner.problem import load_problem
from planner.robot_model import load_robot
from planner.seeds import face_ik

K = 16
EPS = 1e-6
SEED = 20261216


def _symbols(nv: int):
    theta = ca.SX.sym("theta", nv)
    faces = [ca.SX.sym(f"face_{k}", 12) for k in range(2)]
    return theta, faces, ca.SX.sym("mu"), ca.SX.sym("a")


def _rim_point_rows(T: list[ca.SX], faces: list[ca.SX], mu: ca.SX, a: ca.SX) -> ca.SX:
    """The contact and closure rows of planner.nlp's docstring, from the rim polygon's vertices."""
    rows = []
    for Tk, face in zip(T, faces, strict=True):
        F, o = ca.reshape(face[:9], 3, 3), face[9:12]
        d, n = Tk[:3, 3] - o, Tk[:3, 2]
        rows += [ca.dot(F[:, 2], d), ca.dot(F[:, 0], n), ca.dot(F[:, 1], n), ca.dot(F[:, 2], n),
                 ca.dot(F[:, 0], d), ca.dot(F[:, 1], d)]
    for i, j in ((0, 1), (1, 0)):
        n = T[i][:3, 2]
        apex = T[i][:3, 3] + (a / mu) * n
        for k in range(K):
            phi = 2 * math.pi * k / K
            v = T[j][:3, 3] + a / math.cos(math.pi / K) * (math.cos(phi) * T[j][:3, 0] + math.sin(phi) * T[j][:3, 1])
            dv = v - apex
            dn = ca.dot(dv, n)
            rows.append((mu * dn - ca.sqrt(ca.sumsqr(dv - dn * n) + EPS**2)) / ca.sqrt(1 + mu**2))
    return ca.vertcat(*rows)


def _numpy_rows(T: list[np.ndarray], faces: np.ndarray, mu: float, a: float) -> np.ndarray:
    """The same rows in numpy, on numeric palm poses (tests/rim_rows.py)."""
    frames = [(face[:9].reshape(3, 3, order="F"), face[9:]) for face in faces]
    return grasp_rows(T, frames, K, mu, a, EPS)


def _random_faces(rng: np.random.Generator) -> np.ndarray:
    out = []
    for _ in range(2):
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        out.append(np.r_[R.ravel(order="F"), rng.normal(scale=0.5, size=3)])
    return np.array(out)


def _pairs():
    """(label, model, the two frames): the built-in setups' palms and frame pairs of the kinematics tests' models
    (the synthetic model's two frames sit on two branches sharing the first joint)."""
    for name in ("baxter", "dual_ur5", "dual_panda"):
        robot = load_robot(name)
        yield name, robot.model, [robot.palms[arm].frame_id for arm in robot.arms]
    for name in ("synthetic", "panda_mimic", "urdf_unaligned_mimic", "baxter_arms"):
        model = MODELS[name]()
        yield name, model, [model.nframes // 2, model.nframes - 1]


PAIRS = {label: (model, fids) for label, model, fids in _pairs()}


@pytest.mark.parametrize("label", list(PAIRS))
def test_rows_and_derivatives_are_the_rim_point_rows(label):
    """On random postures, faces, friction and radii: the rows equal the rim-point rows (numpy, pinocchio's poses)
    to 1e-12; the Jacobian and the Lagrangian Hessian (random multipliers) equal casadi's AD of the rim-point rows
    to 1e-10 of their largest entry."""
    model, fids = PAIRS[label]
    theta, faces, mu, a = _symbols(model.nv)
    rows = GraspRows(frame_expressions(model, fids, theta), faces, mu, a, K, EPS)
    reference = _rim_point_rows(frame_pose_expressions(model, fids, theta), faces, mu, a)
    lam = ca.SX.sym("lam", reference.numel())
    ours = ca.Function("ours", [theta, *faces, mu, a, lam],
                       [ca.vertcat(rows.contact, rows.closure), rows.jacobian(), rows.lagrangian_hessian(lam)])
    ad = ca.Function("ad", [theta, *faces, mu, a, lam],
                     [reference, ca.jacobian(reference, theta), ca.hessian(ca.dot(lam, reference), theta)[0]])
    data = model.createData()
    rng = np.random.default_rng(SEED)
    for th in _sample_theta(model, rng, 6):
        face_values = _random_faces(rng)
        args = [th, *face_values, rng.uniform(0.2, 1.2), rng.uniform(0.02, 0.1), rng.normal(size=reference.numel())]
        g, J, H = (np.asarray(v) for v in ours(*args))
        _, J_ad, H_ad = (np.asarray(v) for v in ad(*args))
        pin.framesForwardKinematics(model, data, configuration_from_angles(model, th))
        T = [data.oMf[fid].homogeneous for fid in fids]
        np.testing.assert_allclose(g.ravel(), _numpy_rows(T, face_values, args[3], args[4]), atol=1e-12, rtol=0)
        np.testing.assert_allclose(J, J_ad, atol=1e-10 * max(1.0, np.max(np.abs(J_ad))), rtol=0)
        np.testing.assert_allclose(H, H_ad, atol=1e-10 * max(1.0, np.max(np.abs(H_ad))), rtol=0)


def test_chained_derivatives_cost_less_than_casadis():
    """On dual_ur5's palms the chained Hessian takes under a third of the SX instructions of casadi's Hessian of the
    rim-point rows, and the Jacobian under two thirds of casadi's Jacobian of them."""
    robot = load_robot("dual_ur5")
    fids = [robot.palms[arm].frame_id for arm in robot.arms]
    theta, faces, mu, a = _symbols(robot.nv)
    rows = GraspRows(frame_expressions(robot.model, fids, theta), faces, mu, a, K, EPS)
    reference = _rim_point_rows(frame_pose_expressions(robot.model, fids, theta), faces, mu, a)
    lam = ca.SX.sym("lam", reference.numel())
    inputs = [theta, *faces, mu, a, lam]

    def size(expr: ca.SX) -> int:
        return ca.Function("f", inputs, [expr]).n_instructions()

    assert size(rows.lagrangian_hessian(lam)) < size(ca.hessian(ca.dot(lam, reference), theta)[0]) / 3
    assert size(rows.jacobian()) < 2 * size(ca.jacobian(reference, theta)) / 3


@pytest.fixture(scope="module")
def baxter_carton():
    robot = load_robot("baxter")
    problem = load_problem("baxter_carton").for_robot(robot)
    faces = (problem.box.face("+y"), problem.box.face("-y"))
    return robot, problem, faces


def test_ipopts_hessian_matches_central_differences_of_its_jacobian(baxter_carton):
    """The NLP's hess_lag (what IPOPT calls) against central differences (h = 1e-6) of lam_f grad f + jac_g^T lam_g
    from its own nlp_grad_f and nlp_jac_g (themselves checked against numpy in tests/test_nlp.py), at random
    points with random multipliers: to 1e-6."""
    robot, problem, faces = baxter_carton
    nlp = GraspNLP(robot, NLPOptions(clearance=None, regularization=0.05))
    solver = nlp._solver
    hess, jac_g, grad_f = (solver.get_function(n) for n in ("nlp_hess_l", "nlp_jac_g", "nlp_grad_f"))
    p = GraspNLP.parameters(faces, problem.mu, problem.palm_radius, robot.rest)
    rng = np.random.default_rng(SEED + 1)
    h = 1e-6
    for th in rng.uniform(robot.lower, robot.upper, size=(4, robot.nv)):
        x = np.r_[th, rng.uniform(-0.1, 0.1)]
        lam_f, lam_g = rng.uniform(0.5, 2.0), rng.normal(size=jac_g.size1_out(1))

        def gradient(y, lam_f=lam_f, lam_g=lam_g):
            return lam_f * np.asarray(grad_f(y, p)[1]).ravel() + np.asarray(jac_g(y, p)[1]).T @ lam_g

        fd = np.column_stack([(gradient(x + h * e) - gradient(x - h * e)) / (2 * h) for e in np.eye(x.size)])
        H = np.asarray(hess(x, p, lam_f, lam_g))
        np.testing.assert_allclose(np.triu(H), np.triu(fd), atol=1e-6, rtol=0)
        assert np.all(np.tril(H, -1) == 0.0)  # IPOPT's triangle


def test_solves_with_chained_and_casadis_derivatives_agree(baxter_carton):
    """From the face IK's posture the two NLPs reach the same optimum (margin to 1e-8 m); the chained NLP's
    Hessian has fewer SX instructions."""
    robot, problem, faces = baxter_carton
    chained = GraspNLP(robot, NLPOptions(clearance=None))
    casadi_ad = GraspNLP(robot, NLPOptions(clearance=None, chain_derivatives=False))
    seed = face_ik(robot, faces, robot.rest, problem.inset_m).theta
    a, b = chained.solve(problem, faces, seed), casadi_ad.solve(problem, faces, seed)
    assert a.converged and b.converged
    assert abs(a.margin_lower_bound - b.margin_lower_bound) < 1e-8
    assert (chained._solver.get_function("nlp_hess_l").n_instructions()
            < casadi_ad._solver.get_function("nlp_hess_l").n_instructions())


def test_chain_derivatives_option_is_validated():
    with pytest.raises(InputError, match=r"^chain_derivatives: expected True or False, got str 'yes'"):
        NLPOptions(chain_derivatives="yes")
