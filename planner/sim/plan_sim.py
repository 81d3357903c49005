"""The physics check of a plan: its scene, the squeeze the statics compute, the simulation.

:func:`simulate_plan` builds the scene of :mod:`planner.sim.scene` from a plan (the box
with the problem's mass and centre of mass, the palms at the plan's poses with the
problem's contact radius and friction), computes the squeeze with the load statics of
:mod:`planner.load` (the least squeeze, per palm, that holds the load ``s (m g + d)`` and,
one at a time, each disturbance on top of it, without regard to the arms: the simulation
checks the contact, the statics check the arms), commands the mean of the two palms'
normal forces times ``squeeze_scale`` along each normal, and runs :func:`planner.sim.run.simulate`.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from ..load.contact import ContactModel, palm_contacts
from ..load.statics import hold, load_wrench
from .run import SimulationOptions, SimulationResult, disturbance_set, simulate
from .scene import SceneSpec

__all__ = ["grasp_scene", "grasp_squeeze", "plan_scene", "plan_squeeze", "simulate_plan"]

GRAVITY = np.array([0.0, 0.0, -9.81])
"""Gravity in the setup's world frame [m/s^2] (the pinocchio models' too)."""


def _mass(problem, mass_kg: float | None) -> float:
    mass = problem.mass_kg if mass_kg is None else mass_kg
    if mass is None or not mass > 0.0:
        raise InputError("mass_kg", f"the simulation needs a mass > 0 kg: the problem gives {mass!r} "
                                    "(set mass_kg in the problem, or --mass)")
    return float(mass)


def plan_scene(plan, *, mass_kg: float | None = None) -> SceneSpec:
    """The MuJoCo scene of a verified-posture plan (its palm poses, box, mass, centre of mass).

    Raises:
        InputError: The plan has no palm poses, or no mass is given.
    """
    if len(plan.palm_poses) != 2:
        raise InputError("plan", f"the plan has no palm poses to simulate ({plan.reason})")
    return grasp_scene(plan.problem, {arm: plan.palm_poses[arm] for arm in plan.arm_joints}, mass_kg=mass_kg)


def grasp_scene(problem, palm_poses: dict[str, np.ndarray], *, mass_kg: float | None = None) -> SceneSpec:
    """The MuJoCo scene of ``problem``'s box held by palms at ``palm_poses`` (4x4 per arm, in
    the robot's arm order): what :func:`plan_scene` and :func:`planner.sim.simulate_pick` share.

    Raises:
        InputError: No mass is given.
    """
    return SceneSpec(palm_poses=tuple(np.asarray(T, dtype=float) for T in palm_poses.values()),
                     contact_radius_m=problem.contact_radius_m, mu=problem.mu, mass_kg=_mass(problem, mass_kg),
                     T_world_object=problem.box.pose, box_size_m=tuple(problem.box.size),
                     com_object_m=problem.com_box_m or (0.0, 0.0, 0.0))


def plan_squeeze(plan, disturbances: tuple[np.ndarray, ...] = (), *, mass_kg: float | None = None) -> float:
    """The squeeze along each normal [N]: the largest, over the load alone and the load plus each
    disturbance, of the mean of the palms' least normal forces (:func:`planner.load.hold`).

    Raises:
        InputError: No mass, or a disturbance that no squeeze resists in this grasp.
    """
    return grasp_squeeze(plan.problem, {arm: plan.palm_poses[arm] for arm in plan.arm_joints}, disturbances,
                         mass_kg=mass_kg)


def grasp_squeeze(problem, palm_poses: dict[str, np.ndarray], disturbances: tuple[np.ndarray, ...] = (), *,
                  mass_kg: float | None = None) -> float:
    """:func:`plan_squeeze` of palms at ``palm_poses`` (4x4 per arm) holding ``problem``'s box.

    Raises:
        InputError: No mass, or a disturbance that no squeeze resists in this grasp.
    """
    mass = _mass(problem, mass_kg)
    model = ContactModel()
    palms = {arm: palm_contacts(T, problem.contact_radius_m, problem.mu, model) for arm, T in palm_poses.items()}
    base = load_wrench(mass, GRAVITY, problem.disturbance_wrench, problem.safety_factor)
    best = 0.0
    for d in (np.zeros(6), *disturbances):
        forces = hold(palms, problem.com_world, base + d, mass_kg=mass)
        if not forces.feasible:
            raise InputError("disturbances", f"no squeeze resists the disturbance {np.round(d, 3).tolist()} "
                                             f"in this grasp")
        best = max(best, float(np.mean(list(forces.squeeze_n.values()))))
    return best


def simulate_plan(plan, *, mass_kg: float | None = None, disturbance_fraction: float = 0.2,
                  squeeze_scale: float = 1.0, squeeze_n: float | None = None,
                  options: SimulationOptions | None = None) -> SimulationResult:
    """Simulate a plan's grasp holding its object (see the module docstring).

    Args:
        plan: A :class:`~planner.grasp_plan.GraspPlan` with palm poses.
        mass_kg: The object's mass [kg]; default the problem's.
        disturbance_fraction: Size of the disturbance set (:func:`planner.sim.run.disturbance_set`)
            as a fraction of the weight; 0: the load alone.
        squeeze_scale: Multiplies the computed squeeze (0.5: half of it).
        squeeze_n: Command this squeeze instead of the computed one [N].
        options: Simulation options.

    Raises:
        InputError: No palm poses, no mass, or an unresistable disturbance.
    """
    spec = plan_scene(plan, mass_kg=mass_kg)
    problem = plan.problem
    weight = spec.mass_kg * float(np.linalg.norm(GRAVITY))
    disturbances = disturbance_set(weight, disturbance_fraction) if disturbance_fraction > 0 else ()
    squeeze = plan_squeeze(plan, disturbances, mass_kg=spec.mass_kg) if squeeze_n is None else float(squeeze_n)
    d = np.zeros(6) if problem.disturbance_wrench is None else np.asarray(problem.disturbance_wrench)
    load = np.r_[spec.mass_kg * GRAVITY, 0.0, 0.0, 0.0] + d
    return simulate(spec, squeeze * squeeze_scale, load, disturbances, options)
