"""Can the arms hold it: the load analysis of one posture (:class:`LoadAnalysis`).

:func:`analyze_load` takes the robot, the (resolved) problem and a joint vector, and
answers with the contact model of :mod:`planner.load.contact` and the conic programs of
:mod:`planner.load.statics`:

1. the least squeeze that holds the load with every joint within its URDF effort limit
   (``squeeze_n``, the forces to command), its contact wrenches and joint torques: the
   verdict, and what the planner compares postures by;
2. if no such forces exist, the least squeeze that holds it ignoring the arms, whose
   torques name the joint that breaks its limit most (and whether the grasp holds the
   load at all);
3. what a report reads, :class:`LoadBounds`, computed when first read (a plan's search
   verifies many postures and keeps one; a warm re-plan reads none of it): the least
   squeeze ignoring the arms (``free_squeeze_n``: what the grasp itself needs; step 1's
   own where none of its torques is at a limit, since a convex program's optimum off a
   constraint is the optimum without it) and the largest mass the posture holds within
   the limits (``payload_kg``, same centre of mass, safety factor and disturbance; the
   internal forces chosen for it), with the joint that limits it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ..deferred import Deferred
from ..jsonable import plain_json
from ..threads import Background
from .contact import ContactModel, palm_contacts
from .statics import ContactForces, hold, load_wrench, max_payload, start_hold
from .torques import arm_statics

__all__ = ["DeferredBounds", "LoadAnalysis", "LoadBounds", "LoadStatus", "analyze_load", "analyze_posture",
           "start_analysis"]


class LoadStatus(StrEnum):
    """The verdict of a load analysis."""

    HOLDS = "holds"
    """Contact forces hold the load with every joint within its effort limit."""
    EXCEEDS_LIMITS = "exceeds joint limits"
    """The grasp could hold the load, but not within the arms' effort limits."""
    CANNOT_HOLD = "cannot hold"
    """No squeeze holds the load (the grasp does not resist it at all)."""


@dataclass(frozen=True)
class LoadBounds:
    """What a load analysis reports beyond its verdict and the forces to command.

    Attributes:
        free_squeeze_n: Per arm, the least squeeze without regard to the arms [N].
        payload_kg: The largest mass the posture holds within the limits [kg] (0 when even
            an empty grasp breaks one).
        payload_limiting_joint: The joint at its limit at ``payload_kg``.
    """

    free_squeeze_n: dict[str, float]
    payload_kg: float
    payload_limiting_joint: str

    def get(self) -> LoadBounds:
        """Itself (the interface of :class:`DeferredBounds`)."""
        return self


class DeferredBounds(Deferred[LoadBounds]):
    """:class:`LoadBounds` computed on the first :meth:`get` (once: a lock), by ``compute``
    (:class:`planner.deferred.Deferred`; ``get`` raises :class:`~planner.SolverError` where clarabel stopped one of
    the programs without a verdict, as :func:`analyze_load` raises for its own program; the next call tries again).

    A copy or a pickle (a plan sent to another process) holds the computed :class:`LoadBounds` (its ``compute``
    holds the palms' contact maps and the statics: computing it first sends less).
    """

    def __reduce__(self):
        b = self.get()
        return LoadBounds, (b.free_squeeze_n, b.payload_kg, b.payload_limiting_joint)


@dataclass(frozen=True)
class LoadAnalysis:
    """The squeeze, contact forces and joint torques of one posture holding one load.

    Attributes:
        status: The verdict (:class:`LoadStatus`).
        mass_kg: The object's mass [kg].
        safety_factor: The multiple of the load the contacts hold [1].
        com_world: (3,) its centre of mass, world frame [m].
        load: (6,) the load the contacts cancel, ``s (m g + d)`` at the centre of mass, world
            axes [N, N m].
        contact_radius_m: The contact radius ``a`` the model used [m] (the problem's).
        squeeze_n: Per arm, the palm's normal force [N] of the least squeeze that holds the
            load within the effort limits (or, when that is impossible, without them).
        wrenches: Per arm, the palm's wrench on the object about the palm centre, world axes
            ``(fx, fy, fz, mx, my, mz)`` [N, N m], of ``squeeze_n``'s forces.
        joint_torques: Joint name -> torque [N m] (force [N] for prismatic joints) holding them.
        effort_limits: Joint name -> the URDF effort limit (inf: none).
        limiting_joint: The joint with the largest ``|tau| / limit`` at this mass.
        max_effort_use: That ratio (<= 1 within limits).
        bounds: The free squeeze and the payload (:class:`LoadBounds`, or :class:`DeferredBounds`
            that computes them on first read); read them as :attr:`free_squeeze_n`,
            :attr:`payload_kg` and :attr:`payload_limiting_joint`.
        contact_model: The discretisation used.
    """

    status: LoadStatus
    mass_kg: float
    safety_factor: float
    com_world: np.ndarray
    load: np.ndarray
    contact_radius_m: float
    squeeze_n: dict[str, float]
    wrenches: dict[str, np.ndarray]
    joint_torques: dict[str, float]
    effort_limits: dict[str, float]
    limiting_joint: str
    max_effort_use: float
    bounds: LoadBounds | DeferredBounds = field(repr=False, compare=False)
    contact_model: ContactModel = field(default_factory=ContactModel)

    @property
    def free_squeeze_n(self) -> dict[str, float]:
        """Per arm, the least squeeze without regard to the arms [N] (:class:`LoadBounds`)."""
        return self.bounds.get().free_squeeze_n

    @property
    def payload_kg(self) -> float:
        """The largest mass this posture holds within the limits [kg] (:class:`LoadBounds`)."""
        return self.bounds.get().payload_kg

    @property
    def payload_limiting_joint(self) -> str:
        """The joint at its limit at :attr:`payload_kg`."""
        return self.bounds.get().payload_limiting_joint

    @property
    def within_limits(self) -> bool:
        """True when the load is held with every joint within its effort limit."""
        return self.status is LoadStatus.HOLDS

    @property
    def squeeze(self) -> float:
        """The squeeze [N]: the mean of the palms' normal forces (what ``palmgrasp simulate`` commands)."""
        values = list(self.squeeze_n.values())  # (in Python: numpy's mean cost 10 us, read ten times a warm re-plan)
        return float(sum(values) / len(values)) if values else float("nan")

    def effort_use(self) -> dict[str, float]:
        """Joint name -> ``|tau| / limit`` (0 for joints without a limit)."""
        return {n: abs(t) / self.effort_limits[n] for n, t in self.joint_torques.items()}

    def reason(self) -> str:
        """Why the load is not held within limits, for people ("" when it is)."""
        if self.status is LoadStatus.HOLDS:
            return ""
        if self.status is LoadStatus.CANNOT_HOLD:
            return f"no squeeze holds {self.mass_kg:g} kg in this grasp"
        return (f"{self.mass_kg:g} kg (x{self.safety_factor:g}) needs {100 * self.max_effort_use:.0f} % of "
                f"{self.limiting_joint}'s effort limit ({self.effort_limits[self.limiting_joint]:g}); this posture "
                f"holds at most {self.payload_kg:.3g} kg (limited by {self.payload_limiting_joint})")

    def label(self) -> str:
        """One short line for the viewer's label: mass, squeeze, payload."""
        return f"{self.mass_kg:g} kg: squeeze {self.squeeze:.0f} N, holds <= {self.payload_kg:.1f} kg"

    def summary_lines(self) -> list[str]:
        """The analysis as indented lines for :meth:`GraspPlan.summary`."""
        squeeze = ", ".join(f"{arm} {n:.1f} N" for arm, n in self.squeeze_n.items())
        free = ", ".join(f"{arm} {n:.1f} N" for arm, n in self.free_squeeze_n.items())
        lines = [f"  load               {self.mass_kg:g} kg x{self.safety_factor:g} at "
                 f"({', '.join(f'{v:.3f}' for v in self.com_world)}) m: {self.status}",
                 f"  squeeze            {squeeze or '-'} (grasp alone: {free or '-'})",
                 f"  joint effort       {100 * self.max_effort_use:.0f} % of the limit at {self.limiting_joint}",
                 f"  payload            {self.payload_kg:.3g} kg within the effort limits "
                 f"(limited by {self.payload_limiting_joint})"]
        return lines

    def to_dict(self) -> dict:
        """Plain JSON types (non-finite numbers become None)."""
        return {
            "status": str(self.status),
            "within_limits": self.within_limits,
            "mass_kg": self.mass_kg,
            "safety_factor": self.safety_factor,
            "com_world": self.com_world.tolist(),
            "load": self.load.tolist(),
            "contact_radius_m": self.contact_radius_m,
            "squeeze_n": dict(self.squeeze_n),
            "free_squeeze_n": dict(self.free_squeeze_n),
            "wrenches": {arm: w.tolist() for arm, w in self.wrenches.items()},
            "joint_torques": dict(self.joint_torques),
            "effort_limits": {k: plain_json(v) for k, v in self.effort_limits.items()},
            "effort_use": self.effort_use(),
            "limiting_joint": self.limiting_joint,
            "max_effort_use": self.max_effort_use,
            "payload_kg": plain_json(self.payload_kg),
            "payload_limiting_joint": self.payload_limiting_joint,
            "contact_model": {"rim_points": self.contact_model.rim_points,
                              "affine_pressure": self.contact_model.affine_pressure,
                              "friction_margin": self.contact_model.friction_margin},
        }


_LOAD_KEYS = ("status", "within_limits", "mass_kg", "safety_factor", "com_world", "load", "contact_radius_m",
              "squeeze_n", "free_squeeze_n", "wrenches", "joint_torques", "effort_limits", "effort_use",
              "limiting_joint", "max_effort_use", "payload_kg", "payload_limiting_joint", "contact_model")


def load_from_fields(fields) -> LoadAnalysis:
    """A :class:`LoadAnalysis` as :meth:`LoadAnalysis.to_dict` wrote it (``fields``: a
    :class:`planner.fields.Fields` reader of that table; ``within_limits`` and ``effort_use``
    are derived and only checked for presence by the key list).

    Raises:
        InputError: A key missing, unknown or malformed (named with its path).
    """
    fields.allowed(_LOAD_KEYS)

    def numbers(key: str, *, allow_none: bool = False) -> dict[str, float]:
        table = fields.table(key)
        return {k: (math.inf if allow_none and table.raw(k) is None else table.number(k)) for k in table}

    wrenches = fields.table("wrenches")
    model = fields.table("contact_model").allowed(("rim_points", "affine_pressure", "friction_margin"))
    payload = fields.raw("payload_kg")
    return LoadAnalysis(
        status=LoadStatus(fields.choice("status", [str(s) for s in LoadStatus])),
        mass_kg=fields.number("mass_kg", nonnegative=True),
        safety_factor=fields.number("safety_factor", within=(1.0, math.inf)),
        com_world=np.array(fields.vector("com_world", 3)),
        load=np.array(fields.vector("load", 6)),
        contact_radius_m=fields.number("contact_radius_m", positive=True),
        squeeze_n=numbers("squeeze_n"),
        wrenches={arm: np.array(wrenches.vector(arm, 6)) for arm in wrenches},
        joint_torques=numbers("joint_torques"), effort_limits=numbers("effort_limits", allow_none=True),
        limiting_joint=fields.string("limiting_joint", allow_empty=True),
        max_effort_use=fields.number("max_effort_use", nonnegative=True, allow_inf=True),
        bounds=LoadBounds(free_squeeze_n=numbers("free_squeeze_n"),
                          payload_kg=math.inf if payload is None else fields.number("payload_kg", nonnegative=True),
                          payload_limiting_joint=fields.string("payload_limiting_joint", allow_empty=True)),
        contact_model=ContactModel(rim_points=model.integer("rim_points", minimum=3),
                                   affine_pressure=model.boolean("affine_pressure"),
                                   friction_margin=model.number("friction_margin", within=(1.0, math.inf))))


def analyze_load(robot, problem, theta: np.ndarray, *, mass_kg: float | None = None,
                 model: ContactModel | None = None) -> LoadAnalysis:
    """The load analysis of ``robot`` at ``theta`` holding ``problem``'s object.

    Args:
        robot: The :class:`~planner.robot_model.RobotModel`.
        problem: The :class:`~planner.problem.GraspProblem` with its palm radius resolved
            (``problem.for_robot(robot)``; a plan's ``problem`` is): mu, contact radius,
            centre of mass, safety factor, disturbance.
        theta: The joint vector (the palms on their faces).
        mass_kg: The mass [kg]; default ``problem.mass_kg`` (0 if that is None: the payload
            and the arms' own load only).
        model: The contact discretisation (default :class:`ContactModel`).

    Returns:
        The analysis; its :class:`LoadBounds` (the free squeeze and the payload) are solved when first read.

    Raises:
        InputError: The problem's palm radius is not resolved.
        SolverError: clarabel stopped its program without a verdict (an infeasible load is a verdict).
    """
    return analyze_posture(robot, problem, theta, robot.palm_poses(theta), mass_kg=mass_kg, model=model)


def analyze_posture(robot, problem, theta: np.ndarray, palm_poses: Mapping[str, np.ndarray], *,
                    mass_kg: float | None = None, model: ContactModel | None = None) -> LoadAnalysis:
    """:func:`analyze_load` with the palm poses of ``theta`` already computed (``robot.palm_poses(theta)``)."""
    return start_analysis(robot, problem, theta, palm_poses, mass_kg=mass_kg, model=model)()


def start_analysis(robot, problem, theta: np.ndarray, palm_poses: Mapping[str, np.ndarray], *,
                   mass_kg: float | None = None, model: ContactModel | None = None,
                   worker: Background | None = None) -> Callable[[], LoadAnalysis]:
    """:func:`analyze_posture` in two steps: its torque-limited least squeeze's posture now, solved beside the
    caller where ``worker`` is given (in the solver process, else in ``worker``:
    :func:`~planner.load.statics.start_hold`); returns the call that gives the analysis (the verification's,
    :func:`planner.load.selection.start_carry_check`)."""
    model = model or _DEFAULT_MODEL
    mass = float(problem.mass_kg or 0.0) if mass_kg is None else float(mass_kg)
    a = problem.contact_radius_m
    palms = {arm: palm_contacts(palm_poses[arm], a, problem.mu, model) for arm in robot.arms}
    statics = arm_statics(robot, theta)
    gravity = np.asarray(robot.model.gravity.linear, dtype=float)
    com = problem.com_world
    dist = None if problem.disturbance_wrench is None else np.asarray(problem.disturbance_wrench)
    load = load_wrench(mass, gravity, dist, problem.safety_factor)
    pending = start_hold(palms, com, load, statics, mass_kg=mass, worker=worker)

    def result() -> LoadAnalysis:
        limited = pending()
        free = None  # the least squeeze without the limits: solved only where it is needed
        if limited.feasible:
            status, chosen = LoadStatus.HOLDS, limited
            tau = statics.torques(limited.wrenches) if limited.joint_torques is None else limited.joint_torques
            use = statics.use(tau)
            if use.max() < 1.0 - _AT_LIMIT:
                free = limited  # no torque at its limit: the optimum without the limits too (module docstring)
        else:
            free = hold(palms, com, load, mass_kg=mass)
            status = LoadStatus.EXCEEDS_LIMITS if free.feasible else LoadStatus.CANNOT_HOLD
            chosen = free
            tau = statics.torques(chosen.wrenches) if chosen.feasible else statics.gravity
            use = statics.use(tau)
        names = statics.joint_names
        k = _most_used(use)
        bounds = DeferredBounds(functools.partial(_bounds, palms, com, load, mass, free, statics, gravity, dist,
                                                  problem.safety_factor))
        return LoadAnalysis(
            status=status, mass_kg=mass, safety_factor=problem.safety_factor, com_world=com, load=load,
            contact_radius_m=a, squeeze_n=dict(chosen.squeeze_n),
            wrenches={arm: w.copy() for arm, w in chosen.wrenches.items()},
            joint_torques=dict(zip(names, tau.tolist(), strict=True)),
            effort_limits=dict(zip(names, statics.effort.tolist(), strict=True)),
            limiting_joint=names[k], max_effort_use=float(use[k]), bounds=bounds, contact_model=model)

    return result


_DEFAULT_MODEL = ContactModel()  # (frozen, so shared: validating a new one took 24 us per analysis, a one-off profile)

_AT_LIMIT = 1e-6
"""A joint whose torque comes within this fraction of its limit counts as at it (the interior-point
solution of a program with an active limit lies within clarabel's tolerance of it)."""


def _bounds(palms, com, load, mass: float, free: ContactForces | None, statics, gravity, dist,
            safety_factor: float) -> LoadBounds:
    """The :class:`LoadBounds` of :func:`analyze_load`'s posture: ``free``, the least squeeze without the
    limits if it is known already (else solved), and the payload's program."""
    if free is None:
        free = hold(palms, com, load, mass_kg=mass)
    best = max_payload(palms, com, statics, gravity, dist, safety_factor)
    return LoadBounds(free_squeeze_n=dict(free.squeeze_n), payload_kg=best.mass_kg if best.feasible else 0.0,
                      payload_limiting_joint=_payload_joint(statics, best, statics.joint_names))


def _most_used(use: np.ndarray) -> int:
    """Index of the joint the analysis names as most used: the first in the joint vector whose use is within
    :data:`_AT_LIMIT` (relative) of the largest. A symmetric posture loads its mirrored joints alike, and several
    joints sit at their limits at the payload; which of them comes out a rounding error ahead depends on how the
    solver's program is written, not on the robot."""
    return int(np.argmax(use >= use.max() * (1.0 - _AT_LIMIT)))  # (the first True: the largest is one)


def _payload_joint(statics, best: ContactForces, names: tuple[str, ...]) -> str:
    """The joint at its limit at the payload (or, if even no load fits, the one the arms' weight breaks most)."""
    tau = statics.torques(best.wrenches) if best.feasible else statics.gravity
    return names[_most_used(statics.use(tau))]
