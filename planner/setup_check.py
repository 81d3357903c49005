"""Checks of a robot setup at its rest posture that point at a mounting mistake before any planning.

A palm's normal (the z axis of its frame, :attr:`planner.robot_model.Palm.T_parent_palm`)
must point away from its own arm, towards the object. A mount turned 90 degrees or
flipped puts the arm's own links where the object would have to be, and the planner can
only find that out by failing (a collision of the wrist with the box, after every
candidate was solved). :func:`palm_mount_warnings` finds it at once: it puts a cylinder
of the palm's radius in front of each palm at rest (from :data:`FRONT_GAP_M` to
:data:`FRONT_DEPTH_M` along the normal) and reports the arm's own collision geometry
inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .robot_model import RobotModel

__all__ = ["FRONT_DEPTH_M", "FRONT_GAP_M", "MountWarning", "palm_mount_warnings"]

FRONT_GAP_M = 0.005
"""Start [m] of the checked region in front of the palm's contact face."""
FRONT_DEPTH_M = 0.15
"""End [m] of the checked region along the palm normal (where a box face would be)."""


@dataclass(frozen=True)
class MountWarning:
    """A palm whose normal points back into its own arm at rest.

    Attributes:
        arm: The arm.
        links: The links of that arm whose collision geometry lies in front of its palm.
        normal: The palm normal at rest (world frame).
        message: One line for people.
    """

    arm: str
    links: tuple[str, ...]
    normal: tuple[float, float, float]
    message: str


def palm_mount_warnings(robot: RobotModel) -> list[MountWarning]:
    """The palms whose normal points back into their own arm at the rest posture.

    For each arm: the links moved by that arm's joints whose collision geometry (the palm
    disk excluded) intersects the cylinder of the palm's radius between
    :data:`FRONT_GAP_M` and :data:`FRONT_DEPTH_M` in front of the palm at rest.
    """
    model, geom = robot.model, robot.collision_model
    data, gdata = model.createData(), pin.GeometryData(geom)
    pin.updateGeometryPlacements(model, data, geom, gdata, robot.configuration(robot.rest))
    poses = robot.palm_poses(robot.rest)
    request = coal.CollisionRequest()
    out = []
    for arm in robot.arms:
        palm = robot.palms[arm]
        chain = set(robot.arm_chain[arm])
        length = FRONT_DEPTH_M - FRONT_GAP_M
        front = np.array(poses[arm])
        front[:3, 3] += (FRONT_GAP_M + 0.5 * length) * front[:3, 2]
        cylinder, tf = coal.Cylinder(palm.radius_m, length), coal.Transform3s(front[:3, :3], front[:3, 3])
        hits = []
        for gid, obj in enumerate(geom.geometryObjects):
            if obj.name == palm.frame or int(obj.parentJoint) not in chain:
                continue
            M = gdata.oMg[gid]
            if coal.collide(cylinder, tf, obj.geometry, coal.Transform3s(M.rotation, M.translation), request,
                            coal.CollisionResult()) > 0:
                hits.append(model.frames[obj.parentFrame].name)
        hits = list(dict.fromkeys(hits))  # links, in model order (a link may hold several geometries)
        if hits:
            n = tuple(float(v) + 0.0 for v in np.round(poses[arm][:3, 2], 3))
            shown = ", ".join(hits[:4]) + (f" and {len(hits) - 4} more" if len(hits) > 4 else "")
            out.append(MountWarning(
                arm=arm, links=tuple(hits), normal=n,
                message=(f"the {arm} palm's normal {list(n)} points back into its own arm at rest: "
                         f"{shown} within {FRONT_DEPTH_M:g} m in front of the palm; check "
                         f"arms.{arm}.palm.mount (its z axis must point away from the arm, towards the object) "
                         f"or arms.{arm}.palm.replaces (the links the palm takes the place of)")))
    return out
