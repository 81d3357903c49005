"""``palmgrasp map``: a graspability map over a grid of box positions (and optionally yaws and sizes).

The target is a robot (a built-in setup name or a setup file: the box is a
``--size`` box, default a 30 cm cube, with ``--mu`` and ``--palm-radius``, centred on
the robot's workspace: the midpoint of its palms at rest) or a problem (a built-in
name or a problem file: its box, mu, palm, obstacles and forced faces, its robot). The
box is moved over ``--grid N`` x N cell centres spanning ``--half-width`` [m] about the
base position (or ``--x MIN MAX`` / ``--y MIN MAX``) at the height ``--z`` (default the
base box's), for each of ``--yaws`` [rad] and ``--sizes``. Every cell is planned on
``--workers N`` local processes (default: every CPU) or on the Dask cluster whose
scheduler is at ``--scheduler ADDRESS``.

Written to ``--out`` (default ``map-out``): ``map.json`` (the grid, the base problem and
every cell: verdict, margin, required friction, faces, reason), ``map.csv`` (one row per
cell), ``map.png`` (heat maps; needs matplotlib, the ``batch`` extra) and ``map.html``
(the cells as tiles in the robot's workspace, a meshcat page that opens offline).
Exit status: 0 when every file was written, 1 when the map was computed but an output
needs a missing package (the message names the extra), 2 for bad input, 130 after Ctrl-C
(the workers stopped, nothing written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..exceptions import InputError, PlannerError
from ..extras import require

HELP = "map where a robot can grasp a box over a grid of positions (JSON, CSV, PNG heat map, meshcat page)"

DEFAULT_SIZE_M = (0.30, 0.30, 0.30)
"""The box of a map of a robot (no problem given) [m]."""
DEFAULT_MU = 0.5
DEFAULT_PALM_RADIUS_M = 0.06
DEFAULT_HALF_WIDTH_M = 0.5
DEFAULT_OUT = "map-out"
SCHEDULER_TIMEOUT = "10s"
"""How long ``--scheduler`` tries to reach the scheduler."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp map``."""
    parser.add_argument("target", metavar="ROBOT_OR_PROBLEM",
                        help="a built-in robot or problem name, a robot setup file or a problem file")
    parser.add_argument("--grid", metavar="N", default="10", help="cells per side (N, or NXxNY); default 10")
    parser.add_argument("--half-width", metavar="M", help=f"half width [m] of the square about the base box "
                                                          f"position (default {DEFAULT_HALF_WIDTH_M})")
    parser.add_argument("--x", nargs=2, metavar=("MIN", "MAX"), help="first and last cell centre along x [m]")
    parser.add_argument("--y", nargs=2, metavar=("MIN", "MAX"), help="first and last cell centre along y [m]")
    parser.add_argument("--z", metavar="Z", help="height of the box centre [m] (default: the base box's)")
    parser.add_argument("--yaws", metavar="Y1,Y2,...", default="0",
                        help="turns about the world z axis [rad] on top of the base orientation (default 0)")
    parser.add_argument("--sizes", metavar="SXxSYxSZ,...",
                        help="box sizes [m], e.g. 0.3x0.4x0.3,0.2x0.2x0.2 (default: the base box's)")
    parser.add_argument("--size", metavar="SXxSYxSZ", help="box size [m] of a robot's map (default 0.3x0.3x0.3)")
    parser.add_argument("--mu", metavar="MU", help=f"friction coefficient (default: the problem's, or {DEFAULT_MU})")
    parser.add_argument("--palm-radius", metavar="A",
                        help=f"palm radius [m] (default: the problem's, or {DEFAULT_PALM_RADIUS_M})")
    parser.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", metavar="N", help="local worker processes (default: every CPU)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="plan on the Dask cluster of this scheduler (tcp://host:8786; needs the batch extra)")
    parser.add_argument("--no-html", action="store_true", help="do not write the meshcat page map.html")


def run(args: argparse.Namespace) -> int:
    """Compute and write the map; returns 0 (1 when an output needs a missing package)."""
    from ..graspability import MISSING_MATPLOTLIB, graspability_map

    base = _base_problem(args)
    grid = _grid(args, base)
    workers = None if args.workers is None else _whole(args.workers, "--workers")
    out = Path(args.out)
    client = _dask_client(args.scheduler) if args.scheduler else None
    try:
        grasp_map = graspability_map(base, grid, executor=client, workers=workers, progress=not args.quiet)
    except KeyboardInterrupt:  # the local workers are already stopped; the cluster's tasks are cancelled
        print("palmgrasp map: interrupted, nothing written", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    written = grasp_map.write(out, png=False)
    missing = None
    try:
        grasp_map.save_png(out / "map.png")
        written["png"] = out / "map.png"
    except PlannerError as e:
        if str(e) != MISSING_MATPLOTLIB:
            raise
        missing = str(e)
    if not args.no_html:
        from ..viz.graspability import save_map_html

        save_map_html(grasp_map, out / "map.html")
        written["html"] = out / "map.html"
    n_sizes, n_yaws, nx, ny = grid.shape
    layers = "" if n_sizes * n_yaws == 1 else f" x {n_sizes} size(s) x {n_yaws} yaw(s)"
    print(f"{grasp_map.robot}: {grasp_map.verified}/{len(grasp_map.cells)} cells verified ({nx} x {ny} grid{layers}; "
          f"x {grid.x_m[0]:.3f}..{grid.x_m[-1]:.3f} m, y {grid.y_m[0]:.3f}..{grid.y_m[-1]:.3f} m, "
          f"z {grid.z_m:.3f} m) in {grasp_map.time_s:.1f} s on {grasp_map.workers}")
    print("wrote " + ", ".join(str(p) for p in written.values()))
    if missing:
        print(f"palmgrasp map: map.png not written: {missing}", file=sys.stderr)
        return 1
    return 0


def _base_problem(args: argparse.Namespace):
    """The problem whose box the map moves: the target problem, or a default box for the target robot."""
    import dataclasses

    from ..box import Box
    from ..fields import read_document
    from ..problem import GraspProblem, available_problems, load_problem
    from ..robot_setup import available_robots
    from ..transforms import make_transform
    from ..validation import parse_number

    target = args.target
    is_file = target.endswith((".toml", ".json")) or "/" in target
    if target in available_robots() or (is_file and "arms" in read_document(target, what="robot setup or problem")):
        size = _size(args.size, "--size") if args.size else DEFAULT_SIZE_M
        from ..batch import robot_source
        from ..benchmarks.suite import workspace

        source = robot_source(target)
        centre = workspace(source).centre
        base = GraspProblem(box=Box(size, make_transform(None, centre)), mu=DEFAULT_MU,
                            palm_radius=DEFAULT_PALM_RADIUS_M, robot=source, name=f"{Path(source).stem}_map",
                            description=f"graspability map of {source}")
    elif target in available_problems() or is_file:
        base = load_problem(target)
        if args.size:
            base = dataclasses.replace(base, box=Box(_size(args.size, "--size"), base.box.pose))
        if base.robot is None:
            raise InputError(f"{target}: robot", "missing: name the robot setup the problem is for")
    else:
        raise InputError("ROBOT_OR_PROBLEM", f"{target!r} is neither a built-in robot ({', '.join(available_robots())}"
                                             f") nor a built-in problem (palmgrasp plan --list) nor a .toml/.json file")
    changes = {}
    if args.mu is not None:
        changes["mu"] = parse_number(args.mu, "--mu", positive=True)
    if args.palm_radius is not None:
        changes["palm_radius"] = parse_number(args.palm_radius, "--palm-radius", positive=True, unit="m")
    return dataclasses.replace(base, **changes) if changes else base


def _grid(args: argparse.Namespace, base):
    from ..graspability import MapGrid
    from ..validation import parse_number

    parts = args.grid.lower().split("x")
    if len(parts) not in (1, 2):
        raise InputError("--grid", f"expected N or NXxNY, got {args.grid!r}")
    nx, ny = (_whole(parts[0], "--grid"), _whole(parts[-1], "--grid"))
    cx, cy, cz = (float(v) for v in base.box.pose[:3, 3])
    half = DEFAULT_HALF_WIDTH_M if args.half_width is None else parse_number(args.half_width, "--half-width",
                                                                             positive=True, unit="m")
    x, y = ((c - half, c + half) if given is None else _span(given, option)
            for c, given, option in ((cx, args.x, "--x"), (cy, args.y, "--y")))
    z = cz if args.z is None else parse_number(args.z, "--z", unit="m")
    yaws = tuple(parse_number(v, "--yaws", unit="rad") for v in args.yaws.split(","))
    sizes = () if args.sizes is None else tuple(_size(s, "--sizes") for s in args.sizes.split(","))
    return MapGrid.spans(x, y, z, nx, ny, yaws_rad=yaws, sizes_m=sizes)


def _span(texts: list[str], option: str) -> tuple[float, float]:
    """First and last cell centre [m], written as text."""
    from ..validation import parse_number

    lo, hi = (parse_number(v, option, unit="m") for v in texts)
    if not lo < hi:
        raise InputError(option, f"expected MIN MAX with MIN < MAX, got {' '.join(texts)}")
    return lo, hi


def _whole(text: str, option: str) -> int:
    """A whole number >= 1 written as text."""
    try:
        value = int(text.strip())
    except ValueError:
        value = 0
    if value < 1:
        raise InputError(option, f"expected a whole number >= 1, got {text!r}")
    return value


def _size(text: str, option: str) -> tuple[float, float, float]:
    from ..validation import parse_number

    parts = text.lower().split("x")
    if len(parts) != 3:
        raise InputError(option, f"expected a size SXxSYxSZ in metres (e.g. 0.3x0.4x0.3), got {text!r}")
    return tuple(parse_number(p.strip(), option, positive=True, unit="m") for p in parts)


def _dask_client(address: str):
    """A client of the Dask scheduler at ``address``.

    Raises:
        PlannerError: dask.distributed is not installed, or the scheduler cannot be reached.
    """
    Client = require("dask.distributed", "--scheduler").Client
    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as e:
        raise PlannerError(f"cannot reach the Dask scheduler at {address!r}: {e}") from e
