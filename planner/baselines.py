"""What a user would write first, to measure the planner against: the antipodal grasp.

:func:`antipodal_grasp` puts the palm centres at the centres of two opposite faces
(aligned palms: the best margin the pair admits), solves each arm's inverse kinematics
to them (:func:`planner.seeds.face_ik` without relaxation, i.e. damped least squares on
pinocchio-equivalent kinematics), and checks the result with the same verification as
the planner. Face pairs are tried in the planner's order (best bound first); the first
verified one is returned.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .box import Box
from .plan import grasp_planner
from .robot_model import RobotModel
from .seeds import face_ik
from .verification import VerificationReport, verify_grasp


@dataclass(frozen=True)
class BaselineResult:
    """Result of a baseline method.

    Attributes:
        success: The posture passed every verification check.
        margin: Exact closure margin [m] of its palm poses (None if nothing was tried).
        faces: Face of each arm of the returned posture.
        theta: Joint vector of both arms (None if nothing was tried).
        verification: Verification of that posture.
        time_s: Wall time [s].
    """

    success: bool
    margin: float | None
    faces: dict[str, str]
    theta: np.ndarray | None
    verification: VerificationReport | None
    time_s: float


def antipodal_grasp(box: Box, robot: RobotModel, mu: float, palm_radius: float, *,
                    ik_iterations: int = 100) -> BaselineResult:
    """Palms at the face centres by inverse kinematics, verified; see the module docstring."""
    t0 = time.perf_counter()
    planner = grasp_planner(robot)  # the planner's candidate order and collision checker
    to_solve, _ = planner.candidates(box, mu, palm_radius, palm_radius, None)
    last = None
    for candidate in to_solve:
        faces = {arm: box.face(candidate.faces[arm]) for arm in robot.arms}
        pair = (faces[robot.arms[0]], faces[robot.arms[1]])
        ik = face_ik(robot, pair, robot.rest, palm_radius, max_iter=ik_iterations, relax=False)
        report = verify_grasp(robot, ik.theta, box, faces, mu, palm_radius, palm_radius,
                              "IK converged" if ik.converged else "IK did not converge", ik.converged,
                              planner.collisions)
        last = (candidate.faces, ik.theta, report)
        if report.passed:
            break
    if last is None:
        return BaselineResult(False, None, {}, None, None, time.perf_counter() - t0)
    faces, theta, report = last
    return BaselineResult(report.passed, report.margin, dict(faces), theta, report, time.perf_counter() - t0)
