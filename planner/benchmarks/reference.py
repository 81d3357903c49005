"""Reference margins for the benchmark: the best verified margin an expensive search finds.

For each of the six assignments of the arms to opposite faces (``faces=`` forced),
:func:`planner.plan_grasp` runs with its defaults and then from ``starts`` deterministic
random starting postures (``q_start``; half of them the rest posture plus Gaussian noise
of ``spread_rad``, half uniform within the joint limits, drawn from
``default_rng((seed, problem index))``). The reference is the best verified margin over
all of these. Two exact shortcuts keep it affordable, neither of which can lower it:
an assignment stops once a verified margin reaches its face-pair bound (the aligned
palms' margin, the most any posture on that pair can have), and assignments whose bound
is below the best verified margin so far are not tried.

A problem is *reference-feasible* when the reference found a verified grasp. References
are cached in a JSON file per robot, seed and parameters (:class:`ReferenceCache`), keyed
by the problem's fingerprint, so reruns and longer suites with the same seed are cheap;
an entry computed with other planner source files is recomputed.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..box import FACE_PAIRS
from .suite import BenchProblem, robot_label

VERSION = 2
"""Bumped whenever the reference method changes (part of the cache key)."""

REFERENCE_BUDGET_S = 10.0
"""Time budget [s] of each plan of the reference search."""


@dataclass(frozen=True)
class ReferenceParams:
    """Effort of the reference search.

    Attributes:
        starts: Random starting postures per face assignment (besides the defaults).
        spread_rad: Standard deviation of the noise added to the rest posture [rad].
        stop_tolerance_m: A verified margin this close to a pair's bound ends that pair [m].
    """

    starts: int = 2
    spread_rad: float = 0.5
    stop_tolerance_m: float = 1e-6

    def key(self) -> str:
        """Short stable hash (cache file names)."""
        return hashlib.sha256(json.dumps([VERSION, asdict(self)], sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Reference:
    """The reference of one problem.

    Attributes:
        feasible: A verified grasp was found.
        margin: Best verified exact margin [m] (None if none was found).
        faces: Arm -> face of that grasp.
        plans: Number of ``plan_grasp`` calls made.
        time_s: Wall time of the search [s].
        planner_sources: Hash of the planner's source files it ran with (:func:`planner_sources`).
        method: Where the margin came from: ``"search"`` (this forced-face search) or, in a
            benchmark run's combined reference, the method whose audited margin was better.
    """

    feasible: bool
    margin: float | None
    faces: dict[str, str]
    plans: int
    time_s: float
    planner_sources: str = ""
    method: str = "search"

    def to_dict(self) -> dict:
        """Plain JSON types."""
        return asdict(self)


def reference(problem: BenchProblem, planner, seed: int, params: ReferenceParams | None = None) -> Reference:
    """Run the reference search of ``problem`` with ``planner`` (a :class:`~planner.plan.GraspPlanner` of its robot)."""
    from ..candidates import face_pair_bound

    robot = planner.robot
    params = params or ReferenceParams()
    t0 = time.perf_counter()
    index = int(problem.id.rsplit("-", 1)[1])
    rng = np.random.default_rng((seed, 7919, index))
    lower, upper = robot.sampling_limits
    starts = []
    for k in range(params.starts):
        theta = (robot.rest + rng.normal(0.0, params.spread_rad, robot.nv) if k % 2 == 0
                 else rng.uniform(lower, upper))
        starts.append(robot.split(np.clip(theta, lower, upper)))
    bench = problem.problem
    box, mu, a = bench.box, bench.mu, bench.palm_radius
    assignments = []
    for pair in FACE_PAIRS:
        bound = face_pair_bound(box.size["xyz".index(pair[0][1])], mu, a)
        assignments += [(bound, pair), (bound, pair[::-1])]
    assignments.sort(key=lambda t: -t[0])
    best_margin, best_faces, plans = None, {}, 0
    for bound, pair in assignments:
        if bound <= 0.0 or (best_margin is not None and best_margin >= bound - params.stop_tolerance_m):
            continue
        for q_start in [None, *starts]:
            plan = planner.plan(dataclasses.replace(bench, faces=pair), q_start=q_start)
            plans += 1
            if plan.solver is None:  # refused before solving (too small a face, out of reach): a proof
                break
            if plan.success and (best_margin is None or plan.margin > best_margin):
                best_margin, best_faces = float(plan.margin), dict(plan.faces)
            if best_margin is not None and best_margin >= bound - params.stop_tolerance_m:
                break
    return Reference(best_margin is not None, best_margin, best_faces, plans, time.perf_counter() - t0,
                     planner_sources())


_PLANNER_FILES = ("plan.py", "candidates.py", "lazy_clearance.py", "grasp_plan.py", "problem.py", "nlp.py", "seeds.py",
                  "verification.py", "collision.py", "clearance.py", "spheres.py", "obstacles.py",
                  "geometry/margin.py", "geometry/paper3d.py", "kinematics.py", "robot_model.py", "box.py")


@functools.cache
def planner_sources() -> str:
    """Short hash of the planner's source files (a changed planner invalidates cached references).

    Computed once per process, right after importing the planner's modules, so that it
    describes the code that runs even if the files change later.
    """
    import planner
    from planner import plan  # noqa: F401 (imports the NLP, seeds, verification, collision modules)

    root = Path(planner.__file__).parent
    digest = hashlib.sha256()
    for name in _PLANNER_FILES:
        path = root / name
        digest.update(path.read_bytes() if path.is_file() else b"")
    return digest.hexdigest()[:12]


class ReferenceCache:
    """References of one robot, seed and parameters, stored as JSON in ``folder``.

    Args:
        folder: The output folder.
        robot: Robot setup name.
        seed: Suite seed.
        suite_key: :meth:`SuiteParams.key` of the suite.
        params: Reference parameters.
    """

    def __init__(self, folder: Path, robot: str, seed: int, suite_key: str, params: ReferenceParams) -> None:
        self.path = Path(folder) / f"reference-{robot_label(robot)}-seed{seed}-{suite_key}-{params.key()}.json"
        self.entries: dict[str, dict] = {}
        if self.path.is_file():
            try:
                self.entries = json.loads(self.path.read_text()).get("entries", {})
            except (json.JSONDecodeError, AttributeError):
                self.entries = {}  # a damaged cache is recomputed, not trusted
        self.sources = planner_sources()
        self.meta = {"robot": robot, "seed": seed, "suite": suite_key, "params": asdict(params),
                     "version": VERSION}

    def get(self, problem: BenchProblem, *, allow_stale: bool = False) -> Reference | None:
        """The cached reference of ``problem``, if its fingerprint matches and it was computed by this planner.

        A reference computed with other planner sources (:func:`planner_sources`) is stale:
        the NLP or the verification it relied on may have changed (``allow_stale`` accepts it).
        """
        entry = self.entries.get(problem.id)
        if entry is None or entry.get("fingerprint") != problem.fingerprint():
            return None
        ref = Reference(**entry["reference"])
        return ref if allow_stale or ref.planner_sources == self.sources else None

    def put(self, problem: BenchProblem, ref: Reference) -> None:
        """Store ``ref`` (call :meth:`save` to write the file)."""
        self.entries[problem.id] = {"fingerprint": problem.fingerprint(), "reference": ref.to_dict()}

    def save(self) -> None:
        """Write the cache file (atomically)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps({**self.meta, "entries": self.entries}, indent=1))
        tmp.replace(self.path)


def references(problems: list[BenchProblem], robot_name: str, seed: int, suite_key: str,
               params: ReferenceParams, folder: Path, progress=None, allow_stale: bool = False
               ) -> dict[str, Reference]:
    """The references of ``problems`` (all of one robot), from the cache or computed and cached.

    Args:
        problems: The problems.
        robot_name: Their robot setup.
        seed: Suite seed.
        suite_key: :meth:`SuiteParams.key`.
        params: Reference effort.
        folder: Output folder holding the cache.
        progress: Optional callable ``progress(done, total, label)``.
        allow_stale: Use cached references computed with other planner sources.
    """
    from ..plan import GraspPlanner, PlannerOptions

    cache = ReferenceCache(folder, robot_name, seed, suite_key, params)
    planner = None  # built only when a reference is not cached
    out, last_save = {}, time.perf_counter()
    for i, problem in enumerate(problems):
        ref = cache.get(problem, allow_stale=allow_stale)
        if ref is None:
            # a generous budget: the reference may be slow, not endless
            planner = planner or GraspPlanner(robot_name, PlannerOptions(time_budget_s=REFERENCE_BUDGET_S))
            ref = reference(problem, planner, seed, params)
            cache.put(problem, ref)
            if time.perf_counter() - last_save > 30.0:  # a killed run keeps most of its work
                cache.save()
                last_save = time.perf_counter()
        out[problem.id] = ref
        if progress is not None:
            progress(i + 1, len(problems), f"reference {robot_name}")
    cache.save()
    return out


def main(argv: list[str] | None = None) -> int:
    """Compute (and cache) the references of one robot's suite: ``python -m planner.benchmarks.reference``."""
    import argparse

    from .progress import Progress
    from .suite import SuiteParams, generate_suite

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--problems", type=int, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--starts", type=int, default=ReferenceParams().starts)
    parser.add_argument("--out", default="bench-out")
    args = parser.parse_args(argv)
    suite = SuiteParams()
    problems = generate_suite(args.robot, args.problems, args.seed, suite)
    with Progress() as bar:
        refs = references(problems, args.robot, args.seed, suite.key(), ReferenceParams(starts=args.starts),
                          Path(args.out), bar.update)
    print(f"{args.robot}: {sum(r.feasible for r in refs.values())}/{len(refs)} reference-feasible, "
          f"{sum(r.time_s for r in refs.values()):.0f} s of search")
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
