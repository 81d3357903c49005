"""The reach: a collision-free joint path from the start posture to the pre-grasp.

Three engines, chosen by :class:`ReachEngine` (the default, ``auto``, was chosen on the
pick benchmark, :mod:`planner.benchmarks.pick`):

- ``straight``: the straight joint-space segment, if it is clear;
- ``ompl``: the straight segment if it is clear, else OMPL's RRT-Connect in the joint
  space of both arms (one state: both arms, so they are planned together and never meet),
  then OMPL's path simplifier. OMPL's states are screened by a fast conservative test
  (:class:`_SphereScreen`: the arms' covering spheres of :mod:`planner.spheres` and seven
  spheres covering each palm disk against the box, the obstacles, the table and the other
  arm; near the start and the pre-grasp the real test); the path found is then checked with
  the real geometry;
- ``trajopt``: the straight segment if it is clear, else a trajectory optimization with
  the grasp NLP's machinery: ``N`` knots between the start and the pre-grasp, the squared
  joint steps minimized subject to the joint limits and, at every knot, the grasp NLP's
  clearance rows (:attr:`planner.nlp.GraspNLP.function`: the arms' spheres clear of the
  box, the table, the obstacles, the other arm and the arm itself) and each palm's
  bounding sphere clear of the box, started from the straight segment;
- ``auto``: ``ompl``.

A posture is valid when it is within the joint limits and
:meth:`planner.pick.collisions.PickCollisions.contacts` finds nothing (palms against the
box included); a segment is checked at most :data:`CHECK_STEP_RAD` of joint motion apart.
The path found is a list of corners, joined by straight joint-space segments; the timing
stops at each corner (:func:`planner.pick.timing.time_segments`), so the timed motion
stays on the segments that were checked. The verification checks the timed trajectory
again, from scratch and densely.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from ..exceptions import InputError

if TYPE_CHECKING:
    from ..nlp import GraspNLP
    from ..problem import GraspProblem
    from .collisions import PickCollisions

CHECK_STEP_RAD = 0.02
"""Largest joint motion between two posture checks of a planned segment [rad]."""
SCREEN_STEP_RAD = 0.05
"""OMPL's motion-check resolution with the sphere screen [rad] (the path found is checked at
:data:`CHECK_STEP_RAD` with the real geometry)."""


class ReachEngine(StrEnum):
    """How the reach is planned (see the module docstring)."""

    AUTO = "auto"
    STRAIGHT = "straight"
    OMPL = "ompl"
    TRAJOPT = "trajopt"


@dataclass(frozen=True)
class ReachOptions:
    """Options of the reach planning.

    Attributes:
        engine: The engine.
        time_limit_s: Time OMPL may take to find a path [s].
        simplify_time_s: Time OMPL's simplifier may take [s].
        knots: Knots of the trajectory optimization.
        clearance_m: Clearance of the trajectory optimization's rows [m] (more than the
            grasp's: its knots are checked, the segments between them are not).
        seed: Seed of OMPL's random sampling (a pick is deterministic).
    """

    engine: ReachEngine = ReachEngine.AUTO
    time_limit_s: float = 1.0
    simplify_time_s: float = 0.2
    knots: int = 10
    clearance_m: float = 0.02
    seed: int = 1

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "engine", ReachEngine(self.engine))
        except ValueError as e:
            raise InputError("engine", f"unknown reach engine {self.engine!r}; choose from "
                                       f"{', '.join(e.value for e in ReachEngine)}") from e


@dataclass(frozen=True)
class ReachPath:
    """A reach path, or why there is none.

    Attributes:
        corners: (m, nv) joint vectors joined by straight segments, the start first and the
            pre-grasp last; None when no path was found.
        engine: What found it (``"straight"``, ``"ompl"``, ``"trajopt"``), or what failed.
        reason: Why there is no path ("" when there is).
        checks: Posture checks made.
        time_s: Wall time [s].
    """

    corners: np.ndarray | None
    engine: str
    reason: str
    checks: int
    time_s: float

    @property
    def found(self) -> bool:
        """A path was found."""
        return self.corners is not None


class ReachPlanner:
    """Plans reaches for one robot (build once; the trajectory optimization is built per obstacle layout).

    Args:
        collisions: The robot's pick collision queries.
        options: Reach options.
    """

    def __init__(self, collisions: PickCollisions, options: ReachOptions | None = None) -> None:
        self.collisions = collisions
        self.robot = collisions.robot
        self.options = options or ReachOptions()
        self._trajopt: dict[int, _TrajOpt] = {}

    def valid(self, theta: np.ndarray, problem: GraspProblem) -> bool:
        """``theta`` is within the joint limits and clear (palms against the box included)."""
        robot = self.robot
        if np.any(theta < robot.lower) or np.any(theta > robot.upper):
            return False
        return not self.collisions.contacts(theta, problem, palms_vs_box=True)

    def segment_clear(self, a: np.ndarray, b: np.ndarray, problem: GraspProblem) -> tuple[bool, int]:
        """Whether the straight joint-space segment from ``a`` to ``b`` is clear; and the checks it took."""
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / CHECK_STEP_RAD)))
        for k, u in enumerate(np.linspace(0.0, 1.0, n + 1)):
            if not self.valid(a + u * (b - a), problem):
                return False, k + 1
        return True, n + 1

    def plan(self, problem: GraspProblem, start: np.ndarray, goal: np.ndarray,
             grasp_nlp: GraspNLP | None = None, *, straight_blocked: bool = False) -> ReachPath:
        """A path from ``start`` to ``goal`` clear of everything in ``problem``.

        Args:
            problem: The problem (the box at rest).
            start, goal: Joint vectors (both must be valid).
            grasp_nlp: The grasp NLP of the problem's obstacle layout (for ``trajopt``).
            straight_blocked: The straight segment is known to collide (the caller checked it).
        """
        t0 = time.perf_counter()
        engine = self.options.engine
        for name, theta in (("start", start), ("pre-grasp", goal)):
            if not self.valid(theta, problem):
                why = self.collisions.contacts(theta, problem, palms_vs_box=True)
                what = f"collides ({', '.join(why)})" if why else "is outside the joint limits"
                return ReachPath(None, str(engine), f"the {name} posture {what}", 1, time.perf_counter() - t0)
        clear, checks = (False, 0) if straight_blocked else self.segment_clear(start, goal, problem)
        if clear:
            return ReachPath(np.array([start, goal]), "straight", "", checks, time.perf_counter() - t0)
        if engine is ReachEngine.STRAIGHT:
            return ReachPath(None, "straight", "the straight joint-space segment collides", checks,
                             time.perf_counter() - t0)
        if engine is ReachEngine.TRAJOPT:
            corners, why, more = self._optimize(problem, start, goal, grasp_nlp)
            name = "trajopt"
        else:
            corners, why, more = self._sample(problem, start, goal)
            name = "ompl"
        return ReachPath(corners, name, why, checks + more, time.perf_counter() - t0)

    # ----------------------------------------------------------------------------------

    def _sample(self, problem: GraspProblem, start: np.ndarray, goal: np.ndarray
                ) -> tuple[np.ndarray | None, str, int]:
        """OMPL RRT-Connect and its path simplifier."""
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(self.options.seed)
        robot, n = self.robot, self.robot.nv
        lower = np.maximum(robot.lower, -2.0 * np.pi)
        upper = np.minimum(robot.upper, 2.0 * np.pi)
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        space.setBounds(bounds)
        setup = og.SimpleSetup(space)
        checks = [0]
        screen = _SphereScreen(robot, problem)

        def valid(state) -> bool:
            checks[0] += 1
            theta = np.array([state[i] for i in range(n)])
            if screen(theta):
                return True
            near = min(np.max(np.abs(theta - start)), np.max(np.abs(theta - goal))) < _NEAR_END_RAD
            return bool(near and self.valid(theta, problem))  # the screen is conservative: ends by the real test

        setup.setStateValidityChecker(valid)
        info = setup.getSpaceInformation()
        info.setStateValidityCheckingResolution(SCREEN_STEP_RAD / space.getMaximumExtent())
        a, b = space.allocState(), space.allocState()
        for i in range(n):
            a[i], b[i] = float(start[i]), float(goal[i])
        setup.setStartAndGoalStates(a, b)
        setup.setPlanner(og.RRTConnect(info))
        solved = setup.solve(self.options.time_limit_s)
        if not solved or not setup.haveExactSolutionPath():
            return None, f"OMPL RRT-Connect found no path in {self.options.time_limit_s:g} s", checks[0]
        setup.simplifySolution(self.options.simplify_time_s)
        path = setup.getSolutionPath()
        corners = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
        corners[0], corners[-1] = start, goal
        for u, v in itertools.pairwise(corners):  # what OMPL checked, at our resolution
            clear, more = self.segment_clear(u, v, problem)
            checks[0] += more
            if not clear:
                return None, "OMPL's path collides between its checks", checks[0]
        return corners, "", checks[0]

    def _optimize(self, problem: GraspProblem, start: np.ndarray, goal: np.ndarray,
                  grasp_nlp: GraspNLP | None) -> tuple[np.ndarray | None, str, int]:
        """The trajectory optimization over knots (see the module docstring)."""
        if grasp_nlp is None or not grasp_nlp.clearance_names:
            return None, "the trajectory optimization needs a grasp NLP with clearance rows", 0
        key = id(grasp_nlp)
        if key not in self._trajopt:
            self._trajopt[key] = _TrajOpt(grasp_nlp, self.options.knots)
        corners, status = self._trajopt[key].solve(problem, start, goal, self.options.clearance_m)
        if corners is None:
            return None, f"the trajectory optimization ended {status}", 0
        checks = 0
        for u, v in itertools.pairwise(corners):
            clear, more = self.segment_clear(u, v, problem)
            checks += more
            if not clear:
                return None, "the optimized path collides between its knots", checks
        return corners, "", checks


_NEAR_END_RAD = 0.05


class _SphereScreen:
    """A fast, conservative validity test: no sphere covering the arms or the palm disks touches
    the box, an obstacle box, the table or a sphere of the other arm (and the joints in their limits).

    The arms' spheres are :attr:`planner.robot_model.RobotModel.spheres` (each link inside its
    spheres); each palm disk (radius ``a``, thickness ``t``) is covered by seven spheres of
    radius ``hypot(a/2, t/2)``, one at its centre and six ``a sqrt(3)/2`` out (the thinnest
    covering of a disk by seven disks). Spheres whose height no joint changes (the shoulders)
    are left out against the table, as in the NLP's table rows.
    """

    def __init__(self, robot, problem: GraspProblem) -> None:
        import pinocchio as pin

        self.robot, self.problem, self._pin = robot, problem, pin
        self.data = robot.model.createData()
        spheres = robot.spheres.spheres
        self.joints = np.array([s.joint for s in spheres], dtype=int)
        self.local = np.array([s.centre for s in spheres])
        self.radii = np.array([s.radius for s in spheres])
        first = robot.arms[0]
        self.arm = np.array([s.arm == first for s in spheres])
        heights = []
        for delta in (0.0, 0.7, -1.3):
            theta = robot.rest.copy()
            theta[[robot.model.joints[robot.arm_chain[a][0]].idx_v for a in robot.arms]] += delta
            heights.append(robot.spheres.world_centres(robot, theta)[:, 2])
        self.fixed_height = np.ptp(np.array(heights), axis=0) < 1e-9
        a = problem.palm_radius
        ring = [np.array([0.0, 0.0])] + [0.5 * np.sqrt(3) * a * np.array([np.cos(k * np.pi / 3), np.sin(k * np.pi / 3)])
                                         for k in range(6)]
        self.palm_local = {arm: np.array([[x, y, -0.5 * robot.palms[arm].thickness_m] for x, y in ring])
                           for arm in robot.arms}
        self.palm_radius = {arm: float(np.hypot(0.5 * a, 0.5 * robot.palms[arm].thickness_m)) for arm in robot.arms}
        self.boxes = [problem.box, *problem.obstacles.boxes]

    def __call__(self, theta: np.ndarray) -> bool:
        robot, pin = self.robot, self._pin
        if np.any(theta < robot.lower) or np.any(theta > robot.upper):
            return False
        pin.framesForwardKinematics(robot.model, self.data, robot.configuration(theta))
        R = np.array([self.data.oMi[j].rotation for j in range(robot.model.njoints)])
        p = np.array([self.data.oMi[j].translation for j in range(robot.model.njoints)])
        centres = np.einsum("nij,nj->ni", R[self.joints], self.local) + p[self.joints]
        radii, arm, fixed = self.radii, self.arm, self.fixed_height
        for k, name in enumerate(robot.arms):
            M = self.data.oMf[robot.palms[name].frame_id]
            palm = self.palm_local[name] @ M.rotation.T + M.translation
            centres = np.vstack([centres, palm])
            radii = np.r_[radii, np.full(len(palm), self.palm_radius[name])]
            arm = np.r_[arm, np.full(len(palm), k == 0)]
            fixed = np.r_[fixed, np.zeros(len(palm), dtype=bool)]
        for box in self.boxes:
            local = (centres - box.pose[:3, 3]) @ box.pose[:3, :3]
            outside = np.linalg.norm(np.maximum(np.abs(local) - box.half_size, 0.0), axis=1)
            if np.any(outside <= radii):
                return False
        table = self.problem.obstacles.table_height_m
        if table is not None and np.any((centres[:, 2] - radii <= table) & ~fixed):
            return False
        a, b = centres[arm], centres[~arm]
        gaps = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2) - radii[arm][:, None] - radii[~arm][None, :]
        return bool(np.all(gaps > 0.0))


class _TrajOpt:
    """Knots of a joint path with the grasp NLP's clearance rows at each (built once per grasp NLP)."""

    def __init__(self, grasp: GraspNLP, knots: int) -> None:
        import casadi as ca

        from ..clearance import box_distance_lower
        from ..kinematics import frame_pose_expressions
        from ..nlp import SUCCESS_STATUSES

        self.grasp, self.knots, self._ok = grasp, knots, SUCCESS_STATUSES
        robot = grasp.robot
        n, F = robot.nv, grasp.function
        n_clear = len(grasp.clearance_names)
        theta = ca.SX.sym("theta", n, knots)
        ends = ca.SX.sym("ends", n, 2)
        p = ca.SX.sym("p", F.size1_in(1))
        box = ca.SX.sym("box", 16)  # B (column-major), centre, half sizes, palm reach [m]
        B, o, half, reach = ca.reshape(box[:9], 3, 3), box[9:12], box[12:15], box[15]
        frames = [robot.palms[a].frame_id for a in robot.arms]
        rows = []
        for k in range(knots):
            rows.append(F(ca.vertcat(theta[:, k], 0.0), p)[1][-n_clear:])
            for T in frame_pose_expressions(robot.model, frames, theta[:, k]):
                rows.append(box_distance_lower(T[:3, 3], B, o, half, grasp.options.clearance.sharpness) - reach)
        chain = [ends[:, 0]] + [theta[:, k] for k in range(knots)] + [ends[:, 1]]
        cost = sum(ca.sumsqr(b - a) for a, b in itertools.pairwise(chain))
        self._rows_per_knot = n_clear + 2
        self._solver = ca.nlpsol("reach", "ipopt", {"x": ca.vec(theta), "p": ca.vertcat(ca.vec(ends), p, box),
                                                    "f": cost, "g": ca.vertcat(*rows)},
                                 {"print_time": False, "error_on_fail": False,
                                  "ipopt": {"print_level": 0, "sb": "yes", "mu_strategy": "adaptive", "max_iter": 300,
                                            "hessian_approximation": "limited-memory"}})

    def solve(self, problem: GraspProblem, start: np.ndarray, goal: np.ndarray,
              clearance_m: float) -> tuple[np.ndarray | None, str]:
        robot, grasp = self.grasp.robot, self.grasp
        faces = (problem.box.face("+x"), problem.box.face("-x"))  # the clearance rows read the box from a face
        thickness = max(p.thickness_m for p in robot.palms.values())
        box = np.r_[problem.box.pose[:3, :3].reshape(-1, order="F"), problem.box.pose[:3, 3], problem.box.half_size,
                    np.hypot(problem.palm_radius, thickness)]
        p = np.r_[start, goal, grasp.parameter_vector(problem, faces), box]
        u = np.linspace(0.0, 1.0, self.knots + 2)[1:-1]
        x0 = (start[None, :] + u[:, None] * (goal - start)[None, :]).ravel()
        result = self._solver(x0=x0, p=p, lbx=np.tile(robot.lower, self.knots), ubx=np.tile(robot.upper, self.knots),
                              lbg=np.full(self.knots * self._rows_per_knot, clearance_m),
                              ubg=np.full(self.knots * self._rows_per_knot, np.inf))
        status = str(self._solver.stats().get("return_status", "unknown"))
        if status not in self._ok:
            return None, status
        knots = np.asarray(result["x"]).ravel().reshape(self.knots, robot.nv)
        return np.vstack([start, knots, goal]), status
