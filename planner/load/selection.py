"""What the planner asks of the load analysis when a problem gives a mass.

The verification and the search of :mod:`planner.plan` call these:

- :func:`carry_check` at the end of :func:`planner.verification.verify_grasp` (so a saved
  plan's re-verification runs it too; :func:`start_carry_check` starts its solve once the palms are on their
  faces, in the load's solver process or a worker thread, to run beside the geometric checks): with a mass, a posture
  that passed every geometric check must also hold the load with every joint within its
  URDF effort limit; the verdict joins the report as the check ``joint_effort`` (value:
  the largest ``|tau| / limit``, tolerance 1), so a posture that cannot carry the load is
  not a grasp, the search re-solves from its next seed or candidate, and a plan none of
  whose postures carries it fails with the limiting joint named in its reason.
- :func:`com_seed_offsets` gives the extra first seed of each candidate: the palms aimed at
  the centre of mass projected onto their faces, so that the grasp axis passes through it
  (the least squeeze) wherever the arms reach.
- :func:`better` ranks verified postures: the larger margin, and among margins within the
  planner's stop tolerance the least squeeze; with a mass the search solves the other seeds
  of a candidate when the centre-of-mass seed did not verify, and every candidate whose
  bound :func:`ties` the best margin, to compare them, except where the best squeeze already
  is the :func:`least_squeeze` any posture on that candidate's faces can need.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..threads import Background
from .analysis import LoadAnalysis, analyze_posture, start_analysis

__all__ = ["LOAD_CHECK", "LOAD_WORKER", "SQUEEZE_FLOOR_RTOL", "better", "carry_check", "com_seed_offsets",
           "least_squeeze", "start_carry_check", "ties"]

LOAD_CHECK = "joint_effort"
"""Name of the verification check a mass adds."""


LOAD_WORKER = Background("palmgrasp-load")
"""The worker thread that solves a verification's least squeeze while it runs its geometric checks
(:func:`start_carry_check`) where the solver process (:data:`planner.load.solver_process.SOLVER_PROCESS`, which
takes it first) cannot."""


def start_carry_check(robot, problem, theta: np.ndarray, palm_poses) -> Callable[[], LoadAnalysis] | None:
    """With a mass, the load analysis of ``theta`` started for :func:`carry_check`: its posture now, its solve
    beside the verification (in the solver process, :mod:`planner.load.solver_process`; where that cannot take it,
    in :data:`LOAD_WORKER`, clarabel releasing the GIL; ``palm_poses`` are the verification's). None without a
    mass."""
    if problem.mass_kg is None:
        return None
    return start_analysis(robot, problem, theta, palm_poses, worker=LOAD_WORKER)


def carry_check(robot, problem, theta: np.ndarray, report, started: Callable[[], LoadAnalysis] | None = None):
    """The verification ``report`` of ``theta``, with the ``joint_effort`` check when the problem gives a mass.

    Args:
        robot: The :class:`~planner.robot_model.RobotModel`.
        problem: The resolved :class:`~planner.problem.GraspProblem`.
        theta: The posture.
        report: Its :class:`~planner.verification.VerificationReport`.
        started: The analysis :func:`start_carry_check` started, if it did (else it is computed here).

    Returns:
        The report unchanged without a mass or when a geometric check already failed (a started analysis is
        then left to finish unread); otherwise the report with the check appended and its ``load`` (the
        :class:`LoadAnalysis`).
    """
    if problem.mass_kg is None or not report.passed:
        return report
    from ..verification import Check

    load = started() if started is not None else analyze_posture(robot, problem, theta, report.palm_poses)
    detail = load.reason() or (f"{problem.mass_kg:g} kg x{problem.safety_factor:g}: largest use at "
                               f"{load.limiting_joint}")
    check = Check(LOAD_CHECK, load.max_effort_use, 1.0, load.within_limits, detail)
    return dataclasses.replace(report, checks=(*report.checks, check), load=load)


def com_seed_offsets(problem, faces) -> tuple[tuple[float, float], tuple[float, float]]:
    """Per face, the ``(x, y)`` offset [m] from its centre of the centre of mass projected onto it,
    kept inside the inset face (the target of :func:`planner.seeds.face_ik`'s ``offsets_m``)."""
    c0, c1, c2 = problem.com_world.tolist()
    inset = problem.inset_m
    out = []
    for face in faces:
        (r00, r01, _, o0), (r10, r11, _, o1), (r20, r21, _, o2), _ = face.T_world_face.tolist()
        d0, d1, d2 = c0 - o0, c1 - o1, c2 - o2
        # ``(R^T (com - o))[:2]`` in floats: numpy's products and sums in its order, from 0.0 (so a sum of
        # zeros is +0.0), so the same bits (tests/test_load.py compares them), in a third of its time
        x, y = 0.0 + r00 * d0 + r10 * d1 + r20 * d2, 0.0 + r01 * d0 + r11 * d1 + r21 * d2
        hx, hy = (max(h - inset, 0.0) for h in face.half_extents)
        out.append((min(max(x, -hx), hx), min(max(y, -hy), hy)))  # (np.clip's values, in floats: 0.4x numpy's time)
    return tuple(out)


def better(margin: float, load: LoadAnalysis | None, than_margin: float, than_load: LoadAnalysis | None,
           tolerance_m: float) -> bool:
    """Whether a verified posture (``margin``, ``load``) beats another: a margin larger by more
    than ``tolerance_m``, or a margin as good and less squeeze (loads compared only when both exist)."""
    if margin > than_margin + tolerance_m:
        return True
    if margin < than_margin - tolerance_m or load is None or than_load is None:
        return margin > than_margin and (load is None or than_load is None)
    return load.squeeze < than_load.squeeze


SQUEEZE_FLOOR_RTOL = 1e-6
"""How close [relative] a verified squeeze must come to :func:`least_squeeze` for a tied candidate
to be left unsolved (the palm normals are the faces' within the verification's tolerance)."""


def least_squeeze(load: LoadAnalysis, normal: np.ndarray, mu: float) -> float:
    """The least squeeze [N] (:attr:`LoadAnalysis.squeeze`, the palms' mean normal force) that *any*
    posture with its palms on two opposite faces of inward normals ``normal`` and ``-normal`` can need
    to hold ``load``'s load with friction ``mu`` (the problem's): force balance makes the palms'
    tangential forces cancel the load force's part ``F_t`` across ``normal``, and friction bounds
    each palm's by ``mu' N_i``, so
    ``(N_1 + N_2) / 2 >= |F_t| / (2 mu')`` (``mu' = mu / friction_margin``, the statics' friction).
    Torque limits, the pressure model and the load's moment only add to it; coaxial palms through the
    centre of mass within the limits reach it."""
    f0, f1, f2 = np.asarray(load.load[:3], dtype=float).tolist()
    n0, n1, n2 = np.asarray(normal, dtype=float).tolist()
    along = f0 * n0 + f1 * n1 + f2 * n2
    t0, t1, t2 = f0 - along * n0, f1 - along * n1, f2 - along * n2
    # (in floats: a third of the arrays' time; read twice a warm re-plan, only compared to a squeeze)
    return math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) / (2.0 * mu / load.contact_model.friction_margin)


def ties(problem, best_margin: float, bound_m: float, tolerance_m: float, best_load: LoadAnalysis | None = None,
         normal: np.ndarray | None = None) -> bool:
    """With a mass, a candidate whose bound ties the best verified margin is still solved
    (its posture may need less squeeze), unless the best's squeeze ``best_load`` already is the
    least any posture on the candidate's faces (inward normal ``normal``) can need
    (:func:`least_squeeze`, to :data:`SQUEEZE_FLOOR_RTOL`); without a mass it is not."""
    if problem.mass_kg is None or abs(bound_m - best_margin) > tolerance_m:
        return False
    if best_load is None or normal is None or not math.isfinite(best_load.squeeze):
        return True
    return best_load.squeeze > least_squeeze(best_load, normal, problem.mu) * (1.0 + SQUEEZE_FLOOR_RTOL)
