"""Independent verification of a whole pick, from its joint trajectories alone.

:func:`verify_pick` takes the stages' trajectories, the problem, the faces and the pick's
parameters, and recomputes everything with pinocchio's numeric forward kinematics and
coal (nothing the planner computed is trusted). Each trajectory is the cubic Hermite
curve through its points (what a controller executes, :mod:`planner.pick.trajectory`);
it is checked at *dense samples*: within each segment, as many as it takes for every
joint to move at most :attr:`PickTolerances.joint_step_rad` and each palm at most
:attr:`PickTolerances.palm_step_m` between two samples. Every stage gets:

- ``joint_names``: the robot's joints, in its order;
- ``continuity``: it starts where the stage before ended (or at the start posture), at rest,
  and ends at rest;
- ``joint_limits``: every sample within the position limits;
- ``velocity_limits``, ``acceleration_limits``: the exact largest joint speed of every
  segment (the vertex of its quadratic velocity) and its accelerations (linear in time, so
  largest at the segment's ends) within the limits;
- ``collisions``: every sample clear (:meth:`planner.pick.collisions.PickCollisions.contacts`:
  the project's collision checker, plus the palms against the box in the reach and the
  carried box against the table and the obstacles);
- ``swept``: between every two consecutive samples the motion proven clear by the step
  bound (:meth:`planner.pick.collisions.PickCollisions.certify`; a stretch it cannot prove
  is halved, and its midpoint checked, up to ``MAX_SPLITS`` times);

and, by stage:

- approach: each palm straight along its normal onto its face (``on_line``: its centre
  within :attr:`PickTolerances.pose_m` of the line through its final centre along its
  normal, its orientation that of the end within :attr:`PickTolerances.pose_rad`), never past
  the face, both palms the same distance from their faces at every sample
  (``simultaneous``), from a standoff in [min_standoff, standoff] (``standoff``); its end
  posture passes the grasp verification (``contact``: :func:`planner.verification.verify_grasp`,
  palms on the faces, exact margin > 0, collisions);
- squeeze: the palms straight on along their normals, simultaneously, ``squeeze_m`` deep at
  the end (``squeeze``), never deeper;
- lift, hold, place: the box carried: its pose is that of the first palm times the
  palm-to-box pose at the start of the lift, the second palm's pose relative to it
  constant (``palm_to_box``), the box only translated straight up, from 0 to ``lift_m``
  (``box_turn``, ``box_drift``, ``box_height``; the lift ends at ``lift_m``, the place back at
  0), and the exact closure margin of the contacts > 0 at every sample (``margin``: each
  palm's pose moved back by the squeeze onto its face, where its compliant surface touches
  the box; the squeezed pose itself is the controller's target ``squeeze_m`` inside the face);
- retreat: the palms straight back along their normals, simultaneously, out to the standoff.

A stage passes when all its checks pass; the pick verifies when every stage does.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.margin import closure_margin
from ..verification import Check, VerificationReport, verify_grasp
from .collisions import MAX_SPLITS, RESTING_M, Carried, PickCollisions, palm_poses
from .stages import PickParameters, Stage, shifted
from .trajectory import JointTrajectory, hermite, segment_speed_bound

if TYPE_CHECKING:
    from ..problem import GraspProblem
    from ..robot_model import RobotModel


@dataclass(frozen=True)
class PickTolerances:
    """Tolerances and sampling of the pick verification.

    Attributes:
        palm_step_m: Largest palm travel between two samples [m].
        joint_step_rad: Largest joint motion between two samples [rad] / [m].
        pose_m: Palm positions on their lines and relative to the box [m].
        pose_rad: Palm and box orientations [rad].
        joint_rad: Joint position limits, and continuity between stages [rad] / [m].
        limit_ratio: Accepted ratio of a joint speed or acceleration to its limit.
    """

    palm_step_m: float = 0.01
    joint_step_rad: float = 0.02
    pose_m: float = 1e-6
    pose_rad: float = 1e-6
    joint_rad: float = 1e-9
    limit_ratio: float = 1.0 + 1e-9


@dataclass(frozen=True)
class StageReport:
    """The verification of one stage.

    Attributes:
        stage: The stage.
        checks: Every check, in a fixed order.
        samples: How many postures were checked (dense samples and the midpoints of split stretches).
    """

    stage: Stage
    checks: tuple[Check, ...]
    samples: int

    @property
    def failures(self) -> tuple[Check, ...]:
        """The checks that failed, in order."""
        return tuple(c for c in self.checks if not c.passed)

    @property
    def passed(self) -> bool:
        """No check failed."""
        return not self.failures

    @property
    def reason(self) -> str:
        """The failed checks, for people ("" when it passed)."""
        return "; ".join(f"{c.name}: {c.detail}" for c in self.failures)

    def check(self, name: str) -> Check:
        """The check called ``name`` (KeyError if there is none)."""
        found = {c.name: c for c in self.checks}
        if name not in found:
            raise KeyError(name)
        return found[name]

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"stage": str(self.stage), "passed": self.passed, "samples": self.samples,
                "checks": [c.to_dict() for c in self.checks]}


@dataclass(frozen=True)
class PickVerification:
    """The verification of a whole pick.

    Attributes:
        stages: One report per stage, in order.
        contact: The grasp verification of the contact posture (the approach's end), if reached.
    """

    stages: tuple[StageReport, ...]
    contact: VerificationReport | None

    @property
    def passed(self) -> bool:
        """Every stage passed."""
        return bool(self.stages) and all(s.passed for s in self.stages)

    @property
    def first_failure(self) -> StageReport | None:
        """The first stage that failed, if any."""
        return next((s for s in self.stages if not s.passed), None)


class _Stage:
    """Collects one stage's checks."""

    def __init__(self, stage: Stage) -> None:
        self.stage, self.checks, self.samples = stage, [], 0

    def add(self, name: str, value: float | str, tolerance: float | None, passed: bool, detail: str) -> None:
        self.checks.append(Check(name, value if isinstance(value, str) else float(value), tolerance, bool(passed),
                                 detail))

    def worst(self, name: str, values: list[tuple[float, str]], tolerance: float, what: str) -> None:
        """A check passed when the largest of ``values`` (value, where) is within ``tolerance``."""
        value, where = max(values, key=lambda v: v[0]) if values else (0.0, "")
        self.add(name, value, tolerance, value <= tolerance, f"{what}: largest {value:.3g} (tolerance "
                                                             f"{tolerance:g}){', ' + where if where else ''}")

    def report(self) -> StageReport:
        return StageReport(self.stage, tuple(self.checks), self.samples)


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))


def _segment_bound(q0, v0, q1, v1, dt, ua: float, ub: float) -> np.ndarray:
    """(nv,) how far each joint can travel over the fraction [ua, ub] of a Hermite segment (exact speed bound)."""
    # v(u) = A u^2 + B u + v0 per joint: its extremum on [ua, ub] is at an end or at the vertex.
    m0, m1 = dt * v0, dt * v1
    A = (6 * q0 + 3 * m0 - 6 * q1 + 3 * m1) / dt
    B = (-6 * q0 - 4 * m0 + 6 * q1 - 2 * m1) / dt
    peak = np.maximum(np.abs(A * ua * ua + B * ua + v0), np.abs(A * ub * ub + B * ub + v0))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(A != 0.0, -B / (2 * A), -1.0)
    inside = (u > ua) & (u < ub)
    peak = np.where(inside, np.maximum(peak, np.abs(A * u * u + B * u + v0)), peak)
    return peak * dt * (ub - ua)


class _Samples:
    """Where a trajectory is checked, as ``(segment, u)`` places along it.

    *Candidates* are every point and, within each segment, enough places for a joint to
    move at most a joint step between two of them; the palm kinematics are checked at all
    of them (forward kinematics only). *Samples* are the candidates picked greedily so that
    between two consecutive samples no joint can travel more than the joint step (the sum
    of the exact travel bounds of the candidate intervals) and no palm more than the palm
    step (the sum of the chords between candidates): the postures whose collisions are
    checked, and the stretches whose motion is proven clear.
    """

    def __init__(self, robot: RobotModel, trajectory: JointTrajectory, tol: PickTolerances) -> None:
        self.robot, self.trajectory = robot, trajectory
        if len(trajectory) == 1:
            self.candidates, self.samples = [(0, 0.0)], [0]
            self.q, self.travels = trajectory.positions.copy(), np.zeros((0, robot.nv))
            self.times = np.zeros(1)
            self.poses = [robot.palm_poses(self.q[0])]
            return
        places, travels = [], []
        for i in range(len(trajectory) - 1):
            segment = trajectory.segment(i)
            whole = _segment_bound(*segment, 0.0, 1.0)
            m = max(1, int(np.ceil(np.max(whole) / tol.joint_step_rad)))
            u = np.linspace(0.0, 1.0, m + 1)
            for ua, ub in itertools.pairwise(u):
                places.append((i, float(ua)))
                travels.append(_segment_bound(*segment, ua, ub))
        places.append((len(trajectory) - 2, 1.0))
        self.candidates = places
        segments = np.array([c[0] for c in places])
        fractions = np.array([c[1] for c in places])
        self.q = np.empty((len(places), robot.nv))
        data = robot.model.createData()
        self.times = np.empty(len(places))
        for i in np.unique(segments):  # every candidate of a segment at once
            rows = segments == i
            q0, v0, q1, v1, dt = trajectory.segment(int(i))
            self.q[rows] = hermite(q0, v0, q1, v1, dt, fractions[rows])[0]
            self.times[rows] = trajectory.times_s[i] + fractions[rows] * dt
        self.poses = [palm_poses(robot, data, x) for x in self.q]
        centres = np.array([[T[:3, 3] for T in poses.values()] for poses in self.poses])
        chords = np.max(np.linalg.norm(np.diff(centres, axis=0), axis=2), axis=1)
        self.travels = np.array(travels)
        samples, joint, palm = [0], np.zeros(robot.nv), 0.0
        for k in range(len(places) - 1):  # interval k goes from candidate k to k + 1
            joint, palm = joint + self.travels[k], palm + chords[k]
            if (np.max(joint) > tol.joint_step_rad or palm > tol.palm_step_m) and samples[-1] != k:
                samples.append(k)
                joint, palm = self.travels[k].copy(), chords[k]
        if samples[-1] != len(places) - 1:
            samples.append(len(places) - 1)
        self.samples = samples

    def at(self, segment: int, u: float) -> tuple[float, np.ndarray]:
        """``(t, q)`` at fraction ``u`` of ``segment``."""
        traj = self.trajectory
        if len(traj) == 1:
            return 0.0, traj.positions[0]
        q0, v0, q1, v1, dt = traj.segment(segment)
        q, _, _ = hermite(q0, v0, q1, v1, dt, np.array([u]))
        return float(traj.times_s[segment] + u * dt), q[0]

    def time(self, k: int) -> float:
        """Time [s] of candidate ``k``."""
        return float(self.times[k])

    def travel(self, a: int, b: int) -> np.ndarray:
        """(nv,) joint travel bound from candidate ``a`` to candidate ``b`` (b > a)."""
        return self.travels[a:b].sum(axis=0)

    def half(self, k: int) -> tuple[tuple[int, float], np.ndarray, np.ndarray]:
        """The middle of candidate interval ``k``: its place, and the travel bounds of the two halves."""
        (segment, ua), (_, ub) = self.candidates[k], self.candidates[k + 1]
        ub = 1.0 if self.candidates[k + 1][0] != segment else ub
        um = 0.5 * (ua + ub)
        seg = self.trajectory.segment(segment)
        return (segment, um), _segment_bound(*seg, ua, um), _segment_bound(*seg, um, ub)


class PickVerifier:
    """Verifies the stages of one pick in order (:func:`verify_pick` runs it over all of them).

    Each stage is verified from its trajectory and what the stages before it showed (where
    the pick was, the contact poses, the palm-to-box poses of the carried box), all
    recomputed from their trajectories. The planner uses it stage by stage: a stage may be
    verified with ``commit=False`` first and again with another trajectory.

    Args:
        robot, problem, faces, params, collisions, q_start, tolerances: As for :func:`verify_pick`.
    """

    def __init__(self, robot: RobotModel, problem: GraspProblem, faces: Mapping[str, str], params: PickParameters,
                 collisions: PickCollisions, *, q_start: np.ndarray | None = None,
                 tolerances: PickTolerances | None = None) -> None:
        self.robot, self.problem, self.faces, self.params = robot, problem, dict(faces), params
        self.collisions, self.tol = collisions, tolerances or PickTolerances()
        self.state = _State(previous_end=None if q_start is None else np.asarray(q_start, dtype=float))
        self.reports: list[StageReport] = []
        self._pending: tuple[StageReport, _State] | None = None

    def verify(self, stage: Stage, trajectory: JointTrajectory, *, commit: bool = True) -> StageReport:
        """Verify one stage; committed, it is part of the pick and the next stage starts from it
        (``commit=False``: :meth:`commit` may still take it)."""
        state = dataclasses.replace(self.state)
        check = _Stage(stage)
        _verify_stage(self, stage, trajectory, check, state)
        report = check.report()
        state.previous_end = trajectory.end
        self._pending = (report, state)
        if commit:
            self.commit()
        return report

    def commit(self) -> None:
        """Make the stage verified last part of the pick."""
        report, state = self._pending
        self.state, self._pending = state, None
        self.reports.append(report)

    def result(self) -> PickVerification:
        """The verification of the stages committed so far."""
        return PickVerification(tuple(self.reports), self.state.contact_report)


def verify_pick(robot: RobotModel, problem: GraspProblem, faces: Mapping[str, str], params: PickParameters,
                stages: Sequence[tuple[Stage, JointTrajectory]], collisions: PickCollisions, *,
                q_start: np.ndarray | None = None, tolerances: PickTolerances | None = None) -> PickVerification:
    """Verify the pick made of ``stages`` (see the module docstring).

    Args:
        robot: The robot model.
        problem: The problem (box, mu, palm radius, inset, table, obstacles).
        faces: The face each arm's palm must end the approach on.
        params: The pick's standoff, squeeze and lift.
        stages: The stages in order, each with its trajectory.
        collisions: The robot's pick collision queries.
        q_start: Where the first stage must start (None: anywhere).
        tolerances: Tolerances and sampling (defaults: :class:`PickTolerances`).
    """
    verifier = PickVerifier(robot, problem, faces, params, collisions, q_start=q_start, tolerances=tolerances)
    for stage, trajectory in stages:
        verifier.verify(stage, trajectory)
    return verifier.result()


@dataclass
class _State:
    """What later stages need from earlier ones (all recomputed from the trajectories)."""

    previous_end: np.ndarray | None
    contact: dict[str, np.ndarray] | None = None     # palm poses at the approach's end
    standoff: float | None = None                     # the approach's standoff
    T_palm_box: dict[str, np.ndarray] | None = None   # from the lift's start
    resting: bool = False
    contact_report: VerificationReport | None = None


def _verify_stage(v: PickVerifier, stage: Stage, trajectory: JointTrajectory, check: _Stage, state: _State) -> None:
    robot, problem, params, tol, collisions = v.robot, v.problem, v.params, v.tol, v.collisions
    arms = robot.arms
    names_ok = trajectory.joint_names == robot.joint_names
    check.add("joint_names", 0.0 if names_ok else 1.0, 0.0, names_ok,
              "the robot's joints in its order" if names_ok else
              f"expected {list(robot.joint_names)}, got {list(trajectory.joint_names)}")
    if not names_ok:
        return
    jump = 0.0 if state.previous_end is None else float(np.max(np.abs(trajectory.start - state.previous_end)))
    rest = float(max(np.max(np.abs(trajectory.velocities[0])), np.max(np.abs(trajectory.velocities[-1]))))
    check.add("continuity", max(jump, rest), tol.joint_rad, jump <= tol.joint_rad and rest <= tol.joint_rad,
              f"starts {jump:.3g} rad from where the pick was, starts and ends at rest (largest end speed "
              f"{rest:.3g})")
    _limits(robot, trajectory, tol, check)

    places = _Samples(robot, trajectory, tol)
    poses0, poses1 = robot.palm_poses(trajectory.start), robot.palm_poses(trajectory.end)
    if stage is Stage.LIFT:
        state.T_palm_box = {arm: np.linalg.inv(poses0[arm]) @ problem.box.pose for arm in arms}
        table = problem.obstacles.table_height_m
        state.resting = table is not None and problem.box.lowest_z - table <= RESTING_M
    carried = Carried(state.T_palm_box, state.resting) if stage.carries_box and state.T_palm_box else None
    reach = stage is Stage.REACH
    drift = tol.pose_m + tol.pose_rad * float(np.linalg.norm(problem.box.size))  # the box's drift from the palms
    scene = collisions.scene(problem, carried=carried, palms_vs_box=reach, drift_m=drift)

    def box_at(poses: dict) -> np.ndarray | None:
        return poses[arms[0]] @ carried.T_palm_box[arms[0]] if carried is not None else None

    kin: dict[str, list[tuple[float, str]]] = {}
    sampled = set(places.samples)
    for k, (q, poses) in enumerate(zip(places.q, places.poses, strict=True)):  # the kinematics at every candidate
        t = places.time(k)
        kin.setdefault("joint_limits", []).append((float(np.max(np.maximum(robot.lower - q, q - robot.upper))),
                                                   f"t = {t:.3f} s"))
        _kinematics(stage, t, poses, poses0, poses1, box_at(poses), problem, params, state, kin, margin=k in sampled)

    contacts: list[str] = []
    unproven: list[str] = []

    index = {c: k for k, c in enumerate(places.candidates)}

    def posture(place: tuple[int, float]):
        k = index.get(place)
        t, q = (places.time(k), places.q[k]) if k is not None else places.at(*place)
        poses = robot.palm_poses(q)
        found = collisions.contacts(q, problem, box_pose=box_at(poses), palms_vs_box=reach, palm_poses=poses)
        if found:
            contacts.append(f"t = {t:.3f} s: {', '.join(found)}")
        check.samples += 1
        return collisions.snapshot(scene, q)

    def prove(a, b, travel: np.ndarray, depth: int) -> None:
        """a, b: (place, candidate index or None, snapshot); the stretch between them proven, or halved."""
        ok, why = collisions.certify(scene, a[2], b[2], travel)
        if ok or contacts:
            return
        if depth < MAX_SPLITS and a[1] is not None and b[1] is not None and b[1] - a[1] > 1:
            m = (a[1] + b[1]) // 2  # a candidate in between
            mid = (places.candidates[m], m, posture(places.candidates[m]))
            prove(a, mid, places.travel(a[1], m), depth + 1)
            prove(mid, b, places.travel(m, b[1]), depth + 1)
        elif depth < MAX_SPLITS and a[1] is not None and b[1] == a[1] + 1:  # inside one candidate interval
            place, first, second = places.half(a[1])
            mid = (place, None, posture(place))
            prove((a[0], None, a[2]), mid, first, depth + 1, )
            prove(mid, (b[0], None, b[2]), second, depth + 1)
        elif depth < MAX_SPLITS and a[1] is None and b[1] is None:
            (segment, ua), (_, ub) = a[0], b[0]
            ub = 1.0 if b[0][0] != segment else ub
            um = 0.5 * (ua + ub)
            seg = trajectory.segment(segment)
            mid = ((segment, um), None, posture((segment, um)))
            prove(a, mid, _segment_bound(*seg, ua, um), depth + 1)
            prove(mid, b, _segment_bound(*seg, um, ub), depth + 1)
        else:
            ta, tb = places.at(*a[0])[0], places.at(*b[0])[0]
            unproven.append(f"t = {ta:.4f} to {tb:.4f} s: {why}")

    previous = None
    for k in places.samples:
        current = (places.candidates[k], k, posture(places.candidates[k]))
        if previous is not None and not contacts:
            prove(previous, current, places.travel(previous[1], k), 0)
        previous = current
    check.add("collisions", float(len(contacts)), 0.0, not contacts,
              "every sample clear" if not contacts else f"{len(contacts)} sample(s) touch: {contacts[0]}")
    check.add("swept", float(len(unproven)), 0.0, not unproven and not contacts,
              "every stretch between samples proven clear by the step bound" if not unproven and not contacts
              else ("not tried: a sample collides" if contacts else f"{len(unproven)} stretch(es) not proven: "
                                                                      f"{unproven[0]}"))
    _stage_checks(robot, problem, v.faces, params, stage, trajectory, poses0, poses1, collisions, tol, check, kin,
                  state)


def _limits(robot: RobotModel, trajectory: JointTrajectory, tol: PickTolerances, check: _Stage) -> None:
    speed, accel = 0.0, 0.0
    vlim, alim = robot.velocity_limits, robot.acceleration_limits
    where_v = where_a = ""
    for k in range(len(trajectory) - 1):
        q0, v0, q1, v1, dt = trajectory.segment(k)
        peak = segment_speed_bound(q0, v0, q1, v1, dt) / vlim
        _, _, a = hermite(q0, v0, q1, v1, dt, np.array([0.0, 1.0]))
        ratio = np.max(np.abs(a), axis=0) / alim
        if peak.max() > speed:
            speed, where_v = float(peak.max()), f"joint {robot.joint_names[int(np.argmax(peak))]}, segment {k}"
        if ratio.max() > accel:
            accel, where_a = float(ratio.max()), f"joint {robot.joint_names[int(np.argmax(ratio))]}, segment {k}"
    check.add("velocity_limits", speed, tol.limit_ratio, speed <= tol.limit_ratio,
              f"largest joint speed / its URDF limit {speed:.4f}{' at ' + where_v if where_v else ''}")
    check.add("acceleration_limits", accel, tol.limit_ratio, accel <= tol.limit_ratio,
              f"largest joint acceleration / its setup limit {accel:.4f}{' at ' + where_a if where_a else ''}")


def _kinematics(stage: Stage, t: float, poses: dict, poses0: dict, poses1: dict, box_pose: np.ndarray | None,
                problem: GraspProblem, params: PickParameters, state: _State, kin: dict[str, list[tuple[float, str]]],
                *, margin: bool) -> None:
    """The stage's palm and box relations at one sample, as (error, where) per check name."""
    def note(name: str, value: float, what: str = "") -> None:
        kin.setdefault(name, []).append((float(value), f"t = {t:.3f} s{what}"))

    if stage in (Stage.APPROACH, Stage.SQUEEZE, Stage.RETREAT):
        # The line: through the palm's pose at the contact (approach: its end; squeeze: its start).
        ref = poses1 if stage is Stage.APPROACH else (poses0 if stage is Stage.SQUEEZE else state.contact)
        if ref is None:
            return
        along = {}
        for arm, T in poses.items():
            R = ref[arm]
            d = T[:3, 3] - R[:3, 3]
            n = R[:3, 2]
            note("on_line", max(float(np.linalg.norm(d - (d @ n) * n)), 0.0), f", {arm} palm off its line [m]")
            note("orientation", _rotation_angle(R[:3, :3].T @ T[:3, :3]), f", {arm} palm turned [rad]")
            along[arm] = float(d @ n)  # > 0: pressed in past the reference
        a, b = along.values()
        note("simultaneous", abs(a - b), " [m]")
        if stage is Stage.APPROACH:
            note("past_face", max(a, b), " [m]")
        elif stage is Stage.SQUEEZE:
            note("past_squeeze", max(a, b) - params.squeeze_m, " [m]")
            note("backwards", -min(a, b), " [m]")
        else:
            note("past_squeeze", max(a, b) - params.squeeze_m, " [m]")
            note("past_standoff", -min(a, b) - (state.standoff or 0.0), " [m]")
    if stage.carries_box and box_pose is not None:
        first, second = list(poses)
        T2 = poses[second] @ state.T_palm_box[second]
        note("palm_to_box", float(np.linalg.norm(T2[:3, 3] - box_pose[:3, 3])), " (position) [m]")
        note("palm_to_box_rad", _rotation_angle(T2[:3, :3].T @ box_pose[:3, :3]), " (orientation) [rad]")
        B0 = problem.box.pose
        note("box_turn", _rotation_angle(B0[:3, :3].T @ box_pose[:3, :3]), " [rad]")
        rise = box_pose[:3, 3] - B0[:3, 3]
        note("box_drift", float(np.linalg.norm(rise[:2])), " horizontal [m]")
        note("box_height", max(-rise[2], rise[2] - params.lift_m), " outside [0, lift] [m]")
        if margin:  # of the contacts: each palm's pose moved back by the squeeze, onto its face
            contact = [shifted(poses[arm], -params.squeeze_m * poses[arm][:3, 2]) for arm in (first, second)]
            note("margin", -closure_margin(*contact, problem.palm_radius, problem.mu),
                 " (minus the exact closure margin of the contacts) [m]")


def _stage_checks(robot: RobotModel, problem: GraspProblem, faces: Mapping[str, str], params: PickParameters,
                  stage: Stage, trajectory: JointTrajectory, poses0: dict, poses1: dict, collisions: PickCollisions,
                  tol: PickTolerances, check: _Stage, kin: dict[str, list[tuple[float, str]]], state: _State) -> None:
    pose_checks = {"joint_limits": (tol.joint_rad, "excursion beyond a joint position limit at the samples [rad]"),
                   "on_line": (tol.pose_m, "palm centre off the line along its normal [m]"),
                   "orientation": (tol.pose_rad, "palm orientation changed [rad]"),
                   "simultaneous": (tol.pose_m, "difference of the two palms' distances from their faces [m]"),
                   "past_face": (tol.pose_m, "palm past its face before the end [m]"),
                   "past_squeeze": (tol.pose_m, "palm deeper than the squeeze [m]"),
                   "backwards": (tol.pose_m, "palm moving back out [m]"),
                   "past_standoff": (tol.pose_m, "palm further back than the standoff [m]"),
                   "palm_to_box": (tol.pose_m, "second palm's position relative to the box changed [m]"),
                   "palm_to_box_rad": (tol.pose_rad, "second palm's orientation relative to the box changed [rad]"),
                   "box_turn": (tol.pose_rad, "box turned [rad]"),
                   "box_drift": (tol.pose_m, "box moved sideways [m]"),
                   "box_height": (tol.pose_m, "box below its start or above the lift [m]")}
    for name, (limit, what) in pose_checks.items():
        if name in kin:
            check.worst(name, kin[name], limit, what)
    if "margin" in kin:
        worst, where = max(kin["margin"], key=lambda v: v[0])
        check.add("margin", -worst, 0.0, worst < 0.0,
                  f"smallest exact closure margin of the palms at the samples {-worst:.4g} m ({where}); > 0 holds")
    # Stage ends.
    if stage is Stage.APPROACH:
        c1, c0 = poses1, poses0
        back = [float((c1[a][:3, 3] - c0[a][:3, 3]) @ c1[a][:3, 2]) for a in robot.arms]
        sd = min(back)
        ok = params.min_standoff_m - tol.pose_m <= sd and max(back) <= params.standoff_m + tol.pose_m
        check.add("standoff", sd, params.min_standoff_m, ok,
                  f"the palms start {100 * min(back):.2f} and {100 * max(back):.2f} cm back from their faces "
                  f"(allowed: {100 * params.min_standoff_m:.1f} to {100 * params.standoff_m:.1f} cm)")
        report = verify_grasp(robot, problem, faces, trajectory.end, "pick contact", True, collisions.checker)
        failed = ", ".join(f"{c.name} ({c.detail})" for c in report.failures if c.name != "solver")
        check.add("contact", report.margin, 0.0, report.passed,
                  f"the grasp verification at the approach's end: exact margin {report.margin:.4g} m"
                  + (f"; failed: {failed}" if failed else ", every check passed"))
        state.contact, state.standoff, state.contact_report = poses1, sd, report
    elif stage is Stage.SQUEEZE:
        depth = [float((poses1[a][:3, 3] - poses0[a][:3, 3]) @ poses0[a][:3, 2]) for a in robot.arms]
        err = max(abs(d - params.squeeze_m) for d in depth)
        check.add("squeeze", err, tol.pose_m, err <= tol.pose_m,
                  f"the palms pressed {1000 * depth[0]:.3f} and {1000 * depth[1]:.3f} mm past their faces "
                  f"(squeeze {1000 * params.squeeze_m:.3f} mm)")
    elif stage in (Stage.LIFT, Stage.PLACE):
        target = params.lift_m if stage is Stage.LIFT else 0.0
        start = params.lift_m - target
        rise = [float(poses1[a][2, 3] - poses0[a][2, 3]) for a in robot.arms]
        err = max(abs(r - (target - start)) for r in rise)
        check.add("lift", err, tol.pose_m, err <= tol.pose_m,
                  f"the palms rose {100 * rise[0]:.3f} and {100 * rise[1]:.3f} cm "
                  f"(expected {100 * (target - start):+.3f} cm)")
