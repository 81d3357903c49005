"""``palmgrasp check``: is a pair of palm poses a force-closure grasp configuration?

Reads two palm poses from a TOML or JSON file and/or options (without either, a built-in
example: ``--print-example`` shows it), runs the paper's corrected 3-D algorithm (:func:`planner.check_fcgc`), and
prints the verdict, the exact closure margin with the rim point that sets it, the
required friction and the paper's parameters; ``--json`` prints the same as JSON.

File format (TOML shown; JSON with the same keys works too)::

    palm_radius = 0.1          # [m]
    mu = 0.8                   # friction coefficient
    grasp = "outside-in"       # or "inside-out" (rear cones)

    [palm1]                    # pose of palm 1: centre [m], URDF roll-pitch-yaw [rad]
    position = [0.0, -0.2, 1.0]
    rpy = [-1.5707963267948966, 0.0, 0.0]

    [palm2]                    # ... or a 4x4 homogeneous matrix (z = normal towards the object)
    matrix = [[1, 0, 0, 0], [0, 0, 1, 0.2], [0, -1, 0, 1], [0, 0, 0, 1]]

Options override the file: ``--palm1-xyz`` replaces palm 1's position, ``--palm1-rpy``
its orientation (likewise for palm 2), ``--palm-radius``, ``--mu``, ``--grasp``. Without a
file the options must say everything (``--palm1-xyz``, ``--palm2-xyz``, ``--palm-radius``,
``--mu``) except the documented defaults, which the output lists: orientation ``0 0 0``
(normal +z) and ``--grasp outside-in``. Nothing is taken from the built-in example then.
``--view`` shows the two palms and their friction cones in meshcat (a local server on
127.0.0.1, ``--port`` or a free one) until Ctrl-C; ``--html FILE`` writes the scene as a
self-contained page (:mod:`planner.viz`).
Exit status: 0 for a completed check whatever the verdict, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..fields import Fields, read_document
from ._output import add_viewer_arguments, check_outputs, json_errors

HELP = "check whether two palm poses form a force-closure grasp configuration (FCGC)"

EXAMPLE_TOML = """\
# palmgrasp check: built-in example. Two palms of radius 0.1 m squeeze a 0.4 m wide box
# from -y and +y; palm 2 is 3 cm off-centre and tilted by 0.1 rad.
palm_radius = 0.1    # [m]
mu = 0.8
grasp = "outside-in"

[palm1]
position = [0.0, -0.2, 1.0]                # [m]
rpy = [-1.5707963267948966, 0.0, 0.0]      # [rad], normal +y

[palm2]
position = [0.03, 0.2, 1.0]
rpy = [1.5707963267948966, 0.0, 0.1]       # normal about -y, yawed 0.1 rad
"""

_TOP_KEYS = ("palm_radius", "mu", "grasp", "palm1", "palm2")
_PALM_KEYS = ("position", "rpy", "matrix")


@dataclass(frozen=True)
class CheckInputs:
    """What ``palmgrasp check`` checks.

    Attributes:
        T1: Pose of palm 1 (4x4) [m]. T2: Pose of palm 2 (4x4) [m].
        palm_radius: [m]. mu: Friction coefficient. grasp: ``"outside-in"`` or ``"inside-out"``.
        source: Where the poses came from: a file path (with the options that replaced
            some of it), the command-line options, or the built-in example.
        defaults: The documented defaults it took, as options (``"--palm2-rpy 0 0 0"``).
    """

    T1: np.ndarray
    T2: np.ndarray
    palm_radius: float
    mu: float
    grasp: str
    source: str
    defaults: tuple[str, ...] = ()


@dataclass(frozen=True)
class CheckOutcome:
    """The check's results: the paper algorithm's report, the margin details, mu*."""

    inputs: CheckInputs
    report: Any            # planner.FcgcReport
    details: Any           # planner.MarginDetails
    required_friction: float

    def to_dict(self) -> dict:
        """Plain-JSON form (``required_friction`` is None when no friction suffices)."""
        return {
            "is_fcgc": self.report.is_fcgc,
            "margin": self.report.margin,
            "required_friction": None if math.isinf(self.required_friction) else self.required_friction,
            "critical_palm": self.details.critical_palm,
            "critical_point": [float(v) for v in self.details.critical_point],
            "report": self.report.to_dict(),
            "inputs": {"T1": self.inputs.T1.tolist(), "T2": self.inputs.T2.tolist(),
                       "palm_radius": self.inputs.palm_radius, "mu": self.inputs.mu,
                       "grasp": self.inputs.grasp, "source": self.inputs.source,
                       "defaults": list(self.inputs.defaults)},
        }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the options of ``palmgrasp check``."""
    parser.add_argument("file", nargs="?", help="TOML or JSON file with the two palm poses "
                        "(default: a built-in example; --print-example shows the format)")
    for i in (1, 2):
        parser.add_argument(f"--palm{i}-xyz", nargs=3, metavar=("X", "Y", "Z"),
                            help=f"position of palm {i}'s centre [m]")
        parser.add_argument(f"--palm{i}-rpy", nargs=3, metavar=("R", "P", "Y"),
                            help=f"orientation of palm {i}, URDF roll-pitch-yaw [rad] (z = palm normal)")
    parser.add_argument("--palm-radius", metavar="A", help="palm radius [m]")
    parser.add_argument("--mu", metavar="MU", help="friction coefficient")
    parser.add_argument("--grasp", metavar="KIND", help="outside-in (default) or inside-out")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--print-example", action="store_true",
                        help="print the built-in example file (the file format) and exit")
    add_viewer_arguments(parser, "the palms and their friction cones", meshes=False)


@json_errors("check")
def run(args: argparse.Namespace) -> int:
    """Build the inputs, check, print; 0 whatever the verdict."""
    if args.print_example:
        print(EXAMPLE_TOML, end="")
        return 0
    check_outputs(args)  # bad output targets and ports fail before anything runs
    inputs = build_inputs(args)
    outcome = evaluate(inputs)
    print(json.dumps(outcome.to_dict(), indent=2) if args.json else format_text(outcome))
    scene = (inputs.T1, inputs.T2, inputs.palm_radius, inputs.mu)
    if args.html:
        from ..viz.scene import save_check_html

        size = save_check_html(*scene, args.html, grasp=inputs.grasp)
        if not args.json:
            print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
    if args.view:
        import sys

        from ..viz.scene import view_check

        announce = (lambda line: print(line, file=sys.stderr, flush=True)) if args.json else \
            (lambda line: print(line, flush=True))
        view_check(*scene, grasp=inputs.grasp, port=args.port, host=args.host, announce=announce)
    return 0


def _palm_pose(table: Fields) -> np.ndarray:
    """A palm pose from its table: ``position`` (+ ``rpy``) or ``matrix``."""
    from ..transforms import as_transform, make_transform, rpy_to_matrix

    table.allowed(_PALM_KEYS)
    if "matrix" in table:
        if "position" in table or "rpy" in table:
            raise table.error(None, "give either 'matrix' or 'position'/'rpy', not both")
        return table.validate("matrix", as_transform, table.matrix("matrix", 4, 4))
    if "position" not in table:
        raise table.error(None, "missing 'position' (or 'matrix')")
    rpy = table.vector("rpy", 3, (0.0, 0.0, 0.0), what=" (roll, pitch, yaw [rad])")
    return make_transform(rpy_to_matrix(*rpy), table.vector("position", 3, what=" (x, y, z [m])"))


_OPTIONS = ("palm1_xyz", "palm1_rpy", "palm2_xyz", "palm2_rpy", "palm_radius", "mu", "grasp")
_OPTIONS_ONLY = ("options only: give --palm1-xyz, --palm2-xyz, --palm-radius and --mu "
                 "(--palm1-rpy/--palm2-rpy default to 0 0 0, --grasp to outside-in), or a file")


def build_inputs(args: argparse.Namespace) -> CheckInputs:
    """Poses and parameters from the file and the options, or the built-in example when neither is given.

    With a file, options replace what it says; with options only, every pose and parameter
    must be given except the documented defaults (orientation 0 0 0, outside-in), which
    the output then lists. The built-in example is used only when there is neither.

    Raises:
        InputError: Unreadable file, unknown or missing keys or options, bad numbers or
            poses (an error from the file names the file and the key, one from an option
            the option).
    """
    import tomllib

    from ..exceptions import InputError
    from ..geometry.margin import GRASPS, as_grasp
    from ..transforms import as_transform, rpy_to_matrix
    from ..validation import parse_number

    given = [name for name in _OPTIONS if getattr(args, name) is not None]
    flags = ", ".join("--" + name.replace("_", "-") for name in given)
    if args.file:
        data, source = read_document(args.file, what="pose file"), str(args.file)
        source += f" with {flags}" if flags else ""
    elif given:
        data, source = {}, "command-line options"
    else:
        data, source = tomllib.loads(EXAMPLE_TOML), "built-in example (palmgrasp check --print-example)"
    fields = Fields(data, args.file or source).allowed(_TOP_KEYS)
    defaults = []
    # The options' own values first: a bad --mu is reported as such, whatever else is missing.
    radius = None if args.palm_radius is None else parse_number(args.palm_radius, "palm_radius", positive=True,
                                                                unit="m")
    mu = None if args.mu is None else parse_number(args.mu, "mu", positive=True)
    grasp = None if args.grasp is None else as_grasp(args.grasp)

    def missing(key: str, option: str, what: str) -> InputError:
        if args.file:
            return fields.error(key, f"missing: give {what} in the file or {option}")
        return InputError(option, f"missing; {_OPTIONS_ONLY}")

    poses = []
    for i in (1, 2):
        key, xyz, rpy = f"palm{i}", getattr(args, f"palm{i}_xyz"), getattr(args, f"palm{i}_rpy")
        if key in fields:
            T = _palm_pose(fields.table(key, what=" with 'position' (+ 'rpy') or 'matrix'"))
        elif xyz is not None:
            T = np.eye(4)
            if rpy is None:
                defaults.append(f"--{key}-rpy 0 0 0")
        else:
            raise missing(key, f"--{key}-xyz", f"[{key}]")
        if xyz is not None:
            T[:3, 3] = [parse_number(v, f"--{key}-xyz") for v in xyz]
        if rpy is not None:
            T[:3, :3] = rpy_to_matrix(*(parse_number(v, f"--{key}-rpy") for v in rpy))
        poses.append(as_transform(T, key))
    if radius is None:
        radius = fields.number("palm_radius", None, positive=True, unit="m")
    if mu is None:
        mu = fields.number("mu", None, positive=True)
    if radius is None:
        raise missing("palm_radius", "--palm-radius", "palm_radius")
    if mu is None:
        raise missing("mu", "--mu", "mu")
    if grasp is None:
        grasp = fields.choice("grasp", GRASPS, "outside-in")
    return CheckInputs(T1=poses[0], T2=poses[1], palm_radius=radius, mu=mu, grasp=grasp, source=source,
                       defaults=tuple(defaults))


def evaluate(inputs: CheckInputs) -> CheckOutcome:
    """Run the paper's corrected algorithm, the exact margin and the required friction."""
    from ..geometry.margin import closure_margin_details, required_friction
    from ..geometry.paper3d import check_fcgc

    kw = {"grasp": inputs.grasp}
    return CheckOutcome(
        inputs=inputs,
        report=check_fcgc(inputs.T1, inputs.T2, inputs.palm_radius, inputs.mu, **kw),
        details=closure_margin_details(inputs.T1, inputs.T2, inputs.palm_radius, inputs.mu, **kw),
        required_friction=required_friction(inputs.T1, inputs.T2, inputs.palm_radius, **kw))


_STEPS = {3: "step 3: inequalities 45 violated",
          4: "step 4 (step 5 with the palms swapped): palm 1 is not inside palm 2's cone",
          5: "step 5: palm 2 is not inside palm 1's cone"}


def format_text(outcome: CheckOutcome) -> str:
    """The human-readable summary printed by ``palmgrasp check``."""
    rep, det, inp = outcome.report, outcome.details, outcome.inputs
    p = det.critical_point
    mu_star = outcome.required_friction
    lines = [
        f"palmgrasp check: {inp.source} (palm radius {inp.palm_radius:g} m, mu {inp.mu:g}, {inp.grasp})",
        *([f"defaults used: {', '.join(inp.defaults)}"] if inp.defaults else []),
        f"verdict: {'FCGC' if rep.is_fcgc else 'not an FCGC'} "
        f"(paper's algorithm, section 5.2.3 as corrected; {_STEPS.get(rep.failed_step, 'all steps pass')})",
        f"closure margin: {rep.margin:+.6g} m, set by palm {det.critical_palm}'s rim point at "
        f"[{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}] m",
        "required friction: " + ("none suffices (a palm is not strictly in front of the other)"
                                 if math.isinf(mu_star) else
                                 f"mu* = {mu_star:.6g} (an FCGC for every mu above it)"),
    ]
    if rep.is_fcgc != (rep.margin > 0):
        lines.append("note: the configuration is on the FCGC boundary (|margin| ~ 0); the paper's "
                     "non-strict inequalities and the exact test differ there")
    lines.append("paper parameters (eqs 40-44, 69-78):")
    lines.append(f"  {'':18s}{'Z [m]':>10s}{'r [m]':>10s}{'alpha':>9s}{'beta':>9s}"
                 f"{'conic dist':>12s}  inside")
    for name, d in (("palm 2 in cone 1", rep.palm2_in_palm1), ("palm 1 in cone 2", rep.palm1_in_palm2)):
        lines.append(f"  {name:18s}{d.Z:10.4f}{d.r:10.4f}{d.alpha:9.4f}{d.beta:9.4f}"
                     f"{d.conic_distance:12.4f}  {'yes' if d.inside else 'no'}")
    return "\n".join(lines)
