"""Which pairs of a robot's collision geometries are checked for self-collision: the robot's SRDF, or ours.

A robot collides with itself when an arm touches the other arm, itself, or the robot's
fixed body (torso, pelvis, legs, head, pedestal: the geometry no arm joint moves). Of
every pair of collision geometries of a :class:`~planner.robot_model.RobotModel`:

- pairs whose relative pose no arm joint changes are never checked: geometry of one link,
  of links joined by a fixed joint, and (after the locked joints are fixed) of the fixed
  body against itself; so is the geometry of the links a palm replaces (gone from the model);
- pairs within one URDF copy that has an SRDF (``srdf`` in the setup file) follow it: the
  pairs its ``disable_collisions`` name are allowed, every other one is checked. The SRDF
  is read by pinocchio (``addAllCollisionPairs`` then ``removeCollisionPairs`` on the
  copy's own model, before any prefix), so its link names are the URDF's;
- the other pairs (a copy without an SRDF, the two copies of a two-copy setup against each
  other, and the palm disks, which no SRDF knows) follow the rule an SRDF generator starts
  from: links next to each other in the URDF tree (one the parent of the other, fixed
  joints merged) are allowed, and so are pairs whose real geometry is in contact at the
  rest posture (coal); every other pair is checked.

The selection is a robot fact, computed once (:attr:`RobotModel.collision_pairs
<planner.robot_model.RobotModel.collision_pairs>`); the verification checks every checked
pair with coal on the real geometry (:mod:`planner.collision`) and the NLP keeps the
spheres of the same pairs apart (:mod:`planner.clearance`). ``palmgrasp robots FILE``
lists the allowed pairs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import coal
import pinocchio as pin

from .exceptions import RobotError

if TYPE_CHECKING:
    from .robot_model import RobotModel

__all__ = ["AllowedReason", "CollisionPairs", "GeometryPair", "PairKind", "PairRules", "collision_pairs",
           "copy_rules", "merge_rules"]


class PairKind(StrEnum):
    """Which parts of the robot a geometry pair joins."""

    ARMS = "arms"
    """One arm (its palm included) against the other."""
    SELF = "self"
    """An arm against itself."""
    BODY = "body"
    """An arm against the robot's fixed body (torso, pelvis, legs, head, pedestal, ...)."""


class AllowedReason(StrEnum):
    """Why a pair that could collide is not checked."""

    SRDF = "disabled by the SRDF"
    ADJACENT = "adjacent links"
    TOUCHING_AT_REST = "in contact at the rest posture"


@dataclass(frozen=True)
class GeometryPair:
    """Two collision geometries (names as in ``RobotModel.collision_model``) and what they join.

    Attributes:
        first: Name of one geometry (the first arm's before the second's, an arm's before the body's).
        second: Name of the other.
        kind: Arm against arm, against itself, or against the fixed body.
        reason: Why the pair is not checked (None for a checked pair).
    """

    first: str
    second: str
    kind: PairKind
    reason: AllowedReason | None = None

    @property
    def label(self) -> str:
        """``"first / second"``, as the verification names a pair."""
        return f"{self.first} / {self.second}"

    def to_dict(self) -> dict:
        """Plain JSON types."""
        out = {"first": self.first, "second": self.second, "kind": str(self.kind)}
        return out if self.reason is None else out | {"reason": str(self.reason)}


@dataclass(frozen=True)
class PairRules:
    """What the URDF copies say about geometry pairs, gathered while the model is built.

    Names are the merged model's (prefixed in a two-copy setup).

    Attributes:
        srdf_files: The SRDFs read.
        srdf_copy: Geometry name -> index of its URDF copy, for the copies that have an SRDF.
        srdf_disabled: The pairs those SRDFs disable.
        adjacent: The pairs on adjacent links (parent and child in their copy's URDF tree,
            links joined by fixed joints counted as one), the palm disks included.
    """

    srdf_files: tuple[Path, ...] = ()
    srdf_copy: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))
    srdf_disabled: frozenset[frozenset[str]] = frozenset()
    adjacent: frozenset[frozenset[str]] = frozenset()


def copy_rules(model: pin.Model, geometry: pin.GeometryModel, *, index: int, prefix: str, srdf: Path | None,
               palms: Mapping[str, str], where: str) -> PairRules:
    """The rules of one URDF copy, from its own (unprefixed, unreduced) model.

    Args:
        model: The copy's pinocchio model, as parsed from its URDF.
        geometry: Its collision geometry (not modified).
        index: The copy's index in the setup.
        prefix: The prefix its names get in the merged model.
        srdf: Its SRDF file, or None.
        palms: Palm geometry name (unprefixed: ``"<arm>_palm"``) -> the URDF link (frame) it is
            mounted on, for this copy's arms.
        where: Where the copy comes from (for error messages).

    Raises:
        RobotError: pinocchio cannot read the SRDF.
    """
    names = [obj.name for obj in geometry.geometryObjects]
    # Merged-model names: the copy's geometry prefixed, the palm disks as they are.
    joint_of = {prefix + obj.name: int(obj.parentJoint) for obj in geometry.geometryObjects}
    joint_of.update({palm: int(model.frames[model.getFrameId(parent)].parentJoint) for palm, parent in palms.items()})
    by_joint: dict[int, list[str]] = {}
    for name, j in joint_of.items():
        by_joint.setdefault(j, []).append(name)
    adjacent = set()
    for j, children in by_joint.items():
        for parent in by_joint.get(int(model.parents[j]), []) if j > 0 else []:
            adjacent |= {frozenset((parent, child)) for child in children}
    disabled: set[frozenset[str]] = set()
    srdf_copy: dict[str, int] = {}
    if srdf is not None:
        pairs = geometry.copy()
        pairs.addAllCollisionPairs()
        before = {(p.first, p.second) for p in pairs.collisionPairs}
        try:
            pin.removeCollisionPairs(model, pairs, str(srdf), False)
        except (RuntimeError, ValueError) as e:
            raise RobotError(f"{where}: pinocchio cannot read the SRDF {srdf}: {e}") from e
        after = {(p.first, p.second) for p in pairs.collisionPairs}
        disabled = {frozenset((prefix + names[a], prefix + names[b])) for a, b in before - after}
        srdf_copy = {prefix + n: index for n in names}
    return PairRules(srdf_files=() if srdf is None else (srdf,), srdf_copy=MappingProxyType(srdf_copy),
                     srdf_disabled=frozenset(disabled), adjacent=frozenset(adjacent))


def merge_rules(rules: Iterable[PairRules]) -> PairRules:
    """The rules of a setup from those of its copies."""
    rules = list(rules)
    srdf_copy: dict[str, int] = {}
    for r in rules:
        srdf_copy.update(r.srdf_copy)
    return PairRules(srdf_files=tuple(f for r in rules for f in r.srdf_files),
                     srdf_copy=MappingProxyType(srdf_copy),
                     srdf_disabled=frozenset().union(*(r.srdf_disabled for r in rules)),
                     adjacent=frozenset().union(*(r.adjacent for r in rules)))


@dataclass(frozen=True)
class CollisionPairs:
    """The self-collision pairs of a robot (see the module docstring for the rules).

    Attributes:
        checked: The pairs the verification checks and the NLP keeps apart.
        allowed: The pairs that could touch but are not checked, each with its reason.
        rigid: How many pairs are left out because no arm joint moves one against the other.
        srdf_files: The SRDFs that defined the pairs (empty: the rule without an SRDF).
        rest_collisions: Checked pairs that intersect at the rest posture (a setup whose
            SRDF misses a pair, or whose rest posture is in collision; shown by
            ``palmgrasp robots``).
    """

    checked: tuple[GeometryPair, ...]
    allowed: tuple[GeometryPair, ...]
    rigid: int
    srdf_files: tuple[Path, ...]
    rest_collisions: tuple[GeometryPair, ...]

    def of_kind(self, kind: PairKind) -> tuple[GeometryPair, ...]:
        """The checked pairs of one kind."""
        return tuple(p for p in self.checked if p.kind is kind)

    def counts(self) -> dict[str, int]:
        """Checked pairs per kind, allowed pairs per reason, and the rigid ones (for reports)."""
        out = {f"checked_{k}": len(self.of_kind(k)) for k in PairKind}
        out |= {f"allowed_{r.name.lower()}": sum(p.reason is r for p in self.allowed) for r in AllowedReason}
        return out | {"rigid": self.rigid}


def collision_pairs(robot: RobotModel, rules: PairRules) -> CollisionPairs:
    """Select ``robot``'s self-collision pairs by ``rules`` (read it as ``robot.collision_pairs``)."""
    geom = robot.collision_model
    objects = list(geom.geometryObjects)
    arm_of_joint = {j: arm for arm in robot.arms for j in robot.arm_chain[arm]}
    arm_of = [arm_of_joint.get(int(obj.parentJoint)) for obj in objects]
    order = {arm: k for k, arm in enumerate(robot.arms)}
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, robot.configuration(robot.rest))
    request = coal.CollisionRequest()

    def collide_at_rest(a: int, b: int) -> bool:
        Ta, Tb = gdata.oMg[a], gdata.oMg[b]
        return coal.collide(objects[a].geometry, coal.Transform3s(Ta.rotation, Ta.translation),
                            objects[b].geometry, coal.Transform3s(Tb.rotation, Tb.translation),
                            request, coal.CollisionResult()) > 0

    checked, allowed, rest, rigid = [], [], [], 0
    for a in range(len(objects)):
        for b in range(a + 1, len(objects)):
            if int(objects[a].parentJoint) == int(objects[b].parentJoint):
                rigid += 1  # one rigid body (one link, fixed joints, or the locked fixed body)
                continue
            # An arm's geometry first, the first arm's before the second's.
            i, j = sorted((a, b), key=lambda g: (order.get(arm_of[g], len(order)), g))
            kind = (PairKind.BODY if arm_of[j] is None else
                    PairKind.SELF if arm_of[i] == arm_of[j] else PairKind.ARMS)
            ni, nj = objects[i].name, objects[j].name
            key = frozenset((ni, nj))
            copy = rules.srdf_copy.get(ni)
            if copy is not None and rules.srdf_copy.get(nj) == copy:
                reason = AllowedReason.SRDF if key in rules.srdf_disabled else None
            elif key in rules.adjacent:
                reason = AllowedReason.ADJACENT
            elif collide_at_rest(i, j):
                reason = AllowedReason.TOUCHING_AT_REST
            else:
                reason = None
            if reason is not None:
                allowed.append(GeometryPair(ni, nj, kind, reason))
                continue
            pair = GeometryPair(ni, nj, kind)
            checked.append(pair)
            if copy is not None and collide_at_rest(i, j):
                rest.append(pair)
    return CollisionPairs(checked=tuple(checked), allowed=tuple(allowed), rigid=rigid,
                          srdf_files=rules.srdf_files, rest_collisions=tuple(rest))
