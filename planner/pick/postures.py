"""The pick's key postures: the grasp, placed so that the arms can also approach it and lift it.

The best grasp of a box often has an arm stretched to the edge of its workspace (the
palm reaches as far towards the face centre as it can), where backing the palm off along
its normal, or lifting it, is impossible. The same grasp, with the same closure margin,
can be held elsewhere: the closure margin depends only on the two palm disks' relative
pose, so both palms may slide together along their (parallel) faces, and each may turn
about its own normal (a disk is symmetric). :class:`PostureNLP` chooses that rigid shift
``(u, v)`` (along the first arm's face axes), the two turns ``(phi_1, phi_2)`` and joint
vectors at knots along the straight stages, by a short kinematic trajectory optimization
(CasADi + IPOPT, the grasp NLP's machinery):

- the contact poses ``T_k = (R_k Rz(phi_k), c_k + u t_1 + v t_2)`` from the grasp's
  ``(R_k, c_k)``, ``(u, v)`` bounded so that both palm centres stay inside their inset faces;
- contact knot ``theta_c``: the palms at ``T_k``;
- approach knots ``theta_a[j]``, ``j = 1..K``: each palm at ``T_k`` moved back by
  ``j standoff / K`` along its normal ``n_k`` (``theta_a[K]`` is the pre-grasp);
- lift knots ``theta_l[j]``, ``j = 0..K``: each palm at ``T_k`` pressed ``squeeze`` along
  ``n_k`` and raised by ``j lift / K`` (``theta_l[0]`` is the squeezed contact,
  ``theta_l[K]`` the lifted posture);

each palm at each knot by 3 position rows, 3 orientation rows (``z . x* = z . y* = x . y* =
0``) and 2 sign rows (``z . z* >= 1/2``, ``x . x* >= 1/2``); joint limits at every knot. The
objective is ``w_q sum |theta_{j+1} - theta_j|^2`` over consecutive knots (it keeps the
knots on one branch and away from singularities, where a small palm motion takes a large
joint motion) ``- w_s standoff / standoff_desired`` (the standoff is a variable between the
pick's ``min_standoff_m`` and ``standoff_m``: as large as the arms allow) plus a small
pull of the shift and turns to zero. The stages are then tracked through the knots
(:func:`planner.pick.cartesian.track` with ``toward``); everything is verified on the
final trajectories.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..box import Face
from ..kinematics import frame_pose_expressions
from ..nlp import SUCCESS_STATUSES
from ..transforms import rot_z
from .stages import PalmTargets, PickParameters

if TYPE_CHECKING:
    from ..robot_model import RobotModel

STEP_WEIGHT = 0.1
"""``w_q`` [1/rad^2]: weight of the squared joint steps between consecutive knots."""
STANDOFF_WEIGHT = 1.0
"""``w_s``: weight of the standoff, as a fraction of the desired one."""
PLACEMENT_WEIGHT = (1e-1, 1e-3)
"""Weights of the pull of the shift [1/m^2] and of the turns [1/rad^2] towards the grasp's own placement."""
_SIGN_LOWER = 0.5
_ROWS = 8  # per palm and knot: 3 position, 3 orientation, 2 signs


@dataclass(frozen=True)
class KeyPostures:
    """What :meth:`PostureNLP.solve` found.

    Attributes:
        contact_poses: Per arm, the palm's contact pose (4x4) the knots were solved for.
        contact: Joint vector with the palms at ``contact_poses``.
        approach: (K, nv) approach knots, from next to the contact out to the pre-grasp (last).
        lift: (K + 1, nv) lift knots, the squeezed contact first, the lifted posture last.
        standoff_m: The pre-grasp's standoff [m] (the desired one if the arms reach it).
        shift_m: The palms' common shift ``(u, v)`` along the face axes from the grasp's poses [m].
        turns_rad: Each palm's turn about its normal from the grasp's pose [rad] (arm order).
        status: IPOPT's return status.
        converged: ``status`` counts as converged.
        iterations: IPOPT iterations.
        time_s: Wall time of the solve [s].
    """

    contact_poses: dict[str, np.ndarray]
    contact: np.ndarray
    approach: np.ndarray
    lift: np.ndarray
    standoff_m: float
    shift_m: tuple[float, float]
    turns_rad: tuple[float, float]
    status: str
    converged: bool
    iterations: int
    time_s: float

    @property
    def pre_grasp(self) -> np.ndarray:
        """Joint vector with the palms at the standoff."""
        return self.approach[-1]


def _rz(phi: ca.SX) -> ca.SX:
    c, s = ca.cos(phi), ca.sin(phi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


class PostureNLP:
    """The key postures of a pick (see the module docstring); build once per robot and knot count.

    Args:
        robot: The robot model.
        knots: ``K``, the knots per straight stage (>= 1).
    """

    def __init__(self, robot: RobotModel, knots: int = 1) -> None:
        self.robot, self.knots = robot, knots
        n, K = robot.nv, knots
        frames = [robot.palms[a].frame_id for a in robot.arms]
        theta = ca.SX.sym("theta", n, 2 + 2 * K)  # contact, approach 1..K, lift 0..K
        shift, turns, standoff = ca.SX.sym("shift", 2), ca.SX.sym("turns", 2), ca.SX.sym("standoff")
        p = ca.SX.sym("p", 2 * 12 + 6 + 3)  # two grasp poses (R column-major, c), face axes t1 t2, moves
        t1, t2 = p[24:27], p[27:30]
        squeeze, lift, desired = p[30], p[31], p[32]
        contact = []
        for k in range(2):
            R = ca.reshape(p[12 * k:12 * k + 9], 3, 3)
            contact.append((ca.mtimes(R, _rz(turns[k])), p[12 * k + 9:12 * k + 12] + shift[0] * t1 + shift[1] * t2))
        knot_targets = [lambda R, c: c]
        knot_targets += [lambda R, c, j=j: c - (j / K) * standoff * R[:, 2] for j in range(1, K + 1)]
        knot_targets += [lambda R, c, j=j: c + squeeze * R[:, 2] + ca.vertcat(0, 0, (j / K) * lift)
                         for j in range(K + 1)]
        rows = []
        for column, target in enumerate(knot_targets):
            for (R, c), T in zip(contact, frame_pose_expressions(robot.model, frames, theta[:, column]), strict=True):
                rows += [T[:3, 3] - target(R, c), ca.dot(T[:3, 2], R[:, 0]), ca.dot(T[:3, 2], R[:, 1]),
                         ca.dot(T[:3, 0], R[:, 1]), ca.dot(T[:3, 2], R[:, 2]), ca.dot(T[:3, 0], R[:, 0])]
        chains = ([0, *range(1, K + 1)], [0, *range(K + 1, 2 * K + 2)])
        steps = sum(ca.sumsqr(theta[:, b] - theta[:, a]) for chain in chains for a, b in itertools.pairwise(chain))
        objective = (STEP_WEIGHT * steps - STANDOFF_WEIGHT * standoff / desired
                     + PLACEMENT_WEIGHT[0] * ca.sumsqr(shift) + PLACEMENT_WEIGHT[1] * ca.sumsqr(turns))
        self._solver = ca.nlpsol("pick_postures", "ipopt",
                                 {"x": ca.vertcat(ca.vec(theta), shift, turns, standoff), "p": p, "f": objective,
                                  "g": ca.vertcat(*rows)},
                                 {"print_time": False, "error_on_fail": False,
                                  "ipopt": {"print_level": 0, "sb": "yes", "mu_strategy": "adaptive", "max_iter": 200,
                                            "tol": 1e-8, "constr_viol_tol": 1e-10}})
        self._n_knots = 2 + 2 * K

    def solve(self, grasp_poses: dict[str, np.ndarray], face: Face, inset_m: float, params: PickParameters,
              theta: np.ndarray, seeds: np.ndarray | None = None) -> KeyPostures:
        """Place the grasp with palm poses ``grasp_poses`` for a pick, starting from the posture ``theta``.

        Args:
            grasp_poses: Per arm, the grasp's palm pose (4x4) on its face.
            face: The first arm's face (its axes carry the shift; the other face is parallel).
            inset_m: How far the palm centres keep inside the face edges [m].
            params: The standoff, squeeze and lift.
            theta: A joint vector with the palms at ``grasp_poses`` (the start of every knot).
            seeds: (2 K + 2, nv) starting knots instead (contact, approach 1..K, lift 0..K).
        """
        robot, n, arms = self.robot, self.robot.nv, self.robot.arms
        F = face.T_world_face
        p = np.concatenate([np.r_[grasp_poses[a][:3, :3].reshape(-1, order="F"), grasp_poses[a][:3, 3]] for a in arms]
                           + [F[:3, 0], F[:3, 1], [params.squeeze_m, params.lift_m, params.standoff_m]])
        room = np.array(face.half_extents) - inset_m  # the shift keeps both centres inside [-room, room]
        offsets = np.array([[F[:3, 0] @ (grasp_poses[a][:3, 3] - F[:3, 3]),
                             F[:3, 1] @ (grasp_poses[a][:3, 3] - F[:3, 3])] for a in arms])
        shift_lo = np.minimum(0.0, np.max(-room - offsets, axis=0))
        shift_hi = np.maximum(0.0, np.min(room - offsets, axis=0))
        lo = np.r_[np.tile(robot.lower, self._n_knots), shift_lo, -np.pi, -np.pi, params.min_standoff_m]
        hi = np.r_[np.tile(robot.upper, self._n_knots), shift_hi, np.pi, np.pi, params.standoff_m]
        start = np.tile(theta, (self._n_knots, 1)) if seeds is None else np.asarray(seeds, dtype=float)
        x0 = np.r_[np.clip(start, robot.lower, robot.upper).ravel(), 0.0, 0.0, 0.0, 0.0, params.standoff_m]
        n_blocks = 2 * self._n_knots
        t0 = time.perf_counter()
        result = self._solver(x0=x0, p=p, lbx=lo, ubx=hi,
                              lbg=np.tile(np.r_[np.zeros(6), _SIGN_LOWER, _SIGN_LOWER], n_blocks),
                              ubg=np.tile(np.r_[np.zeros(6), np.inf, np.inf], n_blocks))
        elapsed = time.perf_counter() - t0
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(result["x"]).ravel()
        knots = np.clip(x[:n * self._n_knots].reshape(self._n_knots, n), robot.lower, robot.upper)
        shift, turns = x[-5:-3], x[-3:-1]
        contact = {}
        for k, arm in enumerate(arms):
            T = np.array(grasp_poses[arm], dtype=float)
            T[:3, :3] = T[:3, :3] @ rot_z(float(turns[k]))
            T[:3, 3] += shift[0] * F[:3, 0] + shift[1] * F[:3, 1]
            contact[arm] = T
        K = self.knots
        return KeyPostures(contact_poses=contact, contact=knots[0].copy(), approach=knots[1:K + 1].copy(),
                           lift=knots[K + 1:].copy(), standoff_m=float(x[-1]),
                           shift_m=(float(shift[0]), float(shift[1])),
                           turns_rad=(float(turns[0]), float(turns[1])), status=status,
                           converged=status in SUCCESS_STATUSES, iterations=int(stats.get("iter_count", 0)),
                           time_s=elapsed)

    def targets(self, key: KeyPostures, params: PickParameters) -> PalmTargets:
        """The palm targets of the pick through ``key`` (its contact poses and standoff)."""
        return PalmTargets.of(key.contact_poses, params, key.standoff_m)
