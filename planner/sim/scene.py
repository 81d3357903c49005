"""The MuJoCo scene of a grasp: the object and two palms on sliders along their normals.

Model facts this follows (measured for issue 15):

- A palm is a **ring of small spheres** on its rim (49 by default, radius 2 mm, their
  surfaces on the palm's contact plane ``z = 0``): a thin cylinder geom gets only 4 rim
  contacts that jump when the palm tilts by 0.001 rad, while the ring reproduces Coulomb
  theory (tangential capacity 0.9805 F measured vs 0.9806 predicted). The ring is the
  contact model of :mod:`planner.load.contact` (a disk transmits what its rim does).
- **Elliptic** friction cones (exact Coulomb), the **Newton** solver, time step 0.5 ms.
- Each palm is a body on a **slide joint along its normal** at the plan's palm pose
  (nothing else moves it: the arms are not simulated, their torques are the statics'
  business). For a lift (``moving_palms``) each slider sits on a *carrier*, a heavy
  free body whose pose and velocity :mod:`planner.sim.run` prescribes at every step
  (the palm poses of the lift): a mocap body would not do, MuJoCo gives mocap bodies
  zero velocity, and the friction cones act on velocities, so the object would be
  dragged back by palms that the contact solver believes still. The squeeze is a force
  along each normal, ramped; because a pure force squeeze cannot resist forces along the
  normals, the palms' common position along the grasp axis is also held (a PD on the mean
  slider displacement, see :mod:`planner.sim.run`).
- The object is a free body: a box with the problem's mass, its centre of mass and the
  inertia of a uniform box about it; or, for the paper's worst-case object, two small
  spheres (one contact per palm) on a massless-looking rod that touches nothing.
- World gravity is off; the object's weight and the disturbances are external forces at
  its centre of mass (``xfrc_applied``), so they can be ramped in and out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["CARRIER_MASS_KG", "CONTACT_MARGIN_M", "SceneSpec", "build_model", "scene_xml"]

CONTACT_MARGIN_M = 1e-3
"""MuJoCo's contact margin [m]: contacts act from this distance on, so the palm surfaces sit this far
behind the palm plane (the object rests where the plan puts it, and no contact flickers at distance 0)."""


@dataclass(frozen=True)
class SceneSpec:
    """What the scene is made of (world frame = the plan's world frame).

    Attributes:
        palm_poses: Two 4x4 palm poses (z: the normal, towards the object), in the robot's arm order.
        contact_radius_m: Radius ``a`` of the sphere ring [m].
        mu: Friction coefficient.
        mass_kg: The object's mass [kg] (> 0).
        T_world_object: 4x4 pose of the object's frame.
        box_size_m: Edge lengths of the box [m], or None for the worst-case object.
        com_object_m: Centre of mass in the object's frame [m].
        tips_object_m: For the worst-case object, the two contact points' sphere centres in
            the object's frame [m].
        timestep_s: MuJoCo time step [s].
        ring_spheres: Spheres per palm ring.
        sphere_radius_m: Their radius [m].
        palm_mass_kg: Mass of each palm body [kg].
        torsional: Torsional friction coefficient of the worst-case object's tips (condim 4) [m].
        moving_palms: Put each palm's slider on a carrier body ``carrier{k}`` (free joint,
            :data:`CARRIER_MASS_KG`) whose motion the simulation prescribes; False: the
            sliders are fixed in the world.
    """

    palm_poses: tuple[np.ndarray, np.ndarray]
    contact_radius_m: float
    mu: float
    mass_kg: float
    T_world_object: np.ndarray
    box_size_m: tuple[float, float, float] | None = None
    com_object_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tips_object_m: tuple[np.ndarray, np.ndarray] | None = None
    timestep_s: float = 5e-4
    ring_spheres: int = 49
    sphere_radius_m: float = 0.002
    palm_mass_kg: float = 0.5
    torsional: float = 0.002
    moving_palms: bool = False


CARRIER_MASS_KG = 1e3
"""Mass of a palm carrier [kg]: its state is reset to the prescribed motion before every step, and this
mass keeps what the contacts do to it within one step negligible (1e-5 m/s for 20 N in 0.5 ms)."""


def _vec(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> str:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return _vec(q)


def scene_xml(spec: SceneSpec) -> str:
    """The MJCF text of the scene (see the module docstring)."""
    T = np.asarray(spec.T_world_object, dtype=float)
    com = np.asarray(spec.com_object_m, dtype=float)
    m = spec.mass_kg
    if spec.box_size_m is not None:
        sx, sy, sz = spec.box_size_m
        inertia = m / 12.0 * np.array([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
        geoms = (f'<geom name="object" type="box" size="{_vec(0.5 * np.asarray(spec.box_size_m))}" '
                 f'friction="{spec.mu} 0 0" condim="3" rgba="0.8 0.6 0.4 1"/>')
    else:
        tips = [np.asarray(t, dtype=float) for t in spec.tips_object_m]
        length = float(np.linalg.norm(tips[1] - tips[0]))
        inertia = np.full(3, m * (0.25 * length) ** 2 + 1e-6)
        rod = (f'<geom name="rod" type="capsule" fromto="{_vec(tips[0])} {_vec(tips[1])}" size="0.002" '
               f'contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>')
        geoms = rod + "".join(
            f'<geom name="tip{k}" type="sphere" pos="{_vec(t)}" size="{spec.sphere_radius_m}" '
            f'friction="{spec.mu} {spec.torsional} 0" condim="4" rgba="0.8 0.2 0.2 1"/>' for k, t in enumerate(tips))
    body = (f'<body name="object" pos="{_vec(T[:3, 3])}" quat="{_quat(T[:3, :3])}"><freejoint name="object"/>'
            f'<inertial pos="{_vec(com)}" mass="{m}" diaginertia="{_vec(inertia)}"/>{geoms}</body>')
    palms = []
    r = spec.sphere_radius_m
    for k, P in enumerate(spec.palm_poses):
        P = np.asarray(P, dtype=float)
        if spec.box_size_m is not None:
            phi = 2.0 * np.pi * np.arange(spec.ring_spheres) / spec.ring_spheres
            a, z = spec.contact_radius_m, -r - CONTACT_MARGIN_M
            surface = "".join(
                f'<geom type="sphere" pos="{_vec([a * np.cos(p), a * np.sin(p), z])}" size="{r}" '
                f'friction="{spec.mu} 0 0" condim="3" rgba="0.85 0.55 0.2 1"/>' for p in phi)
        else:  # the worst-case object's tips touch a flat plate
            a = spec.contact_radius_m
            surface = (f'<geom type="box" pos="0 0 {-0.005 - CONTACT_MARGIN_M}" size="{1.5 * a} {1.5 * a} 0.005" '
                       f'friction="{spec.mu} 0 0" condim="3" rgba="0.85 0.55 0.2 1"/>')
        frame = f'pos="{_vec(P[:3, 3])}" quat="{_quat(P[:3, :3])}"'
        palm = (f'<joint name="palm{k}" type="slide" axis="0 0 1"/>'
                f'<inertial pos="0 0 0" mass="{spec.palm_mass_kg}" diaginertia="1e-3 1e-3 1e-3"/>{surface}')
        if spec.moving_palms:
            palms.append(f'<body name="carrier{k}" {frame}><freejoint name="carrier{k}"/>'
                         f'<inertial pos="0 0 0" mass="{CARRIER_MASS_KG}" diaginertia="10 10 10"/>'
                         f'<body name="palm{k}">{palm}</body></body>')
        else:
            palms.append(f'<body name="palm{k}" {frame}>{palm}</body>')
    return (f'<mujoco model="palmgrasp"><option timestep="{spec.timestep_s}" gravity="0 0 0" cone="elliptic" '
            f'solver="Newton" iterations="100" tolerance="1e-10" impratio="10"/>'
            f'<default><geom solref="0.004 1" solimp="0.95 0.99 0.001" margin="{CONTACT_MARGIN_M}"/></default>'
            f'<worldbody>{body}{"".join(palms)}</worldbody></mujoco>')


def build_model(spec: SceneSpec) -> mujoco.MjModel:
    """The compiled MuJoCo model of ``spec``."""
    return mujoco.MjModel.from_xml_string(scene_xml(spec))
