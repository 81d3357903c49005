"""``palmgrasp robots``: list the robot setups, or show one.

``palmgrasp robots`` lists the built-in setups (arms, joint counts, palm frames) from
their setup files; ``palmgrasp robots NAME`` (or ``palmgrasp robots path/to/setup.toml``)
builds the model, so every name and limit is checked against the URDF, and shows the
joints with their limits (``continuous`` for a joint without any) and rest posture, the
palm mounts, a warning for each palm whose normal points back into its own arm at rest
(:func:`planner.setup_check.palm_mount_warnings`), and the self-collision pairs: how many
are checked (arm against arm, against itself, against the fixed body), the SRDF that chose
them, and every pair that is *not* checked by the rule without an SRDF (adjacent links,
pairs in contact at the rest posture), so a user sees what the verification allows.
``--json`` prints the same information as JSON, every allowed pair (the SRDF's too) with
its reason. ``--view`` serves the setup at rest in meshcat (palm frames, normals, reach
spheres; :func:`planner.viz.scene.show_setup`) until Ctrl-C, ``--html FILE`` writes it as
a page; ``--meshes`` chooses the robot geometry.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ._output import add_viewer_arguments, check_outputs, json_errors

HELP = "list the robot setups, or show one (joints, limits, rest posture, palm mounts; --view/--html draw it)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``palmgrasp robots``."""
    parser.add_argument("robot", nargs="?", metavar="NAME_OR_FILE",
                        help="a built-in setup name or the path of a setup .toml file (omit to list them)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_viewer_arguments(parser, "the setup at rest (palm frames, normals, reach spheres)")


@json_errors("robots")
def run(args: argparse.Namespace) -> int:
    """List the setups or show (and draw) one; returns 0 (errors are raised as PlannerError)."""
    from ..exceptions import InputError

    if args.robot is None:
        if args.view or args.html:
            raise InputError("robots", "--view and --html draw one setup: name it (palmgrasp robots NAME --view)")
        info = list_setups()
        print(json.dumps(info, indent=2) if args.json else format_list(info))
        return 0
    check_outputs(args)  # bad output targets and ports fail before anything is drawn
    info = describe_robot(args.robot)
    print(json.dumps(info, indent=2) if args.json else format_robot(info))
    if args.html:
        from ..viz.scene import HTML_MESHES, save_setup_html

        size = save_setup_html(args.robot, args.html, meshes=args.meshes or HTML_MESHES)
        if not args.json:
            print(f"wrote {args.html} ({size / 1e6:.1f} MB)")
    if args.view:
        import sys

        from ..viz.scene import VIEW_MESHES, view_setup

        view_setup(args.robot, port=args.port, host=args.host, meshes=args.meshes or VIEW_MESHES,
                   announce=(lambda line: print(line, file=sys.stderr, flush=True)) if args.json else
                   (lambda line: print(line, flush=True)))
    return 0


# --------------------------------------------------------------------------------------
# Data


def list_setups() -> list[dict[str, Any]]:
    """Summary of every built-in setup, read from the setup files (no URDF is parsed)."""
    from ..robot_model import palm_frame_name
    from ..robot_setup import available_robots, load_setup

    out = []
    for name in available_robots():
        setup = load_setup(name)
        out.append({
            "name": name,
            "description": setup.description,
            "file": str(setup.file),
            "arms": [
                {"name": arm.name, "joints": len(arm.joints), "palm_frame": palm_frame_name(arm.name),
                 "palm_parent": arm.model_name(arm.palm.parent)}
                for arm in setup.arms
            ],
        })
    return out


def _xyz_rpy(T) -> tuple[list[float], list[float]]:
    import pinocchio as pin

    # "+ 0.0" turns -0.0 into 0.0 for display.
    return [float(v) + 0.0 for v in T[:3, 3]], [float(v) + 0.0 for v in pin.rpy.matrixToRpy(T[:3, :3])]


def _unit(joint_type: str) -> str:
    return "m" if joint_type.startswith(("JointModelP", "JointModelPrismatic")) else "rad"


def _bound(x: float) -> float | None:
    return None if math.isinf(x) else float(x)


def describe_robot(name_or_path: str) -> dict[str, Any]:
    """Everything ``palmgrasp robots NAME`` shows, as plain data (builds the model).

    Raises:
        RobotError: Unknown setup or any problem found while building the model.
    """
    from ..robot_model import load_robot
    from ..setup_check import palm_mount_warnings

    robot = load_robot(name_or_path)
    continuous = robot.continuous
    setup = robot.setup
    model = robot.model
    poses = robot.palm_poses(robot.rest)
    arms = []
    for arm_setup in setup.arms:
        arm = arm_setup.name
        joints = []
        for k, name in enumerate(arm_setup.model_joint_names):
            i = int(robot.arm_joint_indices[arm][k])
            jtype = model.joints[model.getJointId(name)].shortname()
            joints.append({"name": name, "index": i, "type": jtype, "unit": _unit(jtype),
                           "continuous": bool(continuous[i]),
                           "lower": _bound(robot.lower[i]), "upper": _bound(robot.upper[i]),
                           "rest": float(robot.rest[i]),
                           "overridden": arm_setup.joints[k] in arm_setup.limits})
        xyz, rpy = _xyz_rpy(robot.palms[arm].T_parent_palm)
        T = poses[arm]
        arms.append({
            "name": arm,
            "urdf": {"source": arm_setup.urdf.source, "path": arm_setup.urdf.path,
                     "file": str(arm_setup.urdf.file)},
            "prefix": arm_setup.prefix,
            "base": dict(zip(("xyz", "rpy"), _xyz_rpy(arm_setup.T_world_base), strict=True)),
            "joints": joints,
            "locked": {arm_setup.model_name(j): v for j, v in arm_setup.locked.items()},
            "palm": {
                "frame": robot.palms[arm].frame,
                "parent": robot.palms[arm].parent_frame,
                "mount": {"xyz": xyz, "rpy": rpy},
                "replaces": [arm_setup.model_name(link) for link in arm_setup.palm.replaces],
                "radius_m": arm_setup.palm.radius_m,
                "thickness_m": arm_setup.palm.thickness_m,
                "rest_position": [float(v) for v in T[:3, 3]],
                "rest_normal": [float(v) for v in T[:3, 2]],
            },
        })
    pairs = robot.collision_pairs
    return {
        "name": setup.name,
        "description": setup.description,
        "file": str(setup.file),
        "shared_urdf": setup.shared_urdf,
        "locked": dict(setup.locked),
        "nv": robot.nv,
        "arms": arms,
        "warnings": [w.message for w in palm_mount_warnings(robot)],
        "collision_pairs": {
            "srdf": [str(f) for f in pairs.srdf_files],
            "counts": pairs.counts(),
            "allowed": [p.to_dict() for p in pairs.allowed],
            "rest_collisions": [p.to_dict() for p in pairs.rest_collisions],
        },
    }


# --------------------------------------------------------------------------------------
# Text


def format_list(info: list[dict[str, Any]]) -> str:
    """Text of ``palmgrasp robots`` (ends with where example-robot-data's robots folder is)."""
    from ..robot_setup import example_robot_data_dir

    width = max((len(s["name"]) for s in info), default=4)
    lines = ["Built-in robot setups (palmgrasp robots NAME shows one; a setup file path works too):", ""]
    for s in info:
        lines.append(f"  {s['name']:<{width}}  {s['description']}")
        for arm in s["arms"]:
            lines.append(f"  {'':<{width}}    {arm['name']}: {arm['joints']} joints, palm frame "
                         f"{arm['palm_frame']} on {arm['palm_parent']}")
    lines += ["", "example-robot-data's robots folder (urdf source = \"example-robot-data\" paths are relative "
                  f"to it): {example_robot_data_dir()}"]
    return "\n".join(lines)


def _num(x: float | None, infinite: str) -> str:
    return f"{infinite:>8}" if x is None else f"{x:8.4f}"


def _vec(v: list[float]) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


def format_robot(info: dict[str, Any]) -> str:
    """Text of ``palmgrasp robots NAME``."""
    lines = [f"{info['name']}: {info['description']}", f"  setup file: {info['file']}"]
    if info["shared_urdf"]:
        urdf = info["arms"][0]["urdf"]
        lines.append(f"  URDF: {urdf['path']} ({urdf['source']}) -> {urdf['file']}")
        if info["locked"]:
            lines.append("  locked: " + ", ".join(f"{j} = {v:g}" for j, v in info["locked"].items()))
    lines.append(f"  joint vector: {info['nv']} values (both arms)")
    for arm in info["arms"]:
        lines.append("")
        lines.append(f"arm {arm['name']} ({len(arm['joints'])} joints)")
        if not info["shared_urdf"]:
            lines.append(f"  URDF: {arm['urdf']['path']} ({arm['urdf']['source']}) -> {arm['urdf']['file']}")
            lines.append(f"  prefix {arm['prefix']!r}, base xyz {_vec(arm['base']['xyz'])} m, "
                         f"rpy {_vec(arm['base']['rpy'])} rad")
        width = max(len(j["name"]) for j in arm["joints"])
        lines.append(f"  {'index':>5}  {'joint':<{width}}  {'lower':>8}  {'upper':>8}  {'rest':>8}  unit")
        for j in arm["joints"]:
            lo, hi = _num(j["lower"], "none"), _num(j["upper"], "none")
            if j.get("continuous"):
                lo, hi = "continuous", " " * 6  # one label across both columns (8 + 2 + 8)
            note = "  (override)" if j["overridden"] else ""
            lines.append(f"  {j['index']:>5}  {j['name']:<{width}}  {lo}  {hi}  {j['rest']:8.4f}  "
                         f"{j['unit']}{note}")
        if arm["locked"]:
            lines.append("  locked: " + ", ".join(f"{j} = {v:g}" for j, v in arm["locked"].items()))
        p = arm["palm"]
        lines.append(f"  palm frame {p['frame']} on {p['parent']}: mount xyz {_vec(p['mount']['xyz'])} m, "
                     f"rpy {_vec(p['mount']['rpy'])} rad; disk radius {p['radius_m']:g} m, "
                     f"thickness {p['thickness_m']:g} m")
        if p["replaces"]:
            lines.append(f"  palm replaces: {', '.join(p['replaces'])}")
        lines.append(f"  palm at rest (world): centre {_vec(p['rest_position'])} m, "
                     f"normal {_vec(p['rest_normal'])}")
    lines += ["", *_format_pairs(info["collision_pairs"])]
    if info.get("warnings"):
        lines.append("")
        lines += [f"warning: {w}" for w in info["warnings"]]
    return "\n".join(lines)


def _format_pairs(pairs: dict[str, Any]) -> list[str]:
    """The self-collision pairs: counts, the SRDF, and each pair allowed without one."""
    n = pairs["counts"]
    checked = n["checked_arms"] + n["checked_self"] + n["checked_body"]
    lines = [f"self-collision: {checked} geometry pairs checked ({n['checked_arms']} arm against arm, "
             f"{n['checked_self']} an arm against itself, {n['checked_body']} an arm against the fixed body)"]
    if pairs["srdf"]:
        lines.append(f"  SRDF: {', '.join(dict.fromkeys(pairs['srdf']))} ({n['allowed_srdf']} pairs disabled there)")
    else:
        lines.append("  no SRDF: every pair is checked but adjacent links and pairs in contact at the rest posture")
    others = [p for p in pairs["allowed"] if p["reason"] != "disabled by the SRDF"]
    if others:
        lines.append(f"  not checked ({len(others)}; no SRDF speaks of them):")
        lines += [f"    {p['first']} / {p['second']}: {p['reason']}" for p in others]
    for p in pairs["rest_collisions"]:
        lines.append(f"  WARNING: checked pair {p['first']} / {p['second']} is in collision at the rest posture")
    return lines
