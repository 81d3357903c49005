"""Problems held back from tuning the search, and the ones where a better grasp is known.

The suite's problems (:func:`planner.benchmarks.suite.generate_suite` with seed 0) are the
ones the search was tuned on. The *held-back* set is the same distribution drawn from
another seed (:data:`HELD_BACK_SEED`): ``palmgrasp bench --seed 1`` measures the planner on
it against the same references (every method's best verified margin, Drake's included).

:data:`KNOWN_BETTER` lists suite problems (and held-back ones) where an earlier planner
returned a clearly smaller margin than another method verified (issue 12: Drake's
``InverseKinematics``, forced faces with random starts, random postures), with that
better grasp; ``tests/test_held_back.py`` checks that the default plan reaches 99 % of it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .suite import BenchProblem, generate_suite

HELD_BACK_SEED = 1
"""Suite seed of the held-back problems (the search was tuned on seed 0)."""


@dataclass(frozen=True)
class KnownGrasp:
    """A suite problem with a verified grasp better than an earlier planner's.

    Attributes:
        problem_id: ``"<robot>-<index>"`` of ``generate_suite(robot, n, seed=0)``.
        faces: The arms' faces of the better grasp.
        margin_m: Its verified margin [m].
        earlier_margin_m: What the planner returned before issue 12 [m] (for the held-back
            problems: before the elastic clearance NLP; for the later entries, before the change
            :data:`KNOWN_BETTER` names), below 99 % of ``margin_m``.
        seed: The suite seed (0: the suite, :data:`HELD_BACK_SEED`: held back).
    """

    problem_id: str
    faces: tuple[str, str]
    margin_m: float
    earlier_margin_m: float
    seed: int = 0

    def problem(self) -> BenchProblem:
        """The suite problem (regenerated: problem ``i`` does not depend on the suite's length)."""
        robot, index = self.problem_id.rsplit("-", 1)
        return generate_suite(robot, int(index) + 1, self.seed)[int(index)]


KNOWN_BETTER = (
    KnownGrasp("baxter-0059", ("-z", "+z"), 0.1011, 0.0275),
    KnownGrasp("dual_panda-0003", ("+z", "-z"), 0.0943, 0.0677),
    KnownGrasp("dual_ur5-0068", ("+y", "-y"), 0.1811, 0.1557),
    KnownGrasp("dual_ur5-0017", ("+x", "-x"), 0.0234, 0.0063),
    KnownGrasp("dual_panda-0002", ("+y", "-y"), 0.1843, 0.0875),
    KnownGrasp("dual_panda-0029", ("+z", "-z"), 0.2154, 0.1375, HELD_BACK_SEED),  # random postures
    KnownGrasp("dual_panda-0001", ("+z", "-z"), 0.0264, 0.0010, HELD_BACK_SEED),  # forced faces, random starts
    KnownGrasp("dual_ur5-0006", ("-z", "+z"), 0.2100, 0.1206, HELD_BACK_SEED),  # forced faces, random starts
    KnownGrasp("dual_ur5-0017", ("+y", "-y"), 0.1902, 0.1773, HELD_BACK_SEED),  # Drake
    KnownGrasp("dual_panda-0025", ("+z", "-z"), 0.1478, 0.1354),  # the search's forced faces; before the retry
    KnownGrasp("dual_panda-0027", ("+z", "-z"), 0.3203, 0.2988),  # of planner.plan.CLEARANCE_RETRY_FRACTION
    KnownGrasp("dual_ur5-0012", ("+y", "-y"), 0.2086, 0.1252),  # forced faces, random starts; off-centre branches
    KnownGrasp("dual_ur5-0013", ("+y", "-y"), 0.1166, 0.1116, HELD_BACK_SEED),  # Drake; the nearest face IK seed
)
"""The better grasps issue 12 names (the first three), two more its peer planner found, the
held-back problems where another method verified a clearly better grasp than the planner did
before its elastic clearance NLP (``palmgrasp bench --seed 1``), and two suite problems whose
references the planner reached only with the clearance retry
(:data:`planner.plan.CLEARANCE_RETRY_FRACTION`; ``earlier_margin_m``: before it), and one whose
reference only the reference search's random starts had found until the branch search's off-centre
targets (:attr:`planner.plan.PlannerOptions.branch_offset_fraction`; ``earlier_margin_m``: before them), and
one held-back problem whose better grasp Drake found and the planner reaches since its capped solve of a candidate
off its faces starts where the face IK came nearest them (``earlier_margin_m``: before that)."""
