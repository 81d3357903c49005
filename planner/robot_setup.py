"""Declarative two-arm robot setups: the ``robots/*.toml`` files, parsed and validated.

A robot setup says which URDF(s) make up the robot, where they stand in the setup's
world frame, which joints belong to each of the two arms (the planner's variables),
which other joints are locked and at what value, where each arm's palm is mounted and
which links it replaces, a rest posture and optional joint-limit overrides. This module
reads and checks everything that can be checked *without* the URDF (types, shapes,
rigid transforms, names that contradict each other); :mod:`planner.robot_model` builds
the pinocchio model and checks the names and limits against the URDF.

File format (TOML, or JSON with the same keys in a ``.json`` file; every key below is
allowed, no other; the file is read by :func:`planner.fields.read_document`)::

    description = "..."                 # required, one line shown by `palmgrasp robots`

    # Either ONE URDF that holds both arms (e.g. Baxter) ...
    urdf = { source = "example-robot-data", path = "baxter_description/urdf/baxter.urdf" }
    srdf = { source = "example-robot-data", path = "baxter_description/srdf/baxter_manipulation.srdf" }
                                        # optional: the robot's SRDF (its disable_collisions pairs)
    base = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # optional: pose of the URDF root in the world
    locked = { head_pan = 0.0 }                   # optional: joints that belong to no arm

    [palm]                              # required: defaults for both palms
    radius_m = 0.08                     # palm disk radius [m] (display / collision model)
    thickness_m = 0.02                  # palm disk thickness [m]

    [arms.left]                         # exactly two arms; the key is the arm's name
    # ... OR one URDF copy per arm (then no top-level urdf/base/locked):
    # urdf = { source = "example-robot-data", path = "ur_description/urdf/ur5_robot.urdf" }
    # srdf = { source = "example-robot-data", path = "ur_description/srdf/ur5.srdf" }  # optional
    # prefix = "left_"                  # prepended to every joint, frame and geometry name
    # base = { xyz = [0, 0.4, 0], rpy = [0, 0, 0] }  # pose of this copy's root in the world
    joints = ["left_s0", "left_s1", ...]          # arm joints, names as in the URDF file
    rest = [0.0, -0.55, ...]                      # rest posture, one value per joint
    locked = { l_gripper_l_finger_joint = 0.0 }   # optional: this arm's locked joints
    limits = { left_s0 = [-1.0, 1.0] }            # optional: narrower limits [rad] / [m]

    home = [0.5, -0.55, ...]                      # optional: where a pick starts (default: rest)
    accelerations = { left_s0 = 1.0 }             # optional: per-joint acceleration limits [rad/s^2]

    [arms.left.palm]
    parent = "left_hand_link"           # URDF frame (link) the palm is mounted on
    mount = { xyz = [0, 0, 0.02], rpy = [0, 0, 0] }  # T_parent_palm (or matrix = 4x4 rows)
    replaces = ["left_gripper_base_link"]            # optional: links removed from collision
    # radius_m / thickness_m: optional per-arm overrides of [palm]

    [motion]                            # optional: the limits of timed trajectories (``palmgrasp pick``)
    max_acceleration = 1.5              # [rad/s^2] (or m/s^2) of every arm joint (default 1.5)
                                        # joint velocities are limited by the URDF's <limit velocity>

Names inside an arm (joints, locked, limits, palm parent, replaces) are the names
written in that arm's URDF file; the prefix of a two-copy setup is added when the
model is built, so a controller receives the prefixed names of the merged model.

URDF sources: ``source = "example-robot-data"`` takes ``path`` relative to
example-robot-data's installed ``robots`` folder; ``source = "file"`` takes an absolute
path or one relative to the setup file's folder. ``package_dirs`` (optional, list of
folders, relative to the setup file) helps resolve a user URDF's ``package://`` meshes.
An SRDF is named the same way (``source`` and ``path``), next to the URDF it describes:
its ``disable_collisions`` pairs are the self-collision pairs the robot never checks
(:attr:`planner.robot_model.RobotModel.collision_pairs`; in a two-copy setup each arm's
SRDF speaks of its own copy's links, without the prefix).

Angles are radians, lengths metres; ``rpy`` follows the URDF convention
``R = Rz(yaw) Ry(pitch) Rx(roll)`` (see :func:`planner.transforms.rpy_to_matrix`).
"""

from __future__ import annotations

import importlib.metadata
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import MappingProxyType

import numpy as np

from .data import data_dir
from .exceptions import RobotError
from .fields import Fields, close_matches, is_dir, is_file, key_path, read_document
from .transforms import as_transform, pose_from_xyz_rpy
from .validation import clip, describe, short_repr

__all__ = [
    "SOURCE_EXAMPLE_ROBOT_DATA",
    "SOURCE_FILE",
    "ArmSetup",
    "PalmMount",
    "Placement",
    "RobotSetup",
    "UrdfSource",
    "available_robots",
    "example_robot_data_dir",
    "load_setup",
    "resolve_setup_file",
]

SOURCE_EXAMPLE_ROBOT_DATA = "example-robot-data"
"""``urdf.source`` value: ``path`` is relative to example-robot-data's ``robots`` folder."""
SOURCE_FILE = "file"
"""``urdf.source`` value: ``path`` is absolute or relative to the setup file's folder."""

_SOURCES = (SOURCE_EXAMPLE_ROBOT_DATA, SOURCE_FILE)
_ARM_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_TOP_KEYS = ("description", "urdf", "srdf", "base", "locked", "palm", "arms", "motion")
_URDF_KEYS = ("source", "path", "package_dirs")
_SRDF_KEYS = ("source", "path")
_PALM_DEFAULT_KEYS = ("radius_m", "thickness_m")
_ARM_KEYS = ("urdf", "srdf", "prefix", "base", "joints", "rest", "locked", "limits", "palm", "home", "accelerations")
_MOTION_KEYS = ("max_acceleration",)
DEFAULT_MAX_ACCELERATION = 1.5
"""Joint acceleration limit [rad/s^2] (or [m/s^2]) of a setup without ``[motion] max_acceleration``: a
moderate value for carrying a box (the arms' own peak accelerations are several times higher)."""
_PALM_KEYS = ("parent", "mount", "replaces", "radius_m", "thickness_m")
_PLACEMENT_KEYS = ("xyz", "rpy", "matrix")


# --------------------------------------------------------------------------------------
# Value types


@dataclass(frozen=True)
class Placement:
    """A rigid transform read from a setup file.

    Attributes:
        matrix: The 4x4 homogeneous transform, row by row (a tuple so the record stays
            immutable); use :attr:`T` for a numpy array.
    """

    matrix: tuple[tuple[float, float, float, float], ...]

    @classmethod
    def identity(cls) -> Placement:
        """The identity transform."""
        return cls.from_matrix(np.eye(4))

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Placement:
        """Wrap a 4x4 array (assumed rigid; use :func:`planner.transforms.as_transform` first)."""
        return cls(tuple(tuple(float(v) for v in row) for row in np.asarray(T, dtype=float)))

    @property
    def T(self) -> np.ndarray:  # noqa: N802 (T_a_b convention)
        """The transform as a new (4, 4) float array."""
        return np.array(self.matrix, dtype=float)


@dataclass(frozen=True)
class UrdfSource:
    """Where a URDF (or SRDF) file comes from.

    Attributes:
        source: ``"example-robot-data"`` or ``"file"`` (see the module docstring).
        path: The path as written in the setup file.
        file: The resolved absolute path (checked to exist when the setup is loaded).
        package_dirs: Extra folders searched for ``package://`` meshes (absolute; a URDF's only).
    """

    source: str
    path: str
    file: Path
    package_dirs: tuple[Path, ...] = ()


@dataclass(frozen=True)
class PalmMount:
    """A flat circular palm mounted on an arm, replacing its gripper or hand.

    The palm frame has its origin at the centre of the contact face and its z axis along
    the face's outward normal (towards the object). The palm's body is the disk of
    radius ``radius_m`` behind the face, ``z`` in ``[-thickness_m, 0]`` of the palm frame.

    Attributes:
        parent: URDF frame (link) name the palm is mounted on, without a copy prefix.
        mount: ``T_parent_palm``, the palm frame in the parent frame.
        replaces: URDF link names (without prefix) whose geometry the palm replaces; they
            leave the collision and visual models.
        radius_m: Palm disk radius [m]: the contact radius of every problem that names none (one palm).
        thickness_m: Palm disk thickness [m].
    """

    parent: str
    mount: Placement
    replaces: tuple[str, ...]
    radius_m: float
    thickness_m: float

    @property
    def T_parent_palm(self) -> np.ndarray:  # noqa: N802 (T_a_b convention)
        """The mount transform as a (4, 4) array."""
        return self.mount.T


@dataclass(frozen=True)
class ArmSetup:
    """One arm of a setup.

    Attributes:
        name: Arm name (the ``[arms.<name>]`` key), e.g. ``"left"``.
        urdf: The URDF this arm belongs to (the shared one in a one-URDF setup).
        srdf: The SRDF of that URDF, or None (the shared one in a one-URDF setup).
        prefix: Prefix of this arm's URDF copy in the merged model (``""`` for a shared URDF).
        base: Pose of the URDF copy's root link in the setup's world frame.
        joints: Arm joint names as in the URDF file, in the order of the arm's joint vector.
        rest: Rest posture, one value per joint [rad] / [m].
        locked: This arm's locked joints (URDF names) and their values [rad] / [m].
        limits: Joint-limit overrides ``name -> (lower, upper)`` [rad] / [m].
        palm: The palm mount.
        home: Where a pick starts by default, one value per joint [rad] / [m]; None: ``rest``.
        accelerations: Per-joint acceleration limits [rad/s^2] / [m/s^2] overriding the
            setup's ``max_acceleration``.
    """

    name: str
    urdf: UrdfSource
    prefix: str
    base: Placement
    joints: tuple[str, ...]
    rest: tuple[float, ...]
    locked: Mapping[str, float]
    limits: Mapping[str, tuple[float, float]]
    palm: PalmMount
    srdf: UrdfSource | None = None
    home: tuple[float, ...] | None = None
    accelerations: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def T_world_base(self) -> np.ndarray:  # noqa: N802 (T_a_b convention)
        """Pose of the arm's URDF root in the world, (4, 4)."""
        return self.base.T

    def model_name(self, urdf_name: str) -> str:
        """The name a URDF joint/frame of this arm gets in the merged model (prefixed)."""
        return self.prefix + urdf_name

    @property
    def model_joint_names(self) -> tuple[str, ...]:
        """The arm's joint names as they appear in the built model."""
        return tuple(self.model_name(j) for j in self.joints)


@dataclass(frozen=True)
class RobotSetup:
    """A validated two-arm robot setup (see the module docstring for the file format).

    Attributes:
        name: Setup name: the file name without its suffix.
        file: Absolute path of the setup file.
        description: One-line description.
        shared_urdf: True when one URDF holds both arms (no prefixes); False for one URDF
            copy per arm.
        locked: Locked joints that belong to no arm (shared URDF only), URDF names.
        palm_radius_m: Default palm radius [m].
        palm_thickness_m: Default palm thickness [m].
        arms: The two arms, in file order.
        max_acceleration: Acceleration limit of every arm joint [rad/s^2] / [m/s^2] (``[motion]``).
    """

    name: str
    file: Path
    description: str
    shared_urdf: bool
    locked: Mapping[str, float]
    palm_radius_m: float
    palm_thickness_m: float
    arms: tuple[ArmSetup, ArmSetup]
    max_acceleration: float = DEFAULT_MAX_ACCELERATION

    @property
    def arm_names(self) -> tuple[str, str]:
        """Names of the two arms, in file order."""
        return (self.arms[0].name, self.arms[1].name)

    def arm(self, name: str) -> ArmSetup:
        """The arm called ``name``.

        Raises:
            RobotError: No such arm (the message lists the arms).
        """
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise RobotError(f"setup {self.name!r} has no arm {name!r}; arms: {', '.join(self.arm_names)}")


# --------------------------------------------------------------------------------------
# Built-in setups and file lookup


@cache
def example_robot_data_dir() -> Path:
    """example-robot-data's installed ``robots`` folder (located with importlib.metadata).

    Raises:
        RobotError: example-robot-data is not installed or its data folder is missing.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as e:
        raise RobotError("example-robot-data is not installed (pip install example-robot-data)") from e
    robots = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not robots.is_dir():
        raise RobotError(f"example-robot-data is installed but its robots folder {robots} is missing")
    return robots


def available_robots() -> tuple[str, ...]:
    """Names of the built-in setups (``robots/<name>.toml``), sorted."""
    return tuple(sorted(p.stem for p in data_dir("robots").glob("*.toml")))


def _looks_like_path(name_or_path: str | os.PathLike) -> bool:
    if isinstance(name_or_path, os.PathLike):
        return True
    text = str(name_or_path)
    return text.endswith((".toml", ".json")) or "/" in text or os.sep in text


def resolve_setup_file(name_or_path: str | os.PathLike) -> Path:
    """The absolute path of a built-in setup name or a setup file path.

    A ``PathLike``, or a string containing a path separator or ending in ``.toml`` or
    ``.json``, is a path; any other string is the name of a built-in setup.

    Raises:
        RobotError: Unknown setup name (the message lists the available ones), or the
            setup file does not exist.
    """
    if not isinstance(name_or_path, str | os.PathLike):
        raise RobotError(f"robot: expected a setup name or a path, got {type(name_or_path).__name__}")
    if _looks_like_path(name_or_path):
        path = Path(name_or_path).expanduser()
        if not is_file(path):
            raise RobotError(f"robot setup file not found: {clip(str(path))}")
        return path.resolve()
    available = available_robots()
    if name_or_path not in available:
        close = close_matches(name_or_path, available, n=3)
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise RobotError(f"unknown robot setup {short_repr(name_or_path)}{hint}; available: {', '.join(available)} "
                         "(or give the path of a setup .toml file)")
    return (data_dir("robots") / f"{name_or_path}.toml").resolve()


def load_setup(name_or_path: str | os.PathLike) -> RobotSetup:
    """Read and validate a robot setup.

    Args:
        name_or_path: A built-in setup name (see :func:`available_robots`) or the path of
            a setup file (see :func:`resolve_setup_file` for how the two are told apart).

    Returns:
        The validated setup; URDF files are checked to exist, their contents are checked
        by :func:`planner.robot_model.load_robot`.

    Raises:
        RobotError: Unknown name, missing or unreadable file, TOML syntax error, or any
            malformed key (the message names the file and the key).
    """
    file = resolve_setup_file(name_or_path)
    doc = read_document(file, what="robot setup", error=RobotError)
    return _Parser(file).setup(Fields(doc, file, error=RobotError))


# --------------------------------------------------------------------------------------
# Parsing


class _Parser:
    """Builds a setup from the fields of one file (:mod:`planner.fields` names the file and key)."""

    def __init__(self, file: Path) -> None:
        self.file = file

    def placement(self, fields: Fields) -> Placement:
        fields.allowed(_PLACEMENT_KEYS)
        if "matrix" in fields:
            if "xyz" in fields or "rpy" in fields:
                raise fields.error(None, "give either matrix or xyz/rpy, not both")
            T = fields.matrix("matrix", 4, 4)
            return Placement.from_matrix(fields.validate("matrix", as_transform, T, context="not a rigid transform"))
        xyz = fields.vector("xyz", 3, (0.0, 0.0, 0.0), what=" (x, y, z [m])")
        rpy = fields.vector("rpy", 3, (0.0, 0.0, 0.0), what=" (roll, pitch, yaw [rad])")
        return Placement.from_matrix(pose_from_xyz_rpy(xyz, rpy))

    def joint_values(self, fields: Fields, key: str) -> dict[str, float]:
        table = fields.table(key, {}, what=" joint = value")
        for joint in table:
            if not joint.strip():
                raise table.error(joint, "a joint name must not be empty")
        return {joint: table.number(joint) for joint in table}

    def per_joint(self, fields: Fields, key: str, joints: tuple[str, ...]) -> dict[str, float]:
        """A table ``{joint: value > 0}`` over the arm's joints (e.g. acceleration limits)."""
        table = fields.table(key, {}, what=" joint = value")
        for joint in table:
            if joint not in joints:
                raise table.error(joint, f"{short_repr(joint)} is not an arm joint; allowed: {', '.join(joints)}")
        return {joint: table.number(joint, positive=True) for joint in table}

    def local_path(self, fields: Fields, key: str | tuple[str | int, ...], text: str) -> Path:
        """``text`` as a path, ``~`` expanded, relative to the setup file's folder."""
        try:
            path = Path(text).expanduser()
        except RuntimeError as e:  # "~someone" with no such user
            raise fields.error(key, f"cannot expand {short_repr(text)}: {e}") from e
        return path if path.is_absolute() else self.file.parent / path

    # structure ------------------------------------------------------------------------

    def urdf(self, fields: Fields, kind: str = "URDF") -> UrdfSource:
        """A URDF (or, ``kind="SRDF"``, an SRDF: no ``package_dirs``) source table."""
        fields.allowed(_URDF_KEYS if kind == "URDF" else _SRDF_KEYS)
        source = fields.choice("source", _SOURCES)
        path = fields.string("path")
        if source == SOURCE_EXAMPLE_ROBOT_DATA:
            if Path(path).is_absolute():
                raise fields.error("path", f"must be relative to example-robot-data's robots folder, "
                                           f"got the absolute path {short_repr(path)} (use source = \"file\")")
            root = example_robot_data_dir()
            file = root / path
            if not is_file(file):
                raise fields.error("path", f"{kind} file not found: {clip(str(file))} (example-robot-data robots "
                                           f"folder: {root})")
        else:
            file = self.local_path(fields, "path", path)
            if not is_file(file):
                raise fields.error("path", f"{kind} file not found: {clip(str(file))}")
        package_dirs = []
        for i, d in enumerate(fields.names("package_dirs", ())):
            folder = self.local_path(fields, ("package_dirs", i), d)
            if not is_dir(folder):
                raise fields.error(("package_dirs", i), f"folder not found: {clip(str(folder))}")
            package_dirs.append(folder.resolve())
        return UrdfSource(source, path, file.resolve(), tuple(package_dirs))

    def setup(self, doc: Fields) -> RobotSetup:
        doc.allowed(_TOP_KEYS)
        description = doc.string("description")
        palm = doc.table("palm").allowed(_PALM_DEFAULT_KEYS)
        radius = palm.number("radius_m", positive=True, unit="m")
        thickness = palm.number("thickness_m", positive=True, unit="m")

        shared = "urdf" in doc
        if not shared:
            for k in ("srdf", "base", "locked"):
                if k in doc:
                    raise doc.error(k, "only allowed with a top-level urdf (a URDF shared by both arms); "
                                       "with one URDF per arm put it in [arms.<name>]")
        shared_urdf = self.urdf(doc.table("urdf")) if shared else None
        shared_srdf = self.urdf(doc.table("srdf"), "SRDF") if "srdf" in doc else None
        shared_base = self.placement(doc.table("base")) if "base" in doc else Placement.identity()
        shared_locked = self.joint_values(doc, "locked")

        arms_fields = doc.table("arms", what=" of arm tables")
        if len(arms_fields) != 2:
            names = ", ".join(key_path("", name) for name in arms_fields)
            raise doc.error("arms", f"expected exactly 2 arms, got {len(arms_fields)} ({names})")
        arms = tuple(self.arm(arms_fields, name, shared_urdf, shared_srdf, shared_base, radius, thickness)
                     for name in arms_fields)
        self.cross_check(doc, arms, shared, shared_locked)
        return RobotSetup(
            name=self.file.stem,
            file=self.file,
            description=description,
            shared_urdf=shared,
            locked=MappingProxyType(shared_locked),
            palm_radius_m=radius,
            palm_thickness_m=thickness,
            arms=arms,  # type: ignore[arg-type]
            max_acceleration=doc.table("motion", {}).allowed(_MOTION_KEYS).number(
                "max_acceleration", DEFAULT_MAX_ACCELERATION, positive=True, unit="rad/s^2"),
        )

    def arm(self, arms: Fields, name: str, shared_urdf: UrdfSource | None, shared_srdf: UrdfSource | None,
            shared_base: Placement, radius: float, thickness: float) -> ArmSetup:
        if not _ARM_NAME.match(name):
            raise arms.error(name, "an arm name must start with a letter and contain only letters, digits "
                                   "and '_' (it names the palm frame '<arm>_palm')")
        fields = arms.table(name).allowed(_ARM_KEYS)
        if shared_urdf is not None:
            for k in ("urdf", "srdf", "prefix", "base"):
                if k in fields:
                    raise fields.error(k, "not allowed when the setup has a top-level urdf shared "
                                          "by both arms (remove it, or give every arm its own urdf)")
            urdf, srdf, prefix, base = shared_urdf, shared_srdf, "", shared_base
        else:
            for k in ("urdf", "prefix"):
                if k not in fields:
                    raise fields.error(k, "missing (required when the setup has no top-level urdf: "
                                          "each arm then has its own URDF copy and name prefix)")
            urdf = self.urdf(fields.table("urdf"))
            srdf = self.urdf(fields.table("srdf"), "SRDF") if "srdf" in fields else None
            prefix = fields.string("prefix", allow_empty=True)
            base = self.placement(fields.table("base")) if "base" in fields else Placement.identity()

        joints = fields.names("joints", non_empty=True)
        rest = fields.vector("rest", len(joints), what=f" (one per joint of {fields.path('joints')})")
        locked = self.joint_values(fields, "locked")
        for j in locked:
            if j in joints:
                raise fields.error(("locked", j), f"joint {short_repr(j)} is locked but is also an arm joint "
                                                  f"({fields.path('joints')}); a joint is either moved or locked")

        limits_fields = fields.table("limits", {}, what=" joint = [lower, upper]")
        limits: dict[str, tuple[float, float]] = {}
        for j in limits_fields:
            if j not in joints:
                raise limits_fields.error(j, f"{short_repr(j)} is not an arm joint; limits can be given for: "
                                             f"{', '.join(joints)}")
            bounds = limits_fields.raw(j)
            if not isinstance(bounds, list) or len(bounds) != 2:
                raise limits_fields.error(j, f"expected [lower, upper], got {describe(bounds)}")
            lo, hi = limits_fields.vector(j, 2, allow_inf=True)
            if not lo < hi:
                raise limits_fields.error(j, f"lower must be < upper, got [{lo}, {hi}]")
            limits[j] = (lo, hi)

        palm_fields = fields.table("palm").allowed(_PALM_KEYS)
        palm = PalmMount(
            parent=palm_fields.string("parent"),
            mount=self.placement(palm_fields.table("mount")),
            replaces=palm_fields.names("replaces", ()),
            radius_m=palm_fields.number("radius_m", radius, positive=True, unit="m"),
            thickness_m=palm_fields.number("thickness_m", thickness, positive=True, unit="m"),
        )
        return ArmSetup(
            name=name, urdf=urdf, prefix=prefix, base=base, joints=joints, rest=rest,
            locked=MappingProxyType(locked), limits=MappingProxyType(limits), palm=palm, srdf=srdf,
            home=fields.vector("home", len(joints), None, what=f" (one per joint of {fields.path('joints')})"),
            accelerations=MappingProxyType(self.per_joint(fields, "accelerations", joints)),
        )

    def cross_check(self, doc: Fields, arms: tuple[ArmSetup, ...], shared: bool,
                    shared_locked: dict[str, float]) -> None:
        a, b = arms
        if shared:
            common = [j for j in a.joints if j in b.joints]
            if common:
                raise doc.error(("arms", b.name, "joints"),
                                f"joint(s) {', '.join(map(short_repr, common))} also belong to arm {a.name!r}")
            for arm, other in ((a, b), (b, a)):
                for j in arm.locked:
                    if j in other.joints:
                        raise doc.error(("arms", arm.name, "locked", j),
                                        f"joint {short_repr(j)} is locked but is an arm joint of arm {other.name!r}")
                    if j in other.locked:
                        raise doc.error(("arms", arm.name, "locked", j),
                                        f"joint {short_repr(j)} is also locked in arms.{other.name}.locked")
            for j in shared_locked:
                for arm in arms:
                    if j in arm.joints:
                        raise doc.error(("locked", j), f"joint {short_repr(j)} is locked but is also an arm joint "
                                                       f"of arm {arm.name!r}")
                    if j in arm.locked:
                        raise doc.error(("locked", j),
                                        f"joint {short_repr(j)} is also locked in arms.{arm.name}.locked")
        elif a.prefix == b.prefix and a.urdf.file == b.urdf.file:
            raise doc.error(("arms", b.name, "prefix"),
                            f"both arms use {a.urdf.file.name} with the prefix {short_repr(a.prefix)}: two copies "
                            "of one URDF need different prefixes so that their names stay distinct")
