"""Run the physics check: squeeze, load, disturb, and measure how far the object slips.

The sequence (times from :class:`SimulationOptions`):

1. ``ramp_s``: the squeeze ramps from 0 to ``S`` (the same force along both normals);
2. ``ramp_s``: the load ramps in, ``m g`` (plus the problem's disturbance wrench) at the
   centre of mass; then ``hold_s`` under it (phase ``"load"``);
3. for each disturbance wrench ``d_k`` of the set: ramped in over ``ramp_s / 2``, held
   ``disturbance_s``, ramped out (phase ``"disturbance k"``);
4. with a :class:`PalmMotion` (a pick's lift, :mod:`planner.sim.pick_sim`): both palms'
   carriers follow it, the squeeze and the hold acting along the moving sliders, then
   stay ``hold_s`` at its last poses, the load on (phase ``"lift"``).

Throughout, the palms' common position along the grasp axis ``e`` (the first palm's
normal) is held by a PD, ``H = -k x - c xdot`` with ``x = (s_0 - s_1) / 2`` the mean
slider displacement along ``e``, applied as ``S + H`` to the first palm and ``S - H`` to
the second: the squeeze sets the internal force, the hold carries the load along ``e``.

**Slip** is the object's motion relative to the palms since the squeeze ramp ended: its
translation less the palms' common motion along ``e``, and its rotation angle, both in the
frame of the first palm's slider (fixed, or its carrier during a lift). A phase
*held* when both stay within the tolerances up to its end; the grasp held when every
phase did.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..exceptions import InputError
from ..jsonable import plain_json
from .scene import SceneSpec, build_model

__all__ = ["PalmMotion", "PhaseResult", "SimulationOptions", "SimulationResult", "disturbance_set", "simulate"]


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
class PalmMotion:
    """Prescribed poses of both palms' sliders over time (a lift), interpolated between samples.

    Between two samples the position moves linearly and the rotation at a constant angular
    velocity (``R_i exp(s log(R_i^T R_i+1))``), so the velocity the contacts see is the
    samples' finite difference: sample densely (``simulate_pick`` samples every time step).

    Attributes:
        times_s: (M,) sample times [s], from 0, strictly increasing (M >= 2).
        poses: (M, 2, 4, 4) the two sliders' world poses at the samples, in the scene's palm
            order; the first are the scene's palm poses.

    Raises:
        InputError: Shapes that do not match, times not from 0 or not increasing.
    """

    times_s: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        times = np.array(self.times_s, dtype=float).reshape(-1)
        poses = np.array(self.poses, dtype=float)
        if times.size < 2 or times[0] != 0.0 or np.any(np.diff(times) <= 0.0):
            raise InputError("times_s", f"expected at least 2 times from 0, strictly increasing, got {times[:4]}...")
        if poses.shape != (times.size, 2, 4, 4) or not np.all(np.isfinite(poses)):
            raise InputError("poses", f"expected ({times.size}, 2, 4, 4) finite poses, got {poses.shape}")
        for a in (times, poses):
            a.setflags(write=False)
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "poses", poses)

    @property
    def duration_s(self) -> float:
        """Time of the last sample [s]."""
        return float(self.times_s[-1])

    @property
    def rise_m(self) -> float:
        """How far the first palm rises, world z, from the first sample to the last [m]."""
        return float(self.poses[-1, 0, 2, 3] - self.poses[0, 0, 2, 3])

    def state(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The sliders' free-joint positions (2, 7) (position, quaternion w x y z) and velocities
        (2, 6) (world linear, local angular: MuJoCo's free joint) at ``t_s`` (clamped; still after the end)."""
        times = self.times_s
        i = int(np.clip(np.searchsorted(times, t_s, side="right") - 1, 0, times.size - 2))
        h = times[i + 1] - times[i]
        s = float(np.clip((t_s - times[i]) / h, 0.0, 1.0))
        moving = t_s < times[-1]
        qpos, qvel = np.zeros((2, 7)), np.zeros((2, 6))
        for k in range(2):
            A, B = self.poses[i, k], self.poses[i + 1, k]
            qa, qb = _quaternion(A[:3, :3]), _quaternion(B[:3, :3])
            omega = np.zeros(3)
            mujoco.mju_subQuat(omega, qb, qa)  # qa * exp(omega) = qb, omega in the local frame
            q = qa.copy()
            mujoco.mju_quatIntegrate(q, omega, s)
            qpos[k] = np.r_[A[:3, 3] + s * (B[:3, 3] - A[:3, 3]), q]
            if moving:
                qvel[k] = np.r_[(B[:3, 3] - A[:3, 3]) / h, omega / h]
        return qpos, qvel


def _quaternion(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


@dataclass(frozen=True)
class PhaseResult:
    """How the object moved during one phase.

    Attributes:
        name: ``"load"``, ``"disturbance k"`` or ``"lift"``.
        wrench: (6,) the wrench at the centre of mass besides the load, world axes [N, N m].
        slip_m: Largest slip translation up to the end of the phase [m].
        rotation_rad: Largest slip rotation up to the end of the phase [rad].
        held: Both within the tolerances.
        palm_rise_m: For the lift: how far the palms rose (world z) [m]; else None.
        object_rise_m: For the lift: how far the object's centre of mass rose (world z), from
            the lift's start to the phase's end [m]; else None.
    """

    name: str
    wrench: np.ndarray
    slip_m: float
    rotation_rad: float
    held: bool
    palm_rise_m: float | None = None
    object_rise_m: float | None = None

    def to_dict(self) -> dict:
        """Plain JSON types (``palm_rise_m`` and ``object_rise_m`` for the lift only)."""
        out = {"name": self.name, "wrench": self.wrench.tolist(), "slip_m": self.slip_m,
               "rotation_rad": self.rotation_rad, "held": self.held}
        if self.palm_rise_m is not None:
            out.update(palm_rise_m=self.palm_rise_m, object_rise_m=self.object_rise_m)
        return out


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
            if p.palm_rise_m is not None:
                extra += (f"  (the palms rose {1e3 * p.palm_rise_m:.1f} mm, the object "
                          f"{1e3 * p.object_rise_m:.1f} mm)")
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
             options: SimulationOptions | None = None, motion: PalmMotion | None = None) -> SimulationResult:
    """Simulate the scene ``spec`` under the squeeze, the load and the disturbances.

    Args:
        spec: The scene (its ``timestep_s`` is replaced by the options').
        squeeze_n: The squeeze along each normal [N].
        load: (6,) the load at the centre of mass, world axes [N, N m] (the weight, plus a
            problem's disturbance).
        disturbances: Extra wrenches, one phase each.
        options: The options (defaults: :class:`SimulationOptions`).
        motion: The palms' motion after the disturbances (phase ``"lift"``), or None; the
            scene then gets carriers (``moving_palms``) whatever ``spec`` says.

    Raises:
        InputError: ``motion`` does not start at the scene's palm poses.
    """
    opts = options or SimulationOptions()
    from dataclasses import replace

    if motion is not None:
        start = np.asarray(spec.palm_poses, dtype=float)
        if not np.allclose(motion.poses[0], start, atol=1e-9):
            raise InputError("motion", "the palm motion must start at the scene's palm poses (off by "
                                       f"{float(np.max(np.abs(motion.poses[0] - start))):.3g})")
        spec = replace(spec, moving_palms=True)
    model = build_model(replace(spec, timestep_s=opts.timestep_s, ring_spheres=opts.ring_spheres))
    data = mujoco.MjData(model)
    body = model.body("object").id
    carriers = None
    if spec.moving_palms:
        still = motion or PalmMotion([0.0, 1.0], np.repeat(np.asarray(spec.palm_poses, dtype=float)[None], 2, axis=0))
        carriers = ([int(model.jnt_qposadr[model.joint(f"carrier{k}").id]) for k in range(2)],
                    [int(model.jnt_dofadr[model.joint(f"carrier{k}").id]) for k in range(2)],
                    model.body("carrier0").id)
    motion_start = [np.inf]

    def place_carriers(t: float) -> None:
        if t < motion_start[0]:  # before the lift: still at the first poses
            qpos, qvel = still.state(0.0)[0], np.zeros((2, 6))
        else:
            qpos, qvel = still.state(t - motion_start[0])
        for k in range(2):
            data.qpos[carriers[0][k]:carriers[0][k] + 7] = qpos[k]
            data.qvel[carriers[1][k]:carriers[1][k] + 6] = qvel[k]

    first = np.asarray(spec.palm_poses[0], dtype=float)
    fixed_frame = (first[:3, 3], first[:3, :3])

    def frame() -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation of the first slider's frame (its carrier's, moving)."""
        if carriers is None:
            return fixed_frame
        return data.xpos[carriers[2]], data.xmat[carriers[2]].reshape(3, 3)
    dofs = [int(model.jnt_dofadr[model.joint(f"palm{k}").id]) for k in range(2)]
    qadr = [int(model.jnt_qposadr[model.joint(f"palm{k}").id]) for k in range(2)]
    axis = np.array([0.0, 0.0, 1.0])  # the grasp axis in the first slider's frame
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
            if carriers is not None:
                place_carriers(t)
            mujoco.mj_step(model, data)

    def relative() -> tuple[np.ndarray, np.ndarray]:
        """The object's position and rotation in the first slider's frame."""
        p0, R0 = frame()
        return R0.T @ (data.xpos[body] - p0), R0.T @ data.xmat[body].reshape(3, 3)

    def slip() -> tuple[float, float]:
        x = 0.5 * (data.qpos[qadr[0]] - data.qpos[qadr[1]])
        p, R = relative()
        d = p - p_ref - (x - x_ref) * axis
        angle = float(np.arccos(np.clip(0.5 * (np.trace(R @ R_ref.T) - 1.0), -1.0, 1.0)))
        return float(np.linalg.norm(d)), angle

    step_until(opts.ramp_s, lambda t: np.zeros(6))
    p_ref, R_ref = (a.copy() for a in relative())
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
    if motion is not None:
        z_start = float(data.xipos[body][2])
        motion_start[0] = t
        watch(t + motion.duration_s + opts.hold_s, lambda time: load)
        lift = _phase("lift", np.zeros(6), worst, opts)
        phases.append(replace(lift, palm_rise_m=motion.rise_m, object_rise_m=float(data.xipos[body][2]) - z_start))
    final = slip()
    return SimulationResult(held=all(p.held for p in phases), squeeze_n=float(squeeze_n), load=load,
                            phases=tuple(phases), final_slip_m=final[0], final_rotation_rad=final[1],
                            min_contacts=contacts[0] if contacts[0] < 10**9 else 0, options=opts)


def _phase(name: str, wrench: np.ndarray, worst: list[float], opts: SimulationOptions) -> PhaseResult:
    held = worst[0] <= opts.slip_tolerance_m and worst[1] <= opts.rotation_tolerance_rad
    return PhaseResult(name=name, wrench=wrench, slip_m=worst[0], rotation_rad=worst[1], held=held)
