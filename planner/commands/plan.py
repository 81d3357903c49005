"""``palmgrasp plan``: plan a verified two-palm grasp for a problem file, a built-in problem, stdin or flags.

Where the problem comes from:

- ``palmgrasp plan [NAME | FILE]``: a built-in problem (default ``baxter_carton``) or a
  ``.toml``/``.json`` problem file;
- ``palmgrasp plan -``: a problem document (TOML or JSON, same keys) read from stdin;
- ``palmgrasp plan --box-size SX SY SZ --box-xyz X Y Z [--box-rpy R P Y]``: a problem
  from the flags alone; ``--mu``, ``--palm-radius`` and ``--robot`` default to
  :func:`planner.plan_grasp`'s (0.5, 0.06 m, ``baxter``) and the output says which
  defaults it used.

With a problem (built-in, file or stdin) the same flags replace its fields (``--box-xyz``
moves its box, ``--mu 0.8`` changes its friction, ...). ``--json`` prints the plan as
JSON (``GraspPlan.to_dict()``; an error as a JSON error object, :mod:`._output`).

Exit status: 0 when a verified grasp was found, 1 when none was (the summary says why),
2 for bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys

from ._output import add_viewer_arguments, check_outputs, json_errors

HELP = "plan a verified force-closure grasp for a problem (default: the built-in carton for Baxter)"

DEFAULT_ROBOT = "baxter"
DEFAULT_MU = 0.5
DEFAULT_PALM_RADIUS_M = None
"""The palm radius when none is given: None, the robot's own palm (``RobotModel.palms[arm].radius_m``)."""
"""The defaults of a problem given by flags alone: those of :func:`planner.plan_grasp`."""

COMMAND_LINE = "command-line"
"""The name of a problem made from the flags alone."""

logger = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp plan``."""
    from ..problem import DEFAULT_PROBLEM

    parser.add_argument("problem", nargs="?", default=None,
                        help=f"a built-in problem name, a .toml/.json problem file, or - to read one from stdin "
                             f"(default: {DEFAULT_PROBLEM}, or the --box-* flags); --list shows the built-in ones")
    parser.add_argument("--list", action="store_true", help="list the built-in problems and exit")
    box = parser.add_argument_group("the problem on the command line (or changes to the given one)")
    box.add_argument("--box-size", nargs=3, metavar=("SX", "SY", "SZ"),
                     help="box edge lengths along its own axes [m]")
    box.add_argument("--box-xyz", nargs=3, metavar=("X", "Y", "Z"), help="box centre in the world frame [m]")
    box.add_argument("--box-rpy", nargs=3, metavar=("R", "P", "Y"),
                     help="box orientation, URDF roll-pitch-yaw [rad] (default 0 0 0)")
    box.add_argument("--mu", metavar="MU", help=f"friction coefficient (default {DEFAULT_MU:g})")
    box.add_argument("--palm-radius", metavar="A",
                     help="contact radius of the palms [m], at most the robot's palm radius (default: the palm's)")
    box.add_argument("--robot", metavar="NAME_OR_FILE",
                     help=f"a built-in robot setup or a setup file (default {DEFAULT_ROBOT})")
    box.add_argument("--table-height", metavar="Z", help="a table (support plane) at z = Z [m]")
    parser.add_argument("--faces", metavar="F1,F2",
                        help="force the face of each arm, in the robot's arm order, e.g. --faces=+y,-y")
    parser.add_argument("--mass", metavar="KG", help="the object's mass [kg]: plan postures that hold it (issue 15)")
    parser.add_argument("--com", metavar="X,Y,Z", help="its centre of mass in the box frame [m] (default: the centre)")
    parser.add_argument("--json", action="store_true", help="print the plan as JSON (GraspPlan.to_dict())")
    add_viewer_arguments(parser, "the plan's scene")


@json_errors("plan")
def run(args: argparse.Namespace) -> int:
    """Plan, print, optionally show; returns 0 for a verified grasp, 1 otherwise."""
    from ..exceptions import InputError
    from ..plan import GraspPlanner
    from ..problem import available_problems, load_problem
    from ..setup_check import palm_mount_warnings

    if args.list:
        for name in available_problems():
            print(f"{name:24s} {load_problem(name).description}")
        return 0
    problem, defaults = build_problem(args)
    if args.mass is not None or args.com is not None:  # issue 15: the load
        from ..validation import parse_number

        mass = problem.mass_kg if args.mass is None else parse_number(args.mass, "mass", nonnegative=True, unit="kg")
        com = problem.com_box_m if args.com is None else tuple(
            parse_number(v, "com", unit="m") for v in args.com.split(","))
        problem = dataclasses.replace(problem, mass_kg=mass, com_box_m=com)
    if problem.robot is None:
        where = problem.source_file or problem.name or "problem"
        raise InputError(f"{where}: robot", "missing: name the robot setup the problem is for (or --robot)")
    check_outputs(args)  # bad output targets and ports fail before planning
    planner = GraspPlanner(problem.robot)
    for warning in palm_mount_warnings(planner.robot):
        logger.warning("%s", warning.message)
    plan = planner.plan(problem)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2), flush=True)  # before --view serves (a pipe reads it now)
    else:
        print(f"problem {problem.name}: {problem.description}" if problem.description else f"problem {problem.name}")
        if defaults:
            print("defaults used: " + ", ".join(defaults))
        print(plan.summary())
    if args.html:
        from ..viz.scene import HTML_MESHES, save_plan_html

        size = save_plan_html(plan, args.html, meshes=args.meshes or HTML_MESHES)
        if not args.json:
            print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
    if args.view:
        from ..viz.scene import VIEW_MESHES, view_plan

        view_plan(plan, port=args.port, host=args.host, meshes=args.meshes or VIEW_MESHES,
                  announce=(lambda line: print(line, file=sys.stderr, flush=True)) if args.json else print)
    return 0 if plan.success else 1


def build_problem(args: argparse.Namespace):
    """The problem the options describe, and the defaults it took (``["mu 0.5", ...]``, for the output).

    Raises:
        InputError: A bad flag value, a problem from flags without ``--box-size`` or
            ``--box-xyz``, or any error of the problem file or stdin document.
    """
    from ..box import Box
    from ..exceptions import InputError
    from ..problem import DEFAULT_PROBLEM, GraspProblem, load_problem
    from ..transforms import pose_from_xyz_rpy
    from ..validation import parse_number

    size = _triple(args.box_size, "--box-size", positive=True, unit="m")
    xyz = _triple(args.box_xyz, "--box-xyz", unit="m")
    rpy = _triple(args.box_rpy, "--box-rpy")
    mu = None if args.mu is None else parse_number(args.mu, "--mu", positive=True)
    radius = None if args.palm_radius is None else parse_number(args.palm_radius, "--palm-radius", positive=True,
                                                                 unit="m")
    table = None if args.table_height is None else parse_number(args.table_height, "--table-height", unit="m")
    defaults: list[str] = []
    if args.problem is None and (size is not None or xyz is not None):
        missing = [flag for flag, value in (("--box-size", size), ("--box-xyz", xyz)) if value is None]
        if missing:
            raise InputError(missing[0], "missing: a problem on the command line needs --box-size SX SY SZ and "
                                         "--box-xyz X Y Z (--box-rpy, --mu, --palm-radius, --robot are optional)")
        if rpy is None:
            defaults.append("--box-rpy 0 0 0")
        if mu is None:
            mu = DEFAULT_MU
            defaults.append(f"--mu {DEFAULT_MU:g}")
        if radius is None:
            defaults.append("the robot's palm radius")
        robot = args.robot
        if robot is None:
            robot = DEFAULT_ROBOT
            defaults.append(f"--robot {DEFAULT_ROBOT}")
        from ..obstacles import Obstacles

        box = Box(size=size, pose=pose_from_xyz_rpy(xyz, rpy if rpy is not None else (0.0, 0.0, 0.0)))
        problem = GraspProblem(box=box, mu=mu, palm_radius=radius, robot=robot, name=COMMAND_LINE,
                               obstacles=Obstacles(table_height_m=table),
                               description="a box given by --box-size/--box-xyz")
    else:
        problem = read_stdin() if args.problem == "-" else load_problem(args.problem or DEFAULT_PROBLEM)
        changes: dict = {}
        if size is not None or xyz is not None or rpy is not None:
            pose = problem.box.pose.copy()
            if xyz is not None:
                pose[:3, 3] = xyz
            if rpy is not None:
                pose[:3, :3] = pose_from_xyz_rpy((0.0, 0.0, 0.0), rpy)[:3, :3]
            changes["box"] = Box(size=size if size is not None else problem.box.size, pose=pose)
        if mu is not None:
            changes["mu"] = mu
        if radius is not None:
            changes["palm_radius"] = radius
        if args.robot is not None:
            changes["robot"] = args.robot
        if table is not None:
            changes["obstacles"] = dataclasses.replace(problem.obstacles, table_height_m=table)
        problem = dataclasses.replace(problem, **changes) if changes else problem
    if args.faces:
        problem = dataclasses.replace(problem, faces=tuple(f.strip() for f in args.faces.split(",")))
    return problem, defaults


STDIN = "<stdin>"
"""What a problem read from stdin is called in error messages."""


def read_stdin():
    """A problem document from stdin: JSON when it starts with ``{``, TOML otherwise.

    Raises:
        InputError: Empty, too long (:data:`planner.fields.MAX_BYTES`), not UTF-8, not
            valid TOML/JSON, or any problem key missing, unknown or out of range
            (the message names ``<stdin>`` and the key).
    """
    from ..exceptions import InputError
    from ..fields import MAX_BYTES
    from ..problem import GraspProblem

    stream = getattr(sys.stdin, "buffer", None)  # a text stream without one (a test's StringIO) is read as text
    data = stream.read(MAX_BYTES + 1) if stream is not None else sys.stdin.read(MAX_BYTES + 1).encode("utf-8")
    if len(data) > MAX_BYTES:
        raise InputError(STDIN, f"longer than {MAX_BYTES} bytes; a problem document is a few hundred")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InputError(STDIN, f"not valid UTF-8 at byte offset {e.start} ({e.reason})") from e
    if not text.strip():
        raise InputError(STDIN, "empty: pipe a problem document (TOML or JSON) into palmgrasp plan -")
    read = GraspProblem.from_json if text.lstrip().startswith("{") else GraspProblem.from_toml
    return read(text, where=STDIN, name="stdin")


def _triple(values: list[str] | None, flag: str, **bounds: object) -> tuple[float, float, float] | None:
    from ..validation import parse_number

    if values is None:
        return None
    return tuple(parse_number(v, flag, **bounds) for v in values)  # type: ignore[return-value]
