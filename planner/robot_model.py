"""Pinocchio models of the two-arm robot setups, with a palm frame and palm disk per arm.

:func:`load_robot` turns a :class:`~planner.robot_setup.RobotSetup` into a
:class:`RobotModel`:

1. each URDF copy is parsed by pinocchio (model + collision geometry, + visual geometry
   on request; ``package://`` meshes resolve through example-robot-data's data folder);
2. the names in the setup are checked against the URDF (unknown joints and frames are
   reported with candidates), and every movable joint must be an arm joint or locked;
3. in a two-copy setup every joint, frame and geometry name gets the arm's prefix, and
   the copies are appended to one model, each at its base placement in the world;
4. the model is reduced to the arm joints (``pin.buildReducedModel``, the other joints
   fixed at their locked values), so the joint vector holds exactly the planner's
   variables: ``model.joints[1:]`` are both arms' joints in pinocchio's depth-first order;
5. a frame ``"<arm>_palm"`` (``OP_FRAME``) is added on each palm's parent frame with the
   mount transform, the links the palm replaces leave the geometry models, and the palm
   disk joins them: a ``coal.Cylinder`` of the palm's radius and thickness whose contact
   face is the palm frame's ``z = 0`` plane, body behind it (``z`` in ``[-thickness, 0]``);
6. what each copy's URDF tree and SRDF say about self-collision pairs is kept
   (:mod:`planner.collision_pairs`), read on the copy's own model before step 3.

Joint vector ``theta``: one coordinate per DOF (length ``model.nv``, ordered by
``idx_v``) -- an angle [rad] for revolute joints, continuous ones included, or a
displacement [m] for prismatic joints; :meth:`RobotModel.configuration` converts it to
pinocchio's ``q`` (see :mod:`planner.kinematics`). World frame = the setup's world
(for a one-URDF setup, the URDF root link placed at ``base``).
"""

from __future__ import annotations

import difflib
import functools
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import coal
import numpy as np
import pinocchio as pin

from .collision_pairs import CollisionPairs, PairRules, collision_pairs, copy_rules, merge_rules
from .data import data_dir
from .exceptions import InputError, RobotError
from .kinematics import build_frame_kinematics, configuration_map, joint_motion, supported_joint_types
from .native_output import captured_stderr
from .robot_setup import (
    ArmSetup,
    RobotSetup,
    UrdfSource,
    example_robot_data_dir,
    load_setup,
    resolve_setup_file,
)
from .validation import as_vector, describe, short_repr

__all__ = ["PALM_COLOR", "Palm", "RobotModel", "clear_cache", "load_robot", "palm_frame_name"]

PALM_COLOR = np.array([0.85, 0.55, 0.2, 1.0])
"""RGBA colour of the palm disks in the visual model."""

_LIMIT_INF = 1e300  # pinocchio stores "no limit" as +-max double; treat as unbounded
_UNBOUNDED_TYPES = (
    "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned",
)
_CACHE: dict[tuple[Path, bool], RobotModel] = {}
_CACHE_LOCK = threading.Lock()


def palm_frame_name(arm: str) -> str:
    """Name of the palm frame (and palm geometry) of ``arm``: ``"<arm>_palm"``."""
    return f"{arm}_palm"


@dataclass(frozen=True)
class Palm:
    """One arm's palm as the model holds it: where it is mounted and its disk.

    Attributes:
        arm: The arm's name.
        frame: Name of the palm frame (and of its collision geometry), ``"<arm>_palm"``.
        frame_id: Pinocchio frame id of the palm frame.
        joint_id: Pinocchio id of the joint that moves it (the arm's last joint).
        parent_frame: Model frame (URDF link, prefixed in two-copy setups) it is mounted on.
        T_parent_palm: Mount transform (4, 4), read-only.
        radius_m: Radius of the palm disk [m] (the setup's, per arm).
        thickness_m: Thickness of the palm disk [m]; its body lies behind the contact face,
            ``z`` in ``[-thickness_m, 0]`` of the palm frame.
    """

    arm: str
    frame: str
    frame_id: int
    joint_id: int
    parent_frame: str
    T_parent_palm: np.ndarray
    radius_m: float
    thickness_m: float


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A two-arm robot with palms, ready for kinematics and collision queries.

    Attributes:
        setup: The setup it was built from.
        model: Pinocchio model of the whole setup reduced to both arms' joints, with a
            frame ``"<arm>_palm"`` per arm.
        collision_model: Collision geometry: the URDF's, less the links the palms
            replace, plus a palm disk ``"<arm>_palm"`` per arm. No collision pairs are
            registered (the caller chooses them).
        visual_model: Visual geometry the same way (mesh paths resolved), or None when
            loaded without ``visuals=True``.
        arms: The two arm names, e.g. ``("left", "right")``.
        joint_names: Names of ``model.joints[1:]`` (the URDF's, prefixed in two-copy setups).
        arm_joint_indices: Per arm, the indices in the joint vector of the arm's joints,
            in the order of the setup's ``joints`` list.
        arm_joints: Per arm, the names of its joints in that same order (the order of
            ``GraspPlan.q[arm]``).
        arm_chain: Per arm, the pinocchio ids of its joints from the base to the palm.
        palms: Per arm, its :class:`Palm` (frame, mount, disk radius and thickness).
        lower: (nv,) lower joint limits [rad] / [m]; -inf for continuous joints.
        upper: (nv,) upper joint limits [rad] / [m]; +inf for continuous joints.
        rest: (nv,) rest posture [rad] / [m].
        pair_rules: What the URDF trees and SRDFs say about self-collision pairs (read
            :attr:`collision_pairs`, the pairs they select).
    """

    setup: RobotSetup
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel | None
    arms: tuple[str, str]
    joint_names: tuple[str, ...]
    arm_joint_indices: dict[str, np.ndarray]
    arm_joints: dict[str, tuple[str, ...]]
    arm_chain: dict[str, tuple[int, ...]]
    palms: dict[str, Palm]
    lower: np.ndarray
    upper: np.ndarray
    rest: np.ndarray
    pair_rules: PairRules = field(default_factory=PairRules)

    @property
    def nv(self) -> int:
        """Length of the joint vector (number of degrees of freedom of both arms)."""
        return int(self.model.nv)

    def configuration(self, theta) -> np.ndarray:
        """Pinocchio configuration ``q`` (``model.nq``) of the joint vector ``theta`` (``nv``).

        Differs from ``theta`` only for continuous joints, which take ``(cos, sin)``.

        Raises:
            InputError: ``theta`` has the wrong length or non-finite values.
        """
        return self._configuration_map.configuration(theta)

    @functools.cached_property
    def effort_limits(self) -> np.ndarray:
        """(nv,) the URDF effort limits [N m] / [N], ``inf`` where the URDF gives none (0 or inf): read-only,
        computed once (:mod:`planner.load.torques` bounds ``|tau_j|`` by them)."""
        effort = np.asarray(self.model.effortLimit, dtype=float).copy()
        effort[~(effort > 0.0) | ~np.isfinite(effort)] = np.inf
        effort.flags.writeable = False
        return effort

    @functools.cached_property
    def palm_joints(self) -> dict[str, np.ndarray]:
        """Per arm, (nv,) True at the joint-vector entries whose joints move its palm (its :attr:`arm_chain`: the
        palm Jacobian's non-zero columns), read-only, computed once."""
        out = {}
        for arm, chain in self.arm_chain.items():
            moves = np.zeros(self.nv, dtype=bool)
            moves[[self.model.joints[j].idx_v for j in chain]] = True
            moves.flags.writeable = False
            out[arm] = moves
        return out

    @functools.cached_property
    def sampling_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(nv,) lower and upper joint limits with a continuous joint's taken as [-pi, pi]: the box that
        starting postures are sampled in or clipped to [rad] / [m]."""
        lower = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        upper = np.where(np.isfinite(self.upper), self.upper, np.pi)
        lower.flags.writeable = upper.flags.writeable = False  # shared by every caller
        return lower, upper

    @functools.cached_property
    def _configuration_map(self):
        """Where the joint vector goes in ``q`` (:func:`planner.kinematics.configuration_map`), read once: walking
        the pinocchio joints on every conversion took about 40 us on Baxter, twice per verification."""
        return configuration_map(self.model)

    def joint_vector(self, q_by_arm: Mapping[str, object], *, field: str = "q_by_arm",
                     limit_tolerance: float | None = None) -> np.ndarray:
        """Assemble the full joint vector from one vector per arm.

        Args:
            q_by_arm: ``{arm: values}`` for both arms, each in the order of the arm's
                setup ``joints`` [rad] / [m].
            field: The argument's name in errors (``"q_start"``).
            limit_tolerance: If given, a value beyond its joint's limits by more than
                this [rad] / [m] is refused.

        Raises:
            InputError: Not a mapping, a missing or unknown arm, a vector of the wrong
                length or with an entry that is not a finite real number, or a value
                outside the joint limits (with ``limit_tolerance``).
        """
        if not isinstance(q_by_arm, Mapping) or set(q_by_arm) != set(self.arms):
            got = sorted(map(short_repr, q_by_arm)) if isinstance(q_by_arm, Mapping) else describe(q_by_arm)
            raise InputError(field, f"expected a dict with exactly the arms {list(self.arms)}, got {got}")
        theta = np.zeros(self.nv)
        for arm in self.arms:
            idx = self.arm_joint_indices[arm]
            theta[idx] = as_vector(q_by_arm[arm], idx.size, f"{field}[{arm!r}]")
            if limit_tolerance is None:
                continue
            for k, i in enumerate(idx):
                lo, hi = self.lower[i], self.upper[i]
                if not lo - limit_tolerance <= theta[i] <= hi + limit_tolerance:
                    raise InputError(f"{field}[{arm!r}][{k}]", f"joint {self.joint_names[i]!r} at {theta[i]:.6g} is "
                                                               f"outside its limits [{lo:.6g}, {hi:.6g}]")
        return theta

    def split(self, theta) -> dict[str, np.ndarray]:
        """Split a full joint vector into ``{arm: values}`` (setup joint order).

        Raises:
            InputError: ``theta`` has the wrong length or non-finite values.
        """
        theta = as_vector(theta, self.nv, "theta")
        return {arm: theta[self.arm_joint_indices[arm]] for arm in self.arms}  # (an index array's entries: copies)

    def palm_poses(self, theta) -> dict[str, np.ndarray]:
        """World poses ``T_world_palm`` (4x4) of both palms, by pinocchio's numeric FK.

        Raises:
            InputError: ``theta`` has the wrong length or non-finite values.
        """
        q = self.configuration(theta)
        data = self.thread_data()
        pin.framesForwardKinematics(self.model, data, q)
        return {arm: data.oMf[self.palms[arm].frame_id].homogeneous.copy() for arm in self.arms}

    def thread_data(self) -> pin.Data:
        """The calling thread's pinocchio workspace for :attr:`model` (created on its first use).

        The model is shared (:func:`load_robot` caches it); a ``pin.Data`` is scratch space
        that one computation at a time may use, so each thread gets its own.
        """
        data = getattr(self._thread_local, "data", None)
        if data is None:
            data = self._thread_local.data = self.model.createData()
        return data

    @property
    def source(self) -> str:
        """Where the robot comes from: a built-in setup's name, or the absolute path of its setup
        file; :func:`load_robot` of it rebuilds this robot (what a plan records)."""
        builtin = data_dir("robots") / f"{self.setup.name}.toml"
        return self.setup.name if builtin.is_file() and builtin.resolve() == self.setup.file.resolve() \
            else str(self.setup.file)

    @functools.cached_property
    def _thread_local(self) -> threading.local:
        """Per-thread scratch space (:meth:`thread_data`)."""
        return threading.local()

    @functools.cached_property
    def palm_kinematics(self) -> ca.Function:
        """CasADi SX Function ``theta -> (T_world_palm[arms[0]], T_world_palm[arms[1]])``.

        Built on first use (milliseconds) by :func:`planner.kinematics.build_frame_kinematics`
        and kept; outputs are 4x4 in the order of :attr:`arms`.
        """
        return build_frame_kinematics(self.model, [self.palms[a].frame_id for a in self.arms],
                                      name=f"{self.setup.name}_palm_kinematics")

    @functools.cached_property
    def spheres(self):
        """The conservative sphere model of the arms (:func:`planner.spheres.sphere_model`), built once."""
        from .spheres import sphere_model

        return sphere_model(self)

    @functools.cached_property
    def face_ik_step(self):
        """Numeric evaluator of one iteration of the face inverse kinematics
        (:func:`planner.seeds.face_ik_step`), built once."""
        from .seeds import face_ik_step

        return face_ik_step(self)

    @functools.cached_property
    def home(self) -> np.ndarray:
        """(nv,) where a pick starts by default: each arm's setup ``home``, or its rest posture.

        Raises:
            RobotError: A home value outside its joint's limits.
        """
        home = self.rest.copy()
        for arm in self.setup.arms:
            if arm.home is None:
                continue
            idx = self.arm_joint_indices[arm.name]
            for k, (value, i) in enumerate(zip(arm.home, idx, strict=True)):
                if not self.lower[i] <= value <= self.upper[i]:
                    raise RobotError(f"{self.setup.file}: arms.{arm.name}.home[{k}]: {value!r} of joint "
                                     f"{arm.joints[k]!r} is outside its limits [{self.lower[i]:g}, {self.upper[i]:g}]")
                home[i] = value
        home.setflags(write=False)
        return home

    @functools.cached_property
    def velocity_limits(self) -> np.ndarray:
        """(nv,) joint velocity limits [rad/s] / [m/s]: the URDF's ``<limit velocity>``.

        Raises:
            RobotError: A joint whose URDF gives no (or a zero) velocity limit.
        """
        limits = np.array([self.model.velocityLimit[self.model.joints[j].idx_v] for j in range(1, self.model.njoints)])
        if not np.all(np.isfinite(limits) & (limits > 0.0)):
            bad = [n for n, v in zip(self.joint_names, limits, strict=True) if not (np.isfinite(v) and v > 0.0)]
            raise RobotError(f"{self.setup.file}: joint(s) {', '.join(bad)} have no velocity limit in their URDF "
                             "(<limit velocity=...>), which timed trajectories need")
        limits.setflags(write=False)
        return limits

    @functools.cached_property
    def acceleration_limits(self) -> np.ndarray:
        """(nv,) joint acceleration limits [rad/s^2] / [m/s^2]: the setup's ``[motion] max_acceleration``,
        or an arm's ``accelerations`` override."""
        limits = np.full(self.nv, self.setup.max_acceleration)
        for arm in self.setup.arms:
            for k, joint in enumerate(arm.joints):
                if joint in arm.accelerations:
                    limits[self.arm_joint_indices[arm.name][k]] = arm.accelerations[joint]
        limits.setflags(write=False)
        return limits

    @functools.cached_property
    def reach_spheres(self) -> dict[str, tuple[np.ndarray, float]]:
        """Per arm, a sphere ``(centre, radius [m])`` holding every position of its palm centre
        (:func:`planner.candidates.reach_sphere`)."""
        from .candidates import reach_sphere

        return {arm: reach_sphere(self, arm) for arm in self.arms}

    @functools.cached_property
    def rest_palm_centres(self) -> dict[str, list[float]]:
        """Per arm, the palm centre at the rest posture, world frame [m], as a Python list (the candidates'
        tie-break, :func:`planner.candidates.face_candidates`, reads it every plan); computed once."""
        return {arm: T[:3, 3].tolist() for arm, T in self.palm_poses(self.rest).items()}

    @functools.cached_property
    def collision_pairs(self) -> CollisionPairs:
        """The self-collision pairs: checked (arm against arm, itself, the fixed body) and allowed,
        by the setup's SRDF or the rule without one (:mod:`planner.collision_pairs`); computed once."""
        return collision_pairs(self, self.pair_rules)

    @functools.cached_property
    def continuous(self) -> np.ndarray:
        """``(nv,)`` read-only booleans: True at the continuous joints' entries
        (:func:`planner.postures.continuous_mask`, read once)."""
        from .postures import continuous_mask

        mask = continuous_mask(self)
        mask.setflags(write=False)
        return mask

    @functools.cached_property
    def fixed_geometry_balls(self) -> tuple[np.ndarray, np.ndarray]:
        """``(centres (n, 3), radii (n,))`` in the world: a ball around each of :attr:`fixed_geometry`'s
        geometries (:func:`planner.collision.bounding_balls`, placed once: they do not move)."""
        from .collision import bounding_balls

        fixed = self.fixed_geometry
        centres, radii = bounding_balls([geometry for _, geometry, _ in fixed])
        world = np.array([T[:3, :3] @ c + T[:3, 3] for (_, _, T), c in zip(fixed, centres, strict=True)])
        return world.reshape(-1, 3), radii

    @functools.cached_property
    def fixed_geometry(self) -> tuple[tuple[str, object, np.ndarray], ...]:
        """The collision geometry that no arm joint moves (torso, pedestal, ...), as
        ``(name, coal geometry, T_world_geometry)``; its placement is the same in every posture."""
        data, gdata = self.model.createData(), pin.GeometryData(self.collision_model)
        pin.updateGeometryPlacements(self.model, data, self.collision_model, gdata, self.configuration(self.rest))
        moving = {j for chain in self.arm_chain.values() for j in chain}
        return tuple((obj.name, obj.geometry, gdata.oMg[g].homogeneous.copy())
                     for g, obj in enumerate(self.collision_model.geometryObjects)
                     if int(obj.parentJoint) not in moving)


def clear_cache() -> None:
    """Forget the models cached by :func:`load_robot` (e.g. after editing a setup file)."""
    with _CACHE_LOCK:
        _CACHE.clear()


def load_robot(name_or_path: str | os.PathLike, *, visuals: bool = False) -> RobotModel:
    """Build (or return the cached) :class:`RobotModel` of a robot setup.

    Args:
        name_or_path: A built-in setup name (``planner.available_robots()``) or the path
            of a setup ``.toml`` file.
        visuals: Also load the visual meshes (slower; needed for display only).

    Returns:
        The model; a second call with the same file and ``visuals`` returns the same
        object (cached per process; :func:`clear_cache` forgets).

    Raises:
        RobotError: Unknown setup, malformed setup file, missing URDF or mesh file, a
            joint or frame name not in the URDF (with candidates), an unsupported joint
            type, or a rest posture / locked value / limit override outside the limits.
    """
    file = resolve_setup_file(name_or_path)
    key = (file, bool(visuals))
    with _CACHE_LOCK:
        cached = _CACHE.get(key)
    if cached is not None:
        return cached
    robot = _build(load_setup(file), bool(visuals))
    with _CACHE_LOCK:
        return _CACHE.setdefault(key, robot)


# --------------------------------------------------------------------------------------
# Building


@dataclass
class _Copy:
    """One URDF copy of a setup: the arms it holds and its parsed models."""

    urdf: UrdfSource
    prefix: str
    T_world_root: np.ndarray
    arms: list[ArmSetup]
    locked: dict[str, tuple[str, float]]  # URDF joint name -> (setup key, value)
    srdf: UrdfSource | None = None
    model: pin.Model | None = None
    collision: pin.GeometryModel | None = None
    visual: pin.GeometryModel | None = None


def _copies(setup: RobotSetup) -> list[_Copy]:
    if setup.shared_urdf:
        a = setup.arms[0]
        locked = {j: ("locked", v) for j, v in setup.locked.items()}
        for arm in setup.arms:
            locked.update({j: (f"arms.{arm.name}.locked", v) for j, v in arm.locked.items()})
        return [_Copy(a.urdf, "", a.T_world_base, list(setup.arms), locked, a.srdf)]
    return [
        _Copy(arm.urdf, arm.prefix, arm.T_world_base, [arm],
              {j: (f"arms.{arm.name}.locked", v) for j, v in arm.locked.items()}, arm.srdf)
        for arm in setup.arms
    ]


def _package_dirs(urdf: UrdfSource) -> list[str]:
    robots = example_robot_data_dir()
    # The URDFs say package://example-robot-data/robots/..., so share/ is the package root.
    dirs = [*urdf.package_dirs, robots, robots.parent, robots.parent.parent, urdf.file.parent]
    return [str(d) for d in dirs]


def _parse(setup: RobotSetup, copy: _Copy, visuals: bool, loader: coal.CachedMeshLoader) -> None:
    where = f"{setup.file}: URDF {copy.urdf.file}"
    try:
        with captured_stderr() as printed:  # urdfdom prints its complaints on fd 2: they go in the message
            copy.model = pin.buildModelFromUrdf(str(copy.urdf.file))
    except (ValueError, RuntimeError) as e:
        raise RobotError(f"{where}: pinocchio cannot parse it: {printed.first() or e}") from e
    dirs = _package_dirs(copy.urdf)
    kinds = [("collision", pin.GeometryType.COLLISION)]
    if visuals:
        kinds.append(("visual", pin.GeometryType.VISUAL))
    for attr, kind in kinds:
        try:
            with captured_stderr() as printed:
                geom = pin.buildGeomFromUrdf(copy.model, str(copy.urdf.file), kind, package_dirs=dirs,
                                             mesh_loader=loader)
        except (ValueError, RuntimeError) as e:
            raise RobotError(f"{where}: cannot load its {attr} geometry ({printed.first() or e}); searched "
                             f"package dirs: {', '.join(dirs)} (add folders with urdf.package_dirs)") from e
        setattr(copy, attr, geom)


def _candidates(name: str, pool: list[str], what: str) -> str:
    close = difflib.get_close_matches(name, pool, n=5, cutoff=0.5)
    listed = ", ".join(n if n.isprintable() and len(n) <= 60 else short_repr(n) for n in pool)  # a URDF's names
    if close:
        return f"did you mean {', '.join(map(repr, close))}? ({what}: {listed})"
    return f"{what}: {listed}"


def _movable_joints(model: pin.Model) -> list[str]:
    return [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv > 0]


def _frame_names(model: pin.Model) -> list[str]:
    return [f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT,
                                                        pin.FrameType.OP_FRAME)]


def _check_names(setup: RobotSetup, copy: _Copy) -> None:
    """Check the setup's names against this URDF copy (before prefixing)."""
    model = copy.model
    file = setup.file
    urdf = copy.urdf.file.name
    movable = _movable_joints(model)
    all_joints = list(model.names)[1:]
    supported = supported_joint_types()
    arm_joints: set[str] = set()
    for arm in copy.arms:
        for j in arm.joints:
            key = f"arms.{arm.name}.joints"
            if j not in all_joints:
                raise RobotError(f"{file}: {key}: joint {j!r} is not in {urdf}; "
                                 f"{_candidates(j, movable, 'movable joints')}")
            joint = model.joints[model.getJointId(j)]
            jtype = joint.shortname()
            if jtype not in supported or jtype == "JointModelMimic" or joint.nv != 1:
                raise RobotError(f"{file}: {key}: joint {j!r} of {urdf} has type {jtype}, which the planner "
                                 "does not support as an arm joint; supported: "
                                 f"{', '.join(t for t in supported if t != 'JointModelMimic')}")
            try:  # the symbolic kinematics' own test (a zero axis, ...), now rather than when planning
                joint_motion(model, model.getJointId(j))
            except RobotError as e:
                raise RobotError(f"{file}: {key}: {e}") from e
            arm_joints.add(j)
        frames = _frame_names(model)
        palm = arm.palm
        if not model.existFrame(palm.parent):
            raise RobotError(f"{file}: arms.{arm.name}.palm.parent: frame {palm.parent!r} is not in {urdf}; "
                             f"{_candidates(palm.parent, frames, 'frames')}")
        links = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        for link in palm.replaces:
            if link not in links:
                raise RobotError(f"{file}: arms.{arm.name}.palm.replaces: link {link!r} is not in {urdf}; "
                                 f"{_candidates(link, links, 'links')}")
    for j, (key, value) in copy.locked.items():
        if j not in all_joints:
            raise RobotError(f"{file}: {key}.{j}: joint {j!r} is not in {urdf}; "
                             f"{_candidates(j, movable, 'movable joints')}")
        joint = model.joints[model.getJointId(j)]
        jtype = joint.shortname()
        if joint.nv != 1 or (jtype not in supported and jtype not in _UNBOUNDED_TYPES):
            raise RobotError(f"{file}: {key}.{j}: joint {j!r} of {urdf} has type {jtype} with {joint.nv} "
                             "degrees of freedom; only 1-DOF joints can be locked at a value")
        if jtype not in _UNBOUNDED_TYPES:
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if not lo <= value <= hi:
                raise RobotError(f"{file}: {key}.{j}: locked value {value!r} is outside the URDF limits "
                                 f"[{lo:g}, {hi:g}] of joint {j!r}")
    free = [j for j in movable if j not in arm_joints and j not in copy.locked]
    if free:
        where = "locked" if setup.shared_urdf else f"arms.{copy.arms[0].name}.locked"
        raise RobotError(f"{file}: movable joint(s) {', '.join(map(repr, free))} of {urdf} are neither arm "
                         f"joints nor locked; add them to {where} with a value")


def _prefix(copy: _Copy) -> None:
    """Prepend the copy's prefix to every joint, frame and geometry name."""
    if not copy.prefix:
        return
    p = copy.prefix
    model = copy.model
    for j in range(1, model.njoints):
        model.names[j] = p + model.names[j]
    for f in range(1, model.nframes):
        model.frames[f].name = p + model.frames[f].name
    model.name = p + model.name
    for geom in (copy.collision, copy.visual):
        if geom is not None:
            for obj in geom.geometryObjects:
                obj.name = p + obj.name


def _check_unique(setup: RobotSetup, copies: list[_Copy]) -> None:
    if len(copies) < 2:
        return
    names = [
        {("joint", n) for n in list(c.model.names)[1:]} | {("frame", f.name) for f in c.model.frames[1:]}
        for c in copies
    ]
    clash = sorted(names[0] & names[1])
    if clash:
        kind, n = clash[0]
        raise RobotError(f"{setup.file}: {kind} name {n!r} occurs in both arms' URDF copies "
                         f"({len(clash)} clashing names); give the arms different prefixes")


def _merge(copies: list[_Copy], visuals: bool):
    """Append the copies to one model at their base placements: (model, collision, visual)."""
    if len(copies) == 1 and np.allclose(copies[0].T_world_root, np.eye(4), atol=0.0):
        c = copies[0]
        return c.model, c.collision, c.visual
    model = pin.Model()
    collision = pin.GeometryModel()
    visual = pin.GeometryModel() if visuals else None
    for c in copies:
        placement = pin.SE3(c.T_world_root[:3, :3], c.T_world_root[:3, 3])
        merged, collision = pin.appendModel(model, c.model, collision, c.collision, 0, placement)
        if visuals:
            _, visual = pin.appendModel(model, c.model, visual, c.visual, 0, placement)
        model = merged
    model.name = "+".join(c.model.name for c in copies)
    return model, collision, visual


def _lock(setup: RobotSetup, model: pin.Model, geoms: list[pin.GeometryModel], copies: list[_Copy]):
    """Reduce the merged model to the arm joints; locked joints take their setup values."""
    q_ref = pin.neutral(model)
    lock_ids = []
    for c in copies:
        for j, (_, value) in c.locked.items():
            jid = model.getJointId(c.prefix + j)
            joint = model.joints[jid]
            if joint.shortname() in _UNBOUNDED_TYPES:
                q_ref[joint.idx_q:joint.idx_q + 2] = (np.cos(value), np.sin(value))
            else:
                q_ref[joint.idx_q] = value
            lock_ids.append(jid)
    if not lock_ids:
        return model, geoms
    reduced, reduced_geoms = pin.buildReducedModel(model, geoms, sorted(lock_ids), q_ref)
    return reduced, list(reduced_geoms)


def _joint_limits(setup: RobotSetup, model: pin.Model, arm_index: dict[str, tuple[ArmSetup, int]]):
    lower = np.empty(model.nv)
    upper = np.empty(model.nv)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        iv, iq = joint.idx_v, joint.idx_q
        if joint.shortname() in _UNBOUNDED_TYPES:
            lo, hi = -np.inf, np.inf
        else:
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            lo = -np.inf if lo <= -_LIMIT_INF else lo
            hi = np.inf if hi >= _LIMIT_INF else hi
        arm, k = arm_index[model.names[jid]]
        urdf_name = arm.joints[k]
        if urdf_name in arm.limits:
            new_lo, new_hi = arm.limits[urdf_name]
            if new_lo < lo or new_hi > hi:
                raise RobotError(f"{setup.file}: arms.{arm.name}.limits.{urdf_name}: override "
                                 f"[{new_lo:g}, {new_hi:g}] must lie within the URDF limits [{lo:g}, {hi:g}]")
            lo, hi = new_lo, new_hi
            if joint.shortname() not in _UNBOUNDED_TYPES:
                model.lowerPositionLimit[iq] = max(lo, -np.finfo(float).max)
                model.upperPositionLimit[iq] = min(hi, np.finfo(float).max)
        lower[iv], upper[iv] = lo, hi
    return lower, upper


def _palm(setup: RobotSetup, model: pin.Model, arm: ArmSetup, arm_jids: set[int]) -> tuple[int, str]:
    """Add the palm frame of ``arm``; returns (frame id, parent frame name)."""
    parent_name = arm.model_name(arm.palm.parent)
    parent_id = model.getFrameId(parent_name)
    parent = model.frames[parent_id]
    supports = {int(j) for j in model.supports[parent.parentJoint]} - {0}
    foreign = supports - arm_jids
    if foreign:
        names = ", ".join(repr(model.names[j]) for j in sorted(foreign))
        raise RobotError(f"{setup.file}: arms.{arm.name}.palm.parent: frame {arm.palm.parent!r} is moved by "
                         f"joint(s) {names} that are not joints of arm {arm.name!r}")
    idle = arm_jids - supports
    if idle:
        names = ", ".join(repr(model.names[j]) for j in sorted(idle))
        raise RobotError(f"{setup.file}: arms.{arm.name}.joints: joint(s) {names} do not move the palm frame "
                         f"{arm.palm.parent!r} (not on its chain from the base); lock them instead")
    name = palm_frame_name(arm.name)
    if model.existFrame(name):
        raise RobotError(f"{setup.file}: arms.{arm.name}: the model already has a frame {name!r}; "
                         "rename the arm")
    mount = pin.SE3(arm.palm.T_parent_palm[:3, :3], arm.palm.T_parent_palm[:3, 3])
    frame = pin.Frame(name, parent.parentJoint, parent_id, parent.placement * mount, pin.FrameType.OP_FRAME)
    return int(model.addFrame(frame, False)), parent_name


def _palm_geometry(setup: RobotSetup, model: pin.Model, geom: pin.GeometryModel, arm: ArmSetup,
                   frame_id: int, visual: bool) -> None:
    replaced = {arm.model_name(link) for link in arm.palm.replaces}
    # Collect names first: the Python objects are views into the vector that removal shifts.
    doomed = [obj.name for obj in geom.geometryObjects if model.frames[obj.parentFrame].name in replaced]
    for name in doomed:
        geom.removeGeometryObject(name)
    # pinocchio names URDF geometries "<link>_<k>", so "<arm>_palm" is free: _palm checked
    # that no link or frame of that name exists.
    name = palm_frame_name(arm.name)
    frame = model.frames[frame_id]
    t = arm.palm.thickness_m
    # coal's cylinder is centred on its origin along z: shift it behind the contact face.
    placement = frame.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.5 * t]))
    disk = coal.Cylinder(arm.palm.radius_m, t)
    obj = pin.GeometryObject(name, frame.parentJoint, frame_id, placement, disk)
    if visual:
        obj.meshColor = PALM_COLOR.copy()
        obj.overrideMaterial = True
    geom.addGeometryObject(obj)


def _build(setup: RobotSetup, visuals: bool) -> RobotModel:
    copies = _copies(setup)
    loader = coal.CachedMeshLoader()  # two copies of one URDF read each mesh file once
    rules = []
    for k, c in enumerate(copies):
        _parse(setup, c, visuals, loader)
        _check_names(setup, c)
        rules.append(copy_rules(c.model, c.collision, index=k, prefix=c.prefix,
                                srdf=None if c.srdf is None else c.srdf.file,
                                palms={palm_frame_name(arm.name): arm.palm.parent for arm in c.arms},
                                where=f"{setup.file}: URDF {c.urdf.file}"))
        _prefix(c)
    _check_unique(setup, copies)
    merged, collision, visual = _merge(copies, visuals)
    geoms = [collision] + ([visual] if visuals else [])
    model, geoms = _lock(setup, merged, geoms, copies)
    collision = geoms[0]
    visual = geoms[1] if visuals else None
    model.name = setup.name

    joint_names = tuple(model.names[j] for j in range(1, model.njoints))
    # _check_names made every movable non-arm joint locked, so the joints left are the arm joints.
    arm_index = {arm.model_name(j): (arm, k) for arm in setup.arms for k, j in enumerate(arm.joints)}
    arm_joint_indices = {
        arm.name: np.array([model.joints[model.getJointId(n)].idx_v for n in arm.model_joint_names],
                           dtype=int)
        for arm in setup.arms
    }
    lower, upper = _joint_limits(setup, model, arm_index)

    palm_ids: dict[str, int] = {}
    parents: dict[str, str] = {}
    for arm in setup.arms:
        jids = {model.getJointId(n) for n in arm.model_joint_names}
        palm_ids[arm.name], parents[arm.name] = _palm(setup, model, arm, jids)
    for arm in setup.arms:
        _palm_geometry(setup, model, collision, arm, palm_ids[arm.name], visual=False)
        if visual is not None:
            _palm_geometry(setup, model, visual, arm, palm_ids[arm.name], visual=True)

    rest = np.zeros(model.nv)
    for arm in setup.arms:
        idx = arm_joint_indices[arm.name]
        rest[idx] = arm.rest
        for k, j in enumerate(arm.joints):
            v, lo, hi = arm.rest[k], lower[idx[k]], upper[idx[k]]
            if not lo <= v <= hi:
                raise RobotError(f"{setup.file}: arms.{arm.name}.rest[{k}]: rest value {v!r} of joint {j!r} "
                                 f"is outside its limits [{lo:g}, {hi:g}]")

    # The model is cached and shared: its arrays are read-only so that no caller edits them.
    mounts = {arm.name: arm.palm.T_parent_palm for arm in setup.arms}
    for a in (lower, upper, rest, *arm_joint_indices.values(), *mounts.values()):
        a.setflags(write=False)
    palms = {arm.name: Palm(arm=arm.name, frame=palm_frame_name(arm.name), frame_id=palm_ids[arm.name],
                            joint_id=int(model.frames[palm_ids[arm.name]].parentJoint),
                            parent_frame=parents[arm.name], T_parent_palm=mounts[arm.name],
                            radius_m=arm.palm.radius_m, thickness_m=arm.palm.thickness_m)
             for arm in setup.arms}
    chain = {arm.name: tuple(sorted(model.getJointId(n) for n in arm.model_joint_names)) for arm in setup.arms}
    return RobotModel(
        setup=setup,
        model=model,
        collision_model=collision,
        visual_model=visual,
        arms=setup.arm_names,
        joint_names=joint_names,
        arm_joint_indices=arm_joint_indices,
        arm_joints={arm.name: arm.model_joint_names for arm in setup.arms},
        arm_chain=chain,
        palms=palms,
        lower=lower,
        upper=upper,
        rest=rest,
        pair_rules=merge_rules(rules),
    )


