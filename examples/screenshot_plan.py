"""Screenshot of a planned grasp, rendered by the project's own viewer in headless Chromium.

    python examples/screenshot_plan.py examples/images/baxter_plan.png            # default problem
    python examples/screenshot_plan.py out.png --problem NAME --meshes collision
    python examples/screenshot_plan.py out.png --plan plan.json                   # a saved plan, not re-planned
    python examples/screenshot_plan.py out.png --check                            # palms and cones only

Plans the problem (``planner.plan``; a problem file may name a setup file of your own
robot), or reads a saved plan (``palmgrasp plan --json``, ``planner.load_plan``) whose
robot is rebuilt from where the plan says it came from, writes the self-contained page of the scene
(``planner.viz.write_html``) to a temporary file, opens it in the system
Chromium (``/usr/bin/chromium``, through playwright) and saves a PNG.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from planner import viz
from planner.transforms import make_transform, rot_x


def draw_check(vis) -> None:
    """Two palms 0.4 m apart facing each other, slightly offset: an FCGC (no robot)."""
    T1 = make_transform(rot_x(-math.pi / 2), [0.0, -0.2, 0.3])
    T2 = make_transform(rot_x(math.pi / 2), [0.03, 0.2, 0.3])
    viz.show_check(T1, T2, 0.06, 0.5, vis)


def draw_plan(problem: str | None, meshes: str, saved: Path | None = None):
    from planner.grasp_plan import load_plan
    from planner.plan import GraspPlanner
    from planner.problem import DEFAULT_PROBLEM, load_problem

    if saved is not None:
        plan, name = load_plan(saved), str(saved)
    else:
        prob = load_problem(problem or DEFAULT_PROBLEM)
        plan, name = GraspPlanner(prob.robot).plan(prob), prob.name
    margin = "none" if plan.margin is None else f"{1000 * plan.margin:.1f} mm"
    print(f"plan {name}: success={plan.success} margin={margin} faces={plan.faces} {plan.reason}")
    return lambda vis: viz.show_plan(plan, vis, meshes=meshes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path, help="PNG file to write")
    parser.add_argument("--problem", help="problem file or built-in name (default: the built-in default)")
    parser.add_argument("--plan", type=Path, help="a saved plan (palmgrasp plan --json) to draw instead of planning")
    parser.add_argument("--meshes", choices=viz.MESHES, default="visual",
                        help="robot geometry (default: visual)")
    parser.add_argument("--check", action="store_true", help="palms and cones only, no planning and no robot")
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=800)
    args = parser.parse_args(argv)
    draw = draw_check if args.check else draw_plan(args.problem, args.meshes, args.plan)
    with tempfile.TemporaryDirectory() as tmp:
        html = Path(tmp) / "scene.html"
        size = viz.write_html(draw, html)
        n = viz.screenshot_html(html, args.output, width=args.width, height=args.height)
    print(f"wrote {args.output} ({n} objects; page {size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    from planner.exceptions import PlannerError

    try:
        sys.exit(main())
    except PlannerError as e:  # e.g. no Chromium or no playwright: one line and status 2
        print(f"screenshot_plan.py: error: {e}", file=sys.stderr)
        sys.exit(2)
