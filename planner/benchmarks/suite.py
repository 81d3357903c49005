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

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..box import Box
from ..data import data_dir
from ..problem import load_problem
from ..robot_setup import available_robots
from ..transforms import pose_from_xyz_rpy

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
    """One generated problem.

    Attributes:
        id: ``"<robot>-<index>"``, e.g. ``"baxter-0007"``.
        robot: Built-in robot setup name.
        box: The box, in the setup's world frame.
        mu: Friction coefficient.
        palm_radius: Palm radius [m].
        position_class: ``"workspace"``, ``"far"`` or ``"beyond"``.
        rotation_class: ``"none"``, ``"yaw"`` or ``"tilted"``.
        xyz_m: Box centre [m].
        rpy_rad: Box orientation, URDF roll-pitch-yaw [rad].
    """

    id: str
    robot: str
    box: Box
    mu: float
    palm_radius: float
    position_class: str
    rotation_class: str
    xyz_m: tuple[float, float, float]
    rpy_rad: tuple[float, float, float]

    @property
    def narrow_axes(self) -> int:
        """How many box axes are no wider than ``2a/mu`` (those face pairs admit no FCGC)."""
        return sum(s <= 2.0 * self.palm_radius / self.mu for s in self.box.size)

    def fingerprint(self) -> str:
        """Stable hash of the problem's data (size, pose, mu, palm radius, robot)."""
        data = [self.robot, list(self.box.size), self.box.pose.round(12).tolist(), self.mu, self.palm_radius]
        return hashlib.sha256(json.dumps(data).encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return {"id": self.id, "robot": self.robot, "size_m": list(self.box.size), "xyz_m": list(self.xyz_m),
                "rpy_rad": list(self.rpy_rad), "mu": self.mu, "palm_radius_m": self.palm_radius,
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
    from ..plan import reach_sphere
    from ..robot_model import load_robot

    robot = load_robot(robot_name)
    palms = robot.palm_poses(robot.rest)
    centre = 0.5 * (palms[robot.arms[0]][:3, 3] + palms[robot.arms[1]][:3, 3])
    spheres = {arm: reach_sphere(robot, arm) for arm in robot.arms}
    return Workspace(centre=centre, shoulders={a: s[0] for a, s in spheres.items()},
                     reach_m={a: float(s[1]) for a, s in spheres.items()})


def box_distance(box: Box, point: np.ndarray) -> float:
    """Distance [m] from ``point`` to the solid box (0 inside)."""
    local = box.pose[:3, :3].T @ (np.asarray(point, dtype=float) - box.pose[:3, 3])
    return float(np.linalg.norm(np.maximum(np.abs(local) - box.half_size, 0.0)))


def beyond_reach(box: Box, space: Workspace) -> bool:
    """Whether the whole box lies outside the reach sphere of at least one arm."""
    return any(box_distance(box, space.shoulders[arm]) > space.reach_m[arm] for arm in space.shoulders)


def generate_suite(robot_name: str, n: int, seed: int = 0, params: SuiteParams | None = None,
                   space: Workspace | None = None) -> list[BenchProblem]:
    """Draw ``n`` problems for ``robot_name`` (see the module docstring).

    Problem ``i`` does not depend on ``n``: a longer suite extends a shorter one.

    Args:
        robot_name: A built-in robot setup name.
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
        out.append(_draw(rng, f"{robot_name}-{i:04d}", robot_name, params, space))
    return out


def _draw(rng: np.random.Generator, pid: str, robot: str, p: SuiteParams, space: Workspace) -> BenchProblem:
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
    return BenchProblem(id=pid, robot=robot, box=_box(size, xyz, rpy), mu=mu, palm_radius=a,
                        position_class=position, rotation_class=rotation, xyz_m=xyz, rpy_rad=rpy)


def _box(size, xyz, rpy) -> Box:
    return Box(tuple(size), pose_from_xyz_rpy(list(xyz), list(rpy)))


# --------------------------------------------------------------------------------------
# The stored subset


def subset_dir() -> Path:
    """The folder of the stored subset (``problems/bench``)."""
    return data_dir("problems") / SUBSET_FOLDER


def problem_toml(problem: BenchProblem, seed: int) -> str:
    """The problem file text of ``problem`` (the format of :mod:`planner.problem`)."""
    def vec(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    return (f'description = "benchmark suite seed {seed}, {problem.id}: {problem.position_class} position, '
            f'{problem.rotation_class} rotation, {problem.narrow_axes} narrow axes"\n'
            f'robot = "{problem.robot}"\n'
            f"mu = {problem.mu!r}\n"
            f"palm_radius_m = {problem.palm_radius!r}\n\n"
            f"[box]\n"
            f"size_m = {vec(problem.box.size)}\n"
            f"position_m = {vec(problem.xyz_m)}\n"
            f"rpy_rad = {vec(problem.rpy_rad)}\n")


def write_subset(per_robot: int = 6, seed: int = 0, folder: Path | None = None) -> list[Path]:
    """Write the first ``per_robot`` problems of every built-in setup as files; returns their paths."""
    folder = folder or subset_dir()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for robot in available_robots():
        for problem in generate_suite(robot, per_robot, seed):
            path = folder / f"{problem.id.replace('-', '_')}.toml"
            path.write_text(problem_toml(problem, seed))
            paths.append(path)
    return paths


def load_subset(robot: str | None = None, folder: Path | None = None) -> list[BenchProblem]:
    """The stored subset (optionally one robot's), as :class:`BenchProblem` records.

    The classes are re-derived from the description line written by :func:`problem_toml`.
    """
    folder = folder or subset_dir()
    out = []
    for path in sorted(folder.glob("*.toml")):
        p = load_problem(path)
        if robot is not None and p.robot != robot:
            continue
        pid, rest = p.description.split(", ", 1)[1].split(": ", 1)
        position, rotation = rest.split(" position, ")[0], rest.split(" position, ")[1].split(" rotation")[0]
        rpy = _rpy(p.box.pose)
        out.append(BenchProblem(id=pid, robot=p.robot, box=p.box, mu=p.mu, palm_radius=p.palm_radius,
                                position_class=position, rotation_class=rotation,
                                xyz_m=tuple(float(v) for v in p.box.pose[:3, 3]), rpy_rad=rpy))
    return out


def _rpy(T: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation (inverse of ``rpy_to_matrix`` away from pitch = +-pi/2)."""
    R = T[:3, :3]
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))
