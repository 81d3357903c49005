"""The physics check of a pick: the grasp's squeeze and load, then the pick's lift.

:func:`simulate_pick` builds the scene of :func:`planner.sim.plan_sim.grasp_scene` with
the palms at the pick's contact poses, computes the squeeze as for a plan
(:func:`~planner.sim.plan_sim.grasp_squeeze`), runs the squeeze, load and disturbance
phases of :func:`planner.sim.run.simulate`, then moves both palms along the pick's
``lift`` stage (phase ``"lift"``) and holds them there.

The palms' motion is the lift trajectory's own: its positions are evaluated at every
simulation time step from 0 to its duration (:meth:`JointTrajectory.sample
<planner.pick.trajectory.JointTrajectory.sample>`, the trajectory's cubic interpolation
and its times), the palm poses there come from the robot's forward kinematics
(``robot.palm_poses``), and each slider follows its palm's motion relative to the lift's
start, ``T_k(t) = C_k T_k(0)^-1 T_k(t)_fk``, from its contact pose ``C_k`` (the lift starts
``squeeze_m`` deeper, at the squeezed poses: in the simulation that depth is the squeeze
force's business, not the geometry's).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InputError
from .plan_sim import GRAVITY, grasp_scene, grasp_squeeze
from .run import PalmMotion, SimulationOptions, SimulationResult, disturbance_set, simulate

__all__ = ["lift_motion", "simulate_pick"]


def _lift_trajectory(pick):
    """The lift stage's trajectory of a :class:`~planner.pick.PickPlan` or a :class:`~planner.pick.SavedPick`."""
    from ..pick.stages import Stage

    try:
        if hasattr(pick, "trajectories"):
            return pick.trajectories[Stage.LIFT]
        return pick.trajectory(Stage.LIFT)
    except KeyError:
        raise InputError("pick", "the pick has no lift stage to simulate") from None


def lift_motion(pick, robot=None, timestep_s: float = 5e-4) -> PalmMotion:
    """The sliders' motion along a pick's lift stage (module docstring), sampled every ``timestep_s``.

    Args:
        pick: A :class:`~planner.pick.PickPlan` or a :class:`~planner.pick.SavedPick`.
        robot: Its :class:`~planner.robot_model.RobotModel`; default ``load_robot(pick.robot)``.
        timestep_s: Sampling interval [s] (the simulation's time step).

    Raises:
        InputError: No lift stage, no contact poses, or a trajectory of other joints than the robot's.
    """
    from ..robot_model import load_robot

    robot = robot or load_robot(pick.robot)
    lift = _lift_trajectory(pick)
    if tuple(lift.joint_names) != tuple(robot.joint_names):
        raise InputError("pick", f"the lift trajectory's joints {list(lift.joint_names)[:3]}... are not the robot "
                                 f"{pick.robot}'s {list(robot.joint_names)[:3]}...")
    contact = pick.contact_poses
    if set(contact) != set(robot.arms):
        raise InputError("contact_poses", f"expected a contact pose for each arm {list(robot.arms)}, got "
                                          f"{sorted(contact)}")
    n = max(2, int(np.ceil(lift.duration_s / timestep_s)) + 1)
    times = np.linspace(0.0, lift.duration_s, n)
    q, _ = lift.sample(times)
    fk = [robot.palm_poses(theta) for theta in q]
    poses = np.empty((n, 2, 4, 4))
    for k, arm in enumerate(robot.arms):
        offset = np.asarray(contact[arm], dtype=float) @ np.linalg.inv(fk[0][arm])
        for i in range(n):
            poses[i, k] = offset @ fk[i][arm]
        poses[0, k] = contact[arm]  # exactly, not to rounding
    return PalmMotion(times, poses)


def simulate_pick(pick, *, mass_kg: float | None = None, disturbance_fraction: float = 0.2,
                  squeeze_scale: float = 1.0, squeeze_n: float | None = None,
                  options: SimulationOptions | None = None, robot=None) -> SimulationResult:
    """Simulate a pick's grasp holding its object, then its lift (see the module docstring).

    The phases are :func:`planner.sim.simulate_plan`'s (``"load"``, ``"disturbance k"``),
    then ``"lift"``: the lift's duration and ``options.hold_s`` after it, its slip the
    object's drift relative to the palms since the squeeze (as every phase's), with how far
    the palms and the object rose.

    Args:
        pick: A :class:`~planner.pick.PickPlan` or a saved one (:func:`~planner.pick.load_pick`).
        mass_kg: The object's mass [kg]; default the problem's.
        disturbance_fraction: Size of the disturbance set before the lift, a fraction of the weight; 0: none.
        squeeze_scale: Multiplies the computed squeeze.
        squeeze_n: Command this squeeze instead of the computed one [N].
        options: Simulation options.
        robot: The pick's robot model; default ``load_robot(pick.robot)``.

    Raises:
        InputError: The pick did not succeed (the message says why), has no lift or no
            contact poses, no mass, or an unresistable disturbance.
    """
    if not pick.success:
        raise InputError("pick", f"the pick failed, nothing to simulate: {pick.reason or 'no reason given'}")
    from ..robot_model import load_robot

    opts = options or SimulationOptions()
    robot = robot or load_robot(pick.robot)
    motion = lift_motion(pick, robot, opts.timestep_s)
    problem = pick.problem
    palms = dict(zip(robot.arms, motion.poses[0], strict=True))
    spec = grasp_scene(problem, palms, mass_kg=mass_kg)
    weight = spec.mass_kg * float(np.linalg.norm(GRAVITY))
    disturbances = disturbance_set(weight, disturbance_fraction) if disturbance_fraction > 0 else ()
    squeeze = grasp_squeeze(problem, palms, disturbances, mass_kg=spec.mass_kg) if squeeze_n is None \
        else float(squeeze_n)
    d = np.zeros(6) if problem.disturbance_wrench is None else np.asarray(problem.disturbance_wrench)
    load = np.r_[spec.mass_kg * GRAVITY, 0.0, 0.0, 0.0] + d
    return simulate(spec, squeeze * squeeze_scale, load, disturbances, opts, motion=motion)
