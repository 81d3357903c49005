"""The straight stages of a pick as joint paths: approach, squeeze and lift, from a verified grasp.

:meth:`StraightStagePlanner.plan` first tracks the stages from the grasp's own posture (the palms
back along their normals to the pre-grasp, forward into the squeeze, then up); when an
arm cannot make them there (stretched to the edge of its reach, at a joint limit, near a
singularity), it places the grasp for the pick with :class:`planner.pick.postures.PostureNLP`
(a shift along the faces, turns about the normals, the standoff as large as the arms allow;
the margin unchanged) and tracks the stages through its knots (:meth:`StraightStagePlanner.plan`
says which placements it tries). Every path is a :class:`planner.pick.cartesian.PalmPath` whose
waypoints lie on the straight lines to 1e-9.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..box import Face
from .cartesian import PalmPath, PalmPoseTerms, track, track_through
from .postures import KeyPostures, PostureNLP
from .stages import PalmTargets, PickParameters, Stage, shifted

FINE_KNOTS = 3
"""Knots per stage of the finer placement solve."""
PROBE_LIFT_M = 0.005
"""The lift of the placement solved, when none was found, to tell a lift out of reach from the rest [m]."""


@dataclass(frozen=True)
class StraightStages:
    """The joint paths of the straight stages (or why there are none).

    Attributes:
        approach: Pre-grasp to contact (the palms straight along their normals).
        squeeze: Contact to the squeezed palms.
        lift: Squeezed to lifted.
        targets: The palm poses between the stages.
        placement: The placement solve behind them, or None when the grasp's own posture served.
        reason: Why there are no paths ("" when there are).
        failed: The stage the last attempt could not make (None when there are paths).
        attempts: What was tried, in order, for people (``"grasp posture: ..."``, ``"placement (1 knot): ..."``).
    """

    approach: PalmPath | None
    squeeze: PalmPath | None
    lift: PalmPath | None
    targets: PalmTargets | None
    placement: KeyPostures | None
    reason: str
    attempts: tuple[str, ...]
    failed: Stage | None = None

    @property
    def found(self) -> bool:
        """All three paths are complete."""
        return not self.reason


def _paths(terms: PalmPoseTerms, theta_c: np.ndarray, targets: PalmTargets, key: KeyPostures | None,
           params: PickParameters, tried: dict[str, PalmPath] | None = None
           ) -> tuple[tuple[PalmPath, PalmPath, PalmPath] | None, str, Stage | None]:
    """The three paths from the contact posture ``theta_c`` (through the knots of ``key``, if given);
    the paths tracked, complete or not, go into ``tried`` (``"approach"`` backwards, ``"lift"``)."""
    tried = {} if tried is None else tried
    arms = terms.robot.arms
    if key is None:
        back = track(terms, theta_c, targets.pre_grasp)
    else:
        K = len(key.approach)
        legs = [({a: shifted(targets.contact[a], -(j / K) * key.standoff_m * targets.contact[a][:3, 2]) for a in arms},
                 key.approach[j - 1]) for j in range(1, K + 1)]
        back = track_through(terms, theta_c, legs)
    tried["approach"] = back
    if not back.complete:
        return None, f"approach: {back.reason}", Stage.APPROACH
    squeeze = track(terms, theta_c, targets.squeezed, toward=None if key is None else key.lift[0])
    if not squeeze.complete:
        return None, f"squeeze: {squeeze.reason}", Stage.SQUEEZE
    if key is None:
        lift = track(terms, squeeze.end, targets.lifted)
    else:
        K = len(key.lift) - 1
        legs = [({a: shifted(targets.squeezed[a], (j / K) * params.lift_vector) for a in arms}, key.lift[j])
                for j in range(1, K + 1)]
        lift = track_through(terms, squeeze.end, legs)
    tried["lift"] = lift
    if not lift.complete:
        return None, f"lift: {lift.reason}", Stage.LIFT
    return (back.reversed(), squeeze, lift), "", None


def _seeds(theta: np.ndarray, tried: dict[str, PalmPath], knots: int) -> np.ndarray:
    """Starting knots of a placement: the contact at the grasp posture, and along each stage as far
    as the grasp posture's own attempt got (beyond it, where that attempt stopped)."""
    def along(path: PalmPath | None, fractions: np.ndarray) -> np.ndarray:
        if path is None:
            return np.tile(theta, (len(fractions), 1))
        f = np.minimum(fractions, path.fractions[-1])
        return np.array([[np.interp(x, path.fractions, path.thetas[:, i]) for i in range(theta.size)] for x in f])

    u = np.arange(1, knots + 1) / knots
    return np.vstack([theta, along(tried.get("approach"), u), theta, along(tried.get("lift"), u)])


def _refused(made, targets: PalmTargets, key: KeyPostures | None, check, refusals: list[StraightStages]):
    """``made`` (paths, why, failed) with its paths refused when ``check`` finds fault with them (the
    refused paths go into ``refusals``)."""
    paths, why, failed = made
    reason = "" if paths is None or check is None else check(paths)
    if reason:
        refusals.append(StraightStages(*paths, targets, key, "", ()))
        return None, reason, failed
    return paths, why, failed


class StraightStagePlanner:
    """Plans the straight stages for one robot (its pose terms; the placement NLPs are built on first use)."""

    def __init__(self, terms: PalmPoseTerms) -> None:
        self.terms = terms
        self._placements: dict[int, PostureNLP] = {}

    def placement(self, knots: int) -> PostureNLP:
        """The placement NLP with ``knots`` knots per stage (built once)."""
        if knots not in self._placements:
            self._placements[knots] = PostureNLP(self.terms.robot, knots)
        return self._placements[knots]

    def plan(self, theta_grasp: np.ndarray, face: Face, inset_m: float, params: PickParameters, *,
             own_posture: bool = True,
             check: Callable[[tuple[PalmPath, PalmPath, PalmPath]], str] | None = None) -> StraightStages:
        """The straight stages of a pick from the verified grasp posture ``theta_grasp``.

        The placements tried, in order, until one gives paths: one knot per stage with the
        standoff free in [min, desired]; one knot with the standoff fixed at half the desired
        one, then at the minimum (IPOPT converges more often with the standoff fixed, at the
        price of a standoff chosen for it); :data:`FINE_KNOTS` knots, the standoff free.

        Args:
            theta_grasp: The grasp's joint vector (palms on the faces).
            face: The first arm's face.
            inset_m: The problem's face inset [m] (bounds the placement's shift).
            params: The standoff, squeeze and lift.
            own_posture: Accept the stages tracked from the grasp's own posture (False: only
                placements, for a pick whose stages from the grasp's posture failed the verification).
            check: ``check((approach, squeeze, lift)) -> reason`` ("" when fine), a quick look at
                the paths (their postures in collision, say): paths it refuses are passed over for
                the next placement (the verification of the pick stays the judge).
        """
        grasp_poses = dict(zip(self.terms.robot.arms, self.terms(theta_grasp)[0], strict=True))
        targets = PalmTargets.of(grasp_poses, params)
        tried: dict[str, PalmPath] = {}
        refusals: list[StraightStages] = []  # paths made but refused by ``check``, in order
        made = _paths(self.terms, theta_grasp, targets, None, params, tried)
        paths, why, failed = _refused(made, targets, None, check, refusals) if own_posture else made
        attempts = [f"grasp posture: {why or 'made'}" if own_posture else "grasp posture: not used"]
        if paths is not None and own_posture:
            return StraightStages(*paths, targets, None, "", tuple(attempts))
        if "lift" not in tried:  # stopped before the lift: the lift from the grasp posture seeds the lift knots
            tried["lift"] = track(self.terms, theta_grasp, targets.lifted)
        return self._placed(grasp_poses, theta_grasp, face, inset_m, params, check, attempts, refusals, failed,
                            lambda knots: _seeds(theta_grasp, tried, knots))

    def plan_from_above(self, theta_above: np.ndarray, face: Face, inset_m: float, params: PickParameters, *,
                        check: Callable[[tuple[PalmPath, PalmPath, PalmPath]], str] | None = None) -> StraightStages:
        """The straight stages of a grasp found where the lift ends: ``theta_above`` has the palms on
        the faces of the box raised by ``params.lift_m`` (a grasp of the lifted box). Its palm poses
        lowered by the lift are the grasp; the palms are tracked down to them and the stages
        planned from there as :meth:`plan` does; where they cannot come down, the placements
        start with their lift knots at ``theta_above`` (so they begin with a lift the arms make).
        The result has ``placement`` None only when the lowered posture's own stages served."""
        arms = self.terms.robot.arms
        lowered = {arm: shifted(T, -params.lift_vector) for arm, T in
                   zip(arms, self.terms.poses(theta_above), strict=True)}
        down = track(self.terms, theta_above, lowered)
        if down.complete:
            stages = self.plan(down.end, face, inset_m, params, check=check)
            return dataclasses.replace(stages, attempts=("from above: the palms came down", *stages.attempts))

        def seeds(knots: int) -> np.ndarray:
            return np.vstack([np.tile(down.end, (knots + 2, 1)), np.tile(theta_above, (knots, 1))])

        attempts = [f"from above: the palms cannot come down ({down.reason})"]
        return self._placed(lowered, down.end, face, inset_m, params, check, attempts, [], Stage.LIFT, seeds)

    def _placed(self, grasp_poses: dict[str, np.ndarray], theta: np.ndarray, face: Face, inset_m: float,
                params: PickParameters, check, attempts: list[str], refusals: list[StraightStages],
                failed: Stage | None, seeds: Callable[[int], np.ndarray]) -> StraightStages:
        """The placements of the grasp with palm poses ``grasp_poses`` (``theta``: a posture near
        them; ``seeds(knots)``: the starting knots), in the order :meth:`plan` says; ``failed``: the
        stage the paths tried before could not make."""
        half = max(params.min_standoff_m, 0.5 * params.standoff_m)
        tries = [(1, params), (1, dataclasses.replace(params, standoff_m=half, min_standoff_m=half)),
                 (1, dataclasses.replace(params, standoff_m=params.min_standoff_m)), (FINE_KNOTS, params)]
        for knots, fixed in tries:
            nlp = self.placement(knots)
            key = nlp.solve(grasp_poses, face, inset_m, fixed, theta, seeds=seeds(knots))
            label = (f"placement ({knots} knot{'s' if knots > 1 else ''}, standoff "
                     + (f"{100 * fixed.min_standoff_m:.1f}-" if fixed.min_standoff_m < fixed.standoff_m else "")
                     + f"{100 * fixed.standoff_m:.1f} cm)")
            if not key.converged:
                attempts.append(f"{label}: IPOPT {key.status} after {key.iterations} iterations")
                continue
            targets = nlp.targets(key, params)
            paths, why, failed = _refused(_paths(self.terms, key.contact, targets, key, params), targets, key,
                                          check, refusals)
            attempts.append(f"{label}: {why or 'made'}")
            if paths is not None:
                return StraightStages(*paths, targets, key, "", tuple(attempts))
        if refusals:  # none clear: the first made goes to the verification, which names the fault
            return dataclasses.replace(refusals[0], attempts=tuple(attempts))
        # Why: does a placement exist with (almost) no lift? Then the lift is what the arms cannot make.
        low = dataclasses.replace(params, standoff_m=params.min_standoff_m, lift_m=min(params.lift_m, PROBE_LIFT_M))
        if self.placement(1).solve(grasp_poses, face, inset_m, low, theta).converged:
            failed = Stage.LIFT
            attempts.append(f"a placement with a {1000 * low.lift_m:.0f} mm lift exists: the arms cannot lift the "
                            f"box {100 * params.lift_m:.1f} cm from this grasp")
        return StraightStages(None, None, None, None, None, "; ".join(attempts[-1:] if failed is Stage.LIFT else
                                                                     attempts), tuple(attempts), failed)
