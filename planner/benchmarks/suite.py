"""The benchmark suite: generated box problems for each robot setup, from a fixed seed.

:func:`generate_suite` draws, for one robot setup, ``n`` grasp problems that cover what a
user meets (all draws from ``numpy.random.default_rng((seed, robot index))``, so the
suite is a pure function of the robot, ``n``, the seed and :class:`SuiteParams`):

- box sizes from small to large: a log-uniform scale in ``size_range_m`` times a
  per-axis aspect factor, so some axes are narrower than ``2a/mu`` (no FCGC on that face
  pair, paper eq 45a) and some faces are smaller than the palm;
- positions over the shared workspace of the two palms (:func:`workspace`): around the
  midpoint of the palms at the rest posture (``"workspace"``), pushed away from the
  robot towards and past the edge of reach (``"far"``), and beyond the reach sphere of
  at least one arm (``"beyond"``, provably unreachable: :func:`beyond_reach`);
- orientations: none, a yaw about the world z axis, or a yaw with roll and pitch;
- a friction coefficient from ``mus`` and a palm radius from ``palm_radii_m``.

The first problems of each setup are also stored as files under ``problems/bench/``
(:func:`write_subset`) for the quick mode; the tests check that they are exactly what
the generator draws.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..box import Box
from ..data import data_dir
from ..problem import GraspProblem, load_problem
from ..robot_setup import available_robots
from ..transforms import matrix_to_rpy, pose_from_xyz_rpy

SUBSET_FOLDER = "bench"
"""Sub-folder of the built-in problems that holds the stored quick subset."""


@dataclass(frozen=True)
class SuiteParams:
    """Distribution of the generated problems.

    Attributes:
        size_range_m: Range of the box scale [m] (log-uniform).
        aspect_range: Range of the per-axis factor applied to the scale [1].
        mus: Friction coefficients, drawn uniformly.
        palm_radii_m: Palm radii [m], drawn uniformly.
        position_weights: Probabilities of the position classes ``workspace``, ``far``, ``beyond``.
        workspace_half_m: Half extents [m] of the box around the workspace centre, in the
            robot's frame (x forward, y left, z up).
        far_offset_m: Range of the extra forward distance [m] of a ``far`` box.
        beyond_gap_m: Range of the gap [m] between a ``beyond`` box and the reach sphere.
        rotation_weights: Probabilities of the orientation classes ``none``, ``yaw``, ``tilted``.
        yaw_max_rad: Largest yaw [rad].
        tilt_max_rad: Largest roll and pitch [rad] of a tilted box.
    """

    size_range_m: tuple[float, float] = (0.10, 0.50)
    aspect_range: tuple[float, float] = (0.6, 1.5)
    mus: tuple[float, ...] = (0.3, 0.5, 0.8)
    palm_radii_m: tuple[float, ...] = (0.04, 0.06)
    position_weights: tuple[float, float, float] = (0.6, 0.3, 0.1)
    workspace_half_m: tuple[float, float, float] = (0.12, 0.12, 0.15)
    far_offset_m: tuple[float, float] = (0.12, 0.45)
    beyond_gap_m: tuple[float, float] = (0.02, 0.30)
    rotation_weights: tuple[float, float, float] = (0.2, 0.5, 0.3)
    yaw_max_rad: float = math.pi / 2
    tilt_max_rad: float = 0.4

    def key(self) -> str:
        """Short stable hash of the parameters (for cache file names)."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class BenchProblem:
    """One generated problem: a :class:`~planner.problem.GraspProblem` and its place in the suite.

    The problem's ``name`` is the id (``"<robot>-<index>"``, e.g. ``"baxter-0007"``), its
    ``robot`` the built-in setup, and its ``labels`` the position class (``"workspace"``,
    ``"far"`` or ``"beyond"``) and rotation class (``"none"``, ``"yaw"`` or ``"tilted"``).

    Attributes:
        problem: The grasp problem.
    """

    problem: GraspProblem

    @property
    def id(self) -> str:
        """``"<robot>-<index>"``."""
        return self.problem.name

    @property
    def robot(self) -> str:
        """The built-in robot setup name."""
        return self.problem.robot

    @property
    def position_class(self) -> str:
        """``"workspace"``, ``"far"`` or ``"beyond"``."""
        return self.problem.labels["position_class"]

    @property
    def rotation_class(self) -> str:
        """``"none"``, ``"yaw"`` or ``"tilted"``."""
        return self.problem.labels["rotation_class"]

    @property
    def xyz_m(self) -> tuple[float, float, float]:
        """Box centre [m]."""
        return tuple(float(v) for v in self.problem.box.pose[:3, 3])

    @property
    def rpy_rad(self) -> tuple[float, float, float]:
        """Box orientation, URDF roll-pitch-yaw [rad]."""
        return matrix_to_rpy(self.problem.box.pose)

    @property
    def narrow_axes(self) -> int:
        """How many box axes are no wider than ``2a/mu`` (those face pairs admit no FCGC)."""
        p = self.problem
        return sum(s <= 2.0 * p.palm_radius / p.mu for s in p.box.size)

    def fingerprint(self) -> str:
        """Stable hash of the problem's data (size, pose, mu, palm radius, robot)."""
        p = self.problem
        data = [p.robot, list(p.box.size), p.box.pose.round(12).tolist(), p.mu, p.palm_radius]
        return hashlib.sha256(json.dumps(data).encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        """Plain JSON types."""
        p = self.problem
        return {"id": self.id, "robot": self.robot, "size_m": list(p.box.size), "xyz_m": list(self.xyz_m),
                "rpy_rad": list(self.rpy_rad), "mu": p.mu, "palm_radius_m": p.palm_radius,
                "position_class": self.position_class, "rotation_class": self.rotation_class,
                "narrow_axes": self.narrow_axes}


@dataclass(frozen=True)
class Workspace:
    """Where the two palms of a setup work together.

    Attributes:
        centre: Midpoint of the two palm centres at the rest posture [m].
        shoulders: Per arm, the centre of its reach sphere [m].
        reach_m: Per arm, the radius of its reach sphere [m].
    """

    centre: np.ndarray
    shoulders: dict[str, np.ndarray]
    reach_m: dict[str, float]


def workspace(robot_name: str) -> Workspace:
    """The shared workspace of ``robot_name``'s palms (rest palm poses and reach spheres)."""
    from ..robot_model import load_robot

    robot = load_robot(robot_name)
    palms = robot.palm_poses(robot.rest)
    centre = 0.5 * (palms[robot.arms[0]][:3, 3] + palms[robot.arms[1]][:3, 3])
    spheres = robot.reach_spheres
    return Workspace(centre=centre, shoulders={a: s[0] for a, s in spheres.items()},
                     reach_m={a: float(s[1]) for a, s in spheres.items()})


def beyond_reach(box: Box, space: Workspace) -> bool:
    """Whether the whole box lies outside the reach sphere of at least one arm."""
    return any(box.distance(space.shoulders[arm]) > space.reach_m[arm] for arm in space.shoulders)


def robot_label(robot: str) -> str:
    """How a robot is named in ids, tables and cache files: a built-in setup's name, a setup file's stem."""
    return robot if robot in available_robots() else Path(robot).stem


def generate_suite(robot_name: str, n: int, seed: int = 0, params: SuiteParams | None = None,
                   space: Workspace | None = None) -> list[BenchProblem]:
    """Draw ``n`` problems for ``robot_name`` (see the module docstring).

    Problem ``i`` does not depend on ``n``: a longer suite extends a shorter one.

    Args:
        robot_name: A built-in robot setup name or a setup file path (ids then use its stem).
        n: Number of problems (>= 0).
        seed: Seed of the suite.
        params: The distribution (defaults: :class:`SuiteParams`).
        space: The robot's workspace (default: :func:`workspace`).
    """
    params = params or SuiteParams()
    space = space or workspace(robot_name)
    robots = available_robots()
    index = robots.index(robot_name) if robot_name in robots else len(robots)
    out = []
    for i in range(n):
        rng = np.random.default_rng((seed, index, i))
        out.append(_draw(rng, f"{robot_label(robot_name)}-{i:04d}", robot_name, params, space, seed))
    return out


def _draw(rng: np.random.Generator, pid: str, robot: str, p: SuiteParams, space: Workspace,
          seed: int) -> BenchProblem:
    lo, hi = np.log(p.size_range_m)
    scale = math.exp(rng.uniform(lo, hi))
    size = tuple(float(round(scale * f, 4)) for f in rng.uniform(*p.aspect_range, size=3))
    mu = float(rng.choice(p.mus))
    a = float(rng.choice(p.palm_radii_m))
    rotation = ("none", "yaw", "tilted")[int(rng.choice(3, p=p.rotation_weights))]
    yaw = 0.0 if rotation == "none" else float(rng.uniform(-p.yaw_max_rad, p.yaw_max_rad))
    roll, pitch = (rng.uniform(-p.tilt_max_rad, p.tilt_max_rad, size=2) if rotation == "tilted" else (0.0, 0.0))
    rpy = (round(float(roll), 4), round(float(pitch), 4), round(yaw, 4))
    position = ("workspace", "far", "beyond")[int(rng.choice(3, p=p.position_weights))]
    jitter = rng.uniform(-1.0, 1.0, size=3) * np.asarray(p.workspace_half_m)
    xyz = space.centre + jitter
    if position == "far":
        xyz = xyz + np.array([rng.uniform(*p.far_offset_m), 0.0, 0.0])
    elif position == "beyond":
        # Along a forward direction from the workspace centre until the box clears the
        # farther arm's reach sphere by the drawn gap (checked exactly below).
        direction = np.array([1.0, rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)])
        direction /= np.linalg.norm(direction)
        xyz = space.centre.copy()
        while not beyond_reach(_box(size, xyz, rpy), space):
            xyz = xyz + 0.02 * direction
        xyz = xyz + rng.uniform(*p.beyond_gap_m) * direction
    xyz = tuple(float(round(v, 4)) for v in xyz)
    if position == "beyond":
        while not beyond_reach(_box(size, xyz, rpy), space):  # the rounding may have undone it
            xyz = tuple(float(round(v + 0.01 * d, 4)) for v, d in zip(xyz, direction, strict=True))
    narrow = sum(v <= 2.0 * a / mu for v in size)
    return BenchProblem(GraspProblem(
        box=_box(size, xyz, rpy), mu=mu, palm_radius=a, robot=robot, name=pid,
        description=f"benchmark suite seed {seed}, {pid}: {position} position, {rotation} rotation, "
                    f"{narrow} narrow axes",
        labels={"position_class": position, "rotation_class": rotation}))


def _box(size, xyz, rpy) -> Box:
    return Box(tuple(size), pose_from_xyz_rpy(list(xyz), list(rpy)))


# --------------------------------------------------------------------------------------
# The stored subset


def subset_dir() -> Path:
    """The folder of the stored subset (``problems/bench``)."""
    return data_dir("problems") / SUBSET_FOLDER


def write_subset(per_robot: int = 6, seed: int = 0, folder: Path | None = None) -> list[Path]:
    """Write the first ``per_robot`` problems of every built-in setup as files; returns their paths."""
    folder = folder or subset_dir()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for robot in available_robots():
        for problem in generate_suite(robot, per_robot, seed):
            path = folder / f"{problem.id.replace('-', '_')}.toml"
            path.write_text(dataclasses.replace(problem.problem, name="").to_toml())
            paths.append(path)
    return paths


def load_subset(robot: str | None = None, folder: Path | None = None) -> list[BenchProblem]:
    """The stored subset (optionally one robot's), as :class:`BenchProblem` records (ids from the file names)."""
    folder = folder or subset_dir()
    out = []
    for path in sorted(folder.glob("*.toml")):
        p = load_problem(path)
        if robot is None or p.robot == robot:
            out.append(BenchProblem(dataclasses.replace(p, name=_id_of(path))))
    return out


def _id_of(path: Path) -> str:
    """``baxter_0007.toml`` -> ``baxter-0007`` (the index is the part after the last underscore)."""
    robot, index = path.stem.rsplit("_", 1)
    return f"{robot}-{index}"
