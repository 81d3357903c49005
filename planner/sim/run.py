"""Run the physics check: squeeze, load, disturb, and measure how far the object slips.

The sequence (times from :class:`SimulationOptions`):

1. ``ramp_s``: the squeeze ramps from 0 to ``S`` (the same force along both normals);
2. ``ramp_s``: the load ramps in, ``m g`` (plus the problem's disturbance wrench) at the
   centre of mass; then ``hold_s`` under it (phase ``"load"``);
3. for each disturbance wrench ``d_k`` of the set: ramped in over ``ramp_s / 2``, held
   ``disturbance_s``, ramped out (phase ``"disturbance k"``).

Throughout, the palms' common position along the grasp axis ``e`` (the first palm's
normal) is held by a PD, ``H = -k x - c xdot`` with ``x = (s_0 - s_1) / 2`` the mean
slider displacement along ``e``, applied as ``S + H`` to the first palm and ``S - H`` to
the second: the squeeze sets the internal force, the hold carries the load along ``e``.

**Slip** is the object's motion relative to the palms since the squeeze ramp ended: its
translation less the palms' common motion along ``e``, and its rotation angle. A phase
*held* when both stay within the tolerances up to its end; the grasp held when every
phase did.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..jsonable import plain_json
from .scene import SceneSpec, build_model

__all__ = ["PhaseResult", "SimulationOptions", "SimulationResult", "disturbance_set", "simulate"]


@dataclass(frozen=True)
class SimulationOptions:
    """Options of :func:`simulate`.

    Attributes:
        timestep_s: MuJoCo time step [s] (0.5 ms: stable with the 4 ms contact time constant).
        ramp_s: Length of the squeeze ramp and of the load ramp [s].
        hold_s: Time under the load before the disturbances [s].
        disturbance_s: Time each disturbance is held at full size [s].
        hold_stiffness: Stiffness of the position hold along the grasp axis [N/m] (its
            damping is critical for the object and both palms).
        slip_tolerance_m: Largest slip translation of a held grasp [m].
        rotation_tolerance_rad: Largest slip rotation of a held grasp [rad].
        ring_spheres: Spheres per palm ring.
    """

    timestep_s: float = 5e-4
    ramp_s: float = 0.2
    hold_s: float = 0.5
    disturbance_s: float = 0.3
    hold_stiffness: float = 2e4
    slip_tolerance_m: float = 2e-3
    rotation_tolerance_rad: float = 0.02
    ring_spheres: int = 49


@dataclass(frozen=True)
class PhaseResult:
    """How the object moved during one phase.

    Attributes:
        name: ``"load"`` or ``"disturbance k"``.
        wrench: (6,) the wrench at the centre of mass besides the load, world axes [N, N m].
        slip_m: Largest slip translation up to the end of the phase [m].
        rotation_rad: Largest slip rotation up to the end of the phase [rad].
        held: Both within the tolerances.
    """

    name: str
    wrench: np.ndarray
    slip_m: float
    rotation_rad: float
    held: bool

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"name": self.name, "wrench": self.wrench.tolist(), "slip_m": self.slip_m,
                "rotation_rad": self.rotation_rad, "held": self.held}


@dataclass(frozen=True)
class SimulationResult:
    """The outcome of :func:`simulate`.

    Attributes:
        held: Every phase held.
        squeeze_n: The squeeze commanded along each normal [N].
        load: (6,) the load at the centre of mass, world axes [N, N m].
        phases: Every phase, in order.
        final_slip_m: Slip translation at the end [m].
        final_rotation_rad: Slip rotation at the end [rad].
        min_contacts: Fewest object contacts during the load phases (after the ramps).
        options: The options used.
    """

    held: bool
    squeeze_n: float
    load: np.ndarray
    phases: tuple[PhaseResult, ...]
    final_slip_m: float
    final_rotation_rad: float
    min_contacts: int
    options: SimulationOptions = field(default_factory=SimulationOptions)

    def summary(self) -> str:
        """A readable report, one line per phase."""
        lines = [f"{'HELD' if self.held else 'SLIPPED'}: squeeze {self.squeeze_n:.2f} N per palm, load "
                 f"{_wrench_text(self.load)}, MuJoCo dt {1e3 * self.options.timestep_s:g} ms, at least "
                 f"{self.min_contacts} contacts",
                 f"  final slip {1e3 * self.final_slip_m:.3f} mm, {np.degrees(self.final_rotation_rad):.3f} deg"]
        for p in self.phases:
            extra = f"  (+ {_wrench_text(p.wrench)})" if np.any(p.wrench) else ""
            lines.append(f"  {'held   ' if p.held else 'SLIPPED'} {p.name:16s} slip {1e3 * p.slip_m:8.3f} mm "
                         f"{np.degrees(p.rotation_rad):8.3f} deg{extra}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"held": self.held, "squeeze_n": self.squeeze_n, "load": self.load.tolist(),
                "phases": [p.to_dict() for p in self.phases], "final_slip_m": plain_json(self.final_slip_m),
                "final_rotation_rad": plain_json(self.final_rotation_rad), "min_contacts": self.min_contacts,
                "timestep_s": self.options.timestep_s}


def _wrench_text(w: np.ndarray) -> str:
    return "f (" + ", ".join(f"{v:.2f}" for v in w[:3]) + ") N, m (" + ", ".join(f"{v:.3f}" for v in w[3:]) + ") N m"


def disturbance_set(weight_n: float, fraction: float = 0.2, arm_m: float = 0.05) -> tuple[np.ndarray, ...]:
    """Twelve disturbance wrenches: forces of ``fraction * weight_n`` along +-x, +-y, +-z and
    torques of ``fraction * weight_n * arm_m`` about them, world axes, at the centre of mass."""
    out = []
    for k in range(6):
        for sign in (1.0, -1.0):
            w = np.zeros(6)
            w[k] = sign * fraction * weight_n * (1.0 if k < 3 else arm_m)
            out.append(w)
    return tuple(out)


def _ramp(t: float, start: float, length: float) -> float:
    return float(np.clip((t - start) / length, 0.0, 1.0)) if length > 0 else float(t >= start)


def simulate(spec: SceneSpec, squeeze_n: float, load: np.ndarray, disturbances: tuple[np.ndarray, ...] = (),
             options: SimulationOptions | None = None) -> SimulationResult:
    """Simulate the scene ``spec`` under the squeeze, the load and the disturbances.

    Args:
        spec: The scene (its ``timestep_s`` is replaced by the options').
        squeeze_n: The squeeze along each normal [N].
        load: (6,) the load at the centre of mass, world axes [N, N m] (the weight, plus a
            problem's disturbance).
        disturbances: Extra wrenches, one phase each.
        options: The options (defaults: :class:`SimulationOptions`).
    """
    opts = options or SimulationOptions()
    from dataclasses import replace

    model = build_model(replace(spec, timestep_s=opts.timestep_s, ring_spheres=opts.ring_spheres))
    data = mujoco.MjData(model)
    body = model.body("object").id
    dofs = [int(model.jnt_dofadr[model.joint(f"palm{k}").id]) for k in range(2)]
    qadr = [int(model.jnt_qposadr[model.joint(f"palm{k}").id]) for k in range(2)]
    axis = np.asarray(spec.palm_poses[0])[:3, 2]
    moving = spec.mass_kg + 2.0 * spec.palm_mass_kg
    k_hold = opts.hold_stiffness
    c_hold = 2.0 * np.sqrt(k_hold * moving)
    load = np.asarray(load, dtype=float)
    dt = opts.timestep_s

    def step_until(t_end: float, wrench_of) -> None:
        while data.time < t_end - 0.5 * dt:
            t = data.time
            x = 0.5 * (data.qpos[qadr[0]] - data.qpos[qadr[1]])
            v = 0.5 * (data.qvel[dofs[0]] - data.qvel[dofs[1]])
            s = squeeze_n * _ramp(t, 0.0, opts.ramp_s)
            h = -k_hold * x - c_hold * v
            data.qfrc_applied[dofs[0]] = s + h
            data.qfrc_applied[dofs[1]] = s - h
            data.xfrc_applied[body] = wrench_of(t)
            mujoco.mj_step(model, data)

    def slip() -> tuple[float, float]:
        x = 0.5 * (data.qpos[qadr[0]] - data.qpos[qadr[1]])
        d = data.xpos[body] - p_ref - (x - x_ref) * axis
        R = data.xmat[body].reshape(3, 3) @ R_ref.T
        angle = float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))
        return float(np.linalg.norm(d)), angle

    step_until(opts.ramp_s, lambda t: np.zeros(6))
    p_ref, R_ref = data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()
    x_ref = 0.5 * (data.qpos[qadr[0]] - data.qpos[qadr[1]])
    worst = [0.0, 0.0]
    contacts = [10**9]

    def watch(t_end: float, wrench_of) -> None:
        while data.time < t_end - 0.5 * dt:
            step_until(min(data.time + 10 * dt, t_end), wrench_of)
            s, r = slip()
            worst[0], worst[1] = max(worst[0], s), max(worst[1], r)
            contacts[0] = min(contacts[0], int(data.ncon))

    phases = []
    t0 = opts.ramp_s
    watch(t0 + opts.ramp_s, lambda t: load * _ramp(t, t0, opts.ramp_s))
    watch(t0 + opts.ramp_s + opts.hold_s, lambda t: load)
    phases.append(_phase("load", np.zeros(6), worst, opts))
    t = data.time
    for k, d in enumerate(disturbances):
        half = 0.5 * opts.ramp_s
        start, top = t, t + half + opts.disturbance_s

        def wrench(time, d=d, start=start, top=top, half=half):
            return load + d * (_ramp(time, start, half) - _ramp(time, top, half))

        watch(top + half, wrench)
        phases.append(_phase(f"disturbance {k}", np.asarray(d, dtype=float), worst, opts))
        t = data.time
    final = slip()
    return SimulationResult(held=all(p.held for p in phases), squeeze_n=float(squeeze_n), load=load,
                            phases=tuple(phases), final_slip_m=final[0], final_rotation_rad=final[1],
                            min_contacts=contacts[0] if contacts[0] < 10**9 else 0, options=opts)


def _phase(name: str, wrench: np.ndarray, worst: list[float], opts: SimulationOptions) -> PhaseResult:
    held = worst[0] <= opts.slip_tolerance_m and worst[1] <= opts.rotation_tolerance_rad
    return PhaseResult(name=name, wrench=wrench, slip_m=worst[0], rotation_rad=worst[1], held=held)
