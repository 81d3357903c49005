"""What a roboticist would use instead of palmgrasp: Drake's ``InverseKinematics`` with SNOPT.

:class:`DrakeBaseline` builds one Drake ``MultibodyPlant`` per robot setup from the same
URDFs, base placements, locked joints and palm mounts as the planner (PyPI ``drake``, the
``bench`` extra), and for each face-pair candidate of a problem (the planner's order and
proven pruning, :func:`planner.candidates.face_candidates`) solves

- per arm: the palm centre on its face's plane, at least the inset inside its edges
  (``AddPositionConstraint`` in the face frame); the palm normal perpendicular to both
  face tangents (``AddAngleBetweenVectorsConstraint`` at pi/2: the same two rows as the
  planner's NLP) and within 60 degrees of the inward normal (the sign);
- the joint limits of the setup (the planner's, overrides included); every other joint
  fixed at its locked value;
- the margin objective: with the palms parallel, facing each other ``w`` apart with lateral
  offset ``delta``, the exact margin is ``(mu w - 2a - |delta|) / sqrt(1 + mu^2)``, so
  maximizing it is minimizing ``|delta|^2``: ``AddPositionCost`` of the second palm's
  centre in the first palm's frame, weighted ``diag(1, 1, 0)``;

with SNOPT from the rest posture and then ``seeds`` random postures (the rest plus
Gaussian noise of ``spread_rad``, from ``default_rng((seed, problem index))``). Every
solution goes through the planner's own verification (:func:`planner.verification.verify_grasp`:
pinocchio kinematics, exact margin, coal collisions on the real meshes); the best verified
margin is the result. Like the planner it stops a pair once a verified margin reaches the
pair's bound and skips the pairs whose bound a verified margin already reaches. It has no
collision constraints (as the planner without its clearance rows): a posture that collides
fails the verification and the next seed is tried.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import re
import time
from pathlib import Path

import numpy as np

from ..baselines import BaselineResult
from ..candidates import face_candidates
from ..collision import CollisionChecker
from ..problem import GraspProblem
from ..robot_model import RobotModel
from ..verification import verify_grasp

SEEDS = 3
"""Random starting postures after the rest posture (the issue's "rest + a few random seeds")."""


def drake_available() -> bool:
    """Whether pydrake (PyPI ``drake``) is installed and has SNOPT."""
    try:
        from pydrake.solvers import SnoptSolver
    except ImportError:
        return False
    return bool(SnoptSolver().available() and SnoptSolver().enabled())


class DrakeBaseline:
    """Drake ``InverseKinematics`` + SNOPT for one robot setup (the plant is built once).

    Args:
        robot: The planner's robot model (its setup gives the URDFs, bases, locked
            joints, limits and palm mounts; its verification judges the results).
        collisions: Its collision checker (built when None).
        seeds: Random starting postures after the rest posture.
        spread_rad: Standard deviation of their offsets from the rest posture [rad].

    Raises:
        ImportError: pydrake is not installed (``pip install 'palmgrasp[bench]'``).
    """

    def __init__(self, robot: RobotModel, collisions: CollisionChecker | None = None, *, seeds: int = SEEDS,
                 spread_rad: float = 0.5) -> None:
        from pydrake.math import RigidTransform
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.multibody.tree import FixedOffsetFrame
        from pydrake.solvers import SnoptSolver

        self.robot = robot
        self.collisions = collisions or CollisionChecker(robot)
        self.seeds, self.spread_rad = int(seeds), float(spread_rad)
        setup = robot.setup
        plant = MultibodyPlant(0.0)  # no SceneGraph: the URDFs' meshes are not loaded
        parser = Parser(plant)
        parser.SetAutoRenaming(True)
        instances = {}
        urdfs = [setup.arms[0]] if setup.shared_urdf else list(setup.arms)
        for arm in urdfs:
            # A URDF link called "world" (the UR5's) would be Drake's world itself, welded where
            # the file says: renamed, it is a root link like any other, placed at the setup's base.
            text = re.sub(r'(<link\s+name|<parent\s+link)\s*=\s*"world"', r'\1="urdf_world"',
                          Path(arm.urdf.file).read_text())
            drake_log = logging.getLogger("drake")  # its parser warns of every URDF tag it ignores (the UR5's
            level = drake_log.level                 # safety_controller): the planner reads those files itself
            drake_log.setLevel(logging.ERROR)
            try:
                (instance,) = parser.AddModelsFromString(text, "urdf")
            finally:
                drake_log.setLevel(level)
            root = plant.get_body(plant.GetBodyIndices(instance)[0])
            plant.WeldFrames(plant.world_frame(), root.body_frame(), RigidTransform(arm.T_world_base))
            for a in setup.arms if setup.shared_urdf else [arm]:
                instances[a.name] = instance
        self._palms = {}
        for arm in setup.arms:
            parent = plant.GetFrameByName(arm.palm.parent, instances[arm.name])
            self._palms[arm.name] = plant.AddFrame(FixedOffsetFrame(f"{arm.name}_palm_drake", parent,
                                                                    RigidTransform(arm.palm.T_parent_palm)))
        plant.Finalize()
        self.plant = plant
        self._context = plant.CreateDefaultContext()
        # q bounds: the planner's limits on the arm joints, locked (or neutral) values elsewhere
        lower = np.zeros(plant.num_positions())
        upper = np.zeros(plant.num_positions())
        self._index = np.zeros(robot.nv, dtype=int)  # planner theta index -> Drake position index
        locked = {**dict(setup.locked)}
        for arm in setup.arms:
            locked.update(arm.locked)
        for j in range(plant.num_joints()):
            joint = plant.get_joint(plant.GetJointIndices()[j]) if hasattr(plant, "GetJointIndices") else None
            if joint is None or joint.num_positions() != 1:
                continue
            value = float(locked.get(joint.name(), 0.0))
            lower[joint.position_start()] = upper[joint.position_start()] = value
        for arm in setup.arms:
            for name, k in zip(arm.joints, robot.arm_joint_indices[arm.name], strict=True):
                joint = plant.GetJointByName(name, instances[arm.name])
                i = joint.position_start()
                self._index[k] = i
                lower[i], upper[i] = robot.lower[k], robot.upper[k]
        self._lower, self._upper = lower, upper
        self._solver = SnoptSolver()
        self._options = None

    def _program(self, problem: GraspProblem, faces: dict[str, str]):
        from pydrake.math import RigidTransform
        from pydrake.multibody.inverse_kinematics import InverseKinematics

        ik = InverseKinematics(self.plant, self._context, with_joint_limits=False)
        world = self.plant.world_frame()
        inset = problem.inset_m
        for arm, name in faces.items():
            face = problem.box.face(name)
            T = face.T_world_face
            ex, ey = (h - inset for h in face.half_extents)
            palm = self._palms[arm]
            ik.AddPositionConstraint(palm, np.zeros(3), world, RigidTransform(T), np.array([-ex, -ey, 0.0]),
                                     np.array([ex, ey, 0.0]))
            z = np.array([0.0, 0.0, 1.0])
            for tangent in (T[:3, 0], T[:3, 1]):
                ik.AddAngleBetweenVectorsConstraint(world, tangent, palm, z, math.pi / 2, math.pi / 2)
            ik.AddAngleBetweenVectorsConstraint(world, T[:3, 2], palm, z, 0.0, math.pi / 3)
        first, second = self.robot.arms
        # [1/m^2]: 1 cm of offset costs 1, which keeps SNOPT's relative optimality test meaningful near the optimum
        ik.AddPositionCost(self._palms[first], np.zeros(3), self._palms[second], np.zeros(3),
                           np.diag([1e4, 1e4, 0.0]))
        prog = ik.get_mutable_prog()
        prog.AddBoundingBoxConstraint(self._lower, self._upper, ik.q())
        return ik, prog

    def _solver_options(self):
        if self._options is None:
            from pydrake.solvers import SolverOptions

            options = SolverOptions()
            solver_id = self._solver.solver_id()
            options.SetOption(solver_id, "Major feasibility tolerance", 1e-7)  # the verification asks 1e-6 m; 1e-8 and
            # tighter end in SNOPT info 41 ("current point cannot be improved") on Baxter
            options.SetOption(solver_id, "Major optimality tolerance", 1e-8)
            options.SetOption(solver_id, "Major iterations limit", 1000)
            self._options = options
        return self._options

    def _q_of(self, theta: np.ndarray) -> np.ndarray:
        lower, upper = self._lower, self._upper
        bounded = np.isfinite(lower) & np.isfinite(upper)  # a continuous joint has none: 0 there
        q = np.where(bounded, 0.5 * (np.where(bounded, lower, 0.0) + np.where(bounded, upper, 0.0)), 0.0)
        q[self._index] = theta
        return np.clip(q, self._lower, self._upper)

    def solve(self, problem: GraspProblem, *, seed: int = 0, stop_tolerance_m: float = 1e-6) -> BaselineResult:
        """The best verified grasp of ``problem`` over its candidates and starting postures (module docstring);
        ``attempts`` of the result counts the SNOPT solves.

        Args:
            problem: The problem (forced faces are not used: every candidate is tried).
            seed: Seed of the random starting postures.
            stop_tolerance_m: A verified margin this close to a pair's bound ends that pair [m].
        """
        t0 = time.perf_counter()
        robot = self.robot
        problem = problem.for_robot(robot)  # the robot's palm radius when the problem gives none (one palm)
        to_solve, _ = face_candidates(robot, dataclasses.replace(problem, faces=None))
        rng = np.random.default_rng(seed)
        lower, upper = robot.sampling_limits
        starts = [robot.rest] + [np.clip(robot.rest + rng.normal(0.0, self.spread_rad, robot.nv), lower, upper)
                                 for _ in range(self.seeds)]
        best = last = None
        attempts = 0
        for candidate in to_solve:
            if best is not None and best[2].margin >= candidate.bound_m - stop_tolerance_m:
                continue
            ik, prog = self._program(problem, candidate.faces)
            for start in starts:
                result = self._solver.Solve(prog, self._q_of(start), self._solver_options())
                attempts += 1
                theta = np.asarray(result.GetSolution(ik.q()))[self._index]
                ok = bool(result.is_success())
                report = verify_grasp(robot, problem, candidate.faces, theta,
                                      f"SNOPT {result.get_solution_result().name}", ok, self.collisions)
                last = (candidate.faces, theta, report)
                if report.passed and (best is None or report.margin > best[2].margin):
                    best = last
                if best is not None and best[2].margin >= candidate.bound_m - stop_tolerance_m:
                    break
        elapsed = time.perf_counter() - t0
        if last is None:
            return BaselineResult(False, None, {}, None, None, elapsed, attempts)
        faces, theta, report = best or last
        return BaselineResult(best is not None, report.margin, dict(faces), theta, report, elapsed, attempts)
