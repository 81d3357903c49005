"""Tests of planner.collision_pairs: which geometry pairs a robot checks for self-collision.

The selection itself is compared with pinocchio's own SRDF reader on the unreduced URDF for all five setups
in test_custom_robots.py; here: the rules one by one, the built-in SRDFs, the errors.
"""

from __future__ import annotations

import pytest
from custom_robots import TALOS
from setup_files import two_arm_setup, two_arm_urdf, ur5_setup, write_setup

from planner.collision_pairs import AllowedReason, GeometryPair, PairKind
from planner.exceptions import RobotError
from planner.robot_model import load_robot


@pytest.mark.parametrize(("name", "srdf", "checked"), [("baxter", "baxter_manipulation.srdf", 174),
                                                      ("dual_ur5", "ur5.srdf", 95), ("dual_panda", "panda.srdf", 110)])
def test_the_built_in_setups_use_example_robot_datas_srdfs(name, srdf, checked):
    pairs = load_robot(name).collision_pairs
    assert {f.name for f in pairs.srdf_files} == {srdf} and len(pairs.checked) == checked
    assert not pairs.rest_collisions
    assert {p.reason for p in pairs.allowed} == {AllowedReason.SRDF, AllowedReason.ADJACENT}
    # Only the palms (no SRDF knows them) are left to the rule without one: each next to its wrist link.
    assert all(p.second.endswith("_palm") or p.first.endswith("_palm") for p in pairs.allowed
               if p.reason is AllowedReason.ADJACENT)


def test_two_copies_take_the_single_arm_srdf_under_their_prefixes():
    """Each UR5 copy takes ur5.srdf's disabled link pairs under its own prefix, and checks the others."""
    pairs = load_robot("dual_ur5").collision_pairs
    srdf = {(p.first, p.second) for p in pairs.allowed if p.reason is AllowedReason.SRDF}
    for prefix in ("left_", "right_"):
        assert (f"{prefix}forearm_link_0", f"{prefix}wrist_1_link_0") in srdf
        assert (f"{prefix}upper_arm_link_0", f"{prefix}wrist_1_link_0") not in srdf
        assert GeometryPair(f"{prefix}upper_arm_link_0", f"{prefix}wrist_1_link_0", PairKind.SELF) in pairs.checked
    # No SRDF speaks of one copy against the other: all of those pairs are checked.
    assert not any(p.first.startswith("left_") and p.second.startswith("right_") for p in pairs.allowed)
    assert len(pairs.of_kind(PairKind.ARMS)) == 49  # 7 geometries (palm included) per arm


def test_without_an_srdf_adjacent_links_and_pairs_touching_at_rest_are_allowed(tmp_path):
    """The two-arm test URDF (5 cm boxes 10 cm apart along each chain): no SRDF, so each link next to its parent
    is allowed; the torso and the locked chest are one rigid body."""
    robot = load_robot(write_setup(tmp_path, two_arm_setup(two_arm_urdf(tmp_path))))
    pairs = robot.collision_pairs
    assert not pairs.srdf_files
    allowed = {frozenset((p.first, p.second)): p.reason for p in pairs.allowed}
    assert allowed == {frozenset(pair): AllowedReason.ADJACENT for pair in (
        ("a1_0", "chest_0"), ("a1_0", "a2_0"), ("a2_0", "a3_0"), ("a2_0", "left_palm"),
        ("b1_0", "chest_0"), ("b1_0", "b2_0"), ("b2_0", "b3_0"), ("b2_0", "right_palm"))}
    kinds = {frozenset((p.first, p.second)): p.kind for p in pairs.checked}
    assert kinds[frozenset(("a1_0", "a3_0"))] is PairKind.SELF and kinds[frozenset(("a1_0", "b1_0"))] is PairKind.ARMS
    # The torso is the chest's parent through the locked waist: not next to the arms' first links.
    assert kinds[frozenset(("a1_0", "torso_0"))] is PairKind.BODY
    assert pairs.rigid == 3  # torso-chest (the locked waist), a3-left_palm, b3-right_palm


def test_a_pair_touching_at_rest_is_allowed_and_an_srdf_pair_in_collision_at_rest_is_reported(tmp_path):
    """Talos with its right arm at rest in the pelvis (the posture the planner reached for box 5 before issue
    11): the SRDF keeps the pair, so it is listed as in collision at rest; without the SRDF the same pair is
    allowed as touching at rest."""
    text = TALOS.read_text().replace("rest = [0.72, -0.27, -0.34, -1.2, -0.88, 1.24, 0.51]",
                                     "rest = [-0.07, -0.18, 1.11, -1.38, -0.04, 0.13, -0.29]")
    (tmp_path / "hanging.toml").write_text(text)
    pairs = load_robot(tmp_path / "hanging.toml").collision_pairs
    at_rest = {(p.first, p.second) for p in pairs.rest_collisions}
    assert at_rest and all(a.startswith("arm_right") or a == "right_palm" for a, _ in at_rest)
    (tmp_path / "hanging_no_srdf.toml").write_text("\n".join(line for line in text.splitlines()
                                                             if not line.startswith("srdf")))
    loose = load_robot(tmp_path / "hanging_no_srdf.toml").collision_pairs
    touching = {(p.first, p.second) for p in loose.allowed if p.reason is AllowedReason.TOUCHING_AT_REST}
    assert at_rest <= touching and not loose.rest_collisions


def test_an_srdf_pinocchio_cannot_read_is_a_robot_error(tmp_path):
    (tmp_path / "broken.srdf").write_text("<robot name='ur5'><disable_collisions link1='a'")
    cfg = ur5_setup()
    cfg["arms"]["left"]["srdf"] = {"source": "file", "path": str(tmp_path / "broken.srdf")}
    with pytest.raises(RobotError, match=r"pinocchio cannot read the SRDF .*broken\.srdf"):
        load_robot(write_setup(tmp_path, cfg))


def test_pairs_report_themselves():
    pairs = load_robot("baxter").collision_pairs
    counts = pairs.counts()
    assert counts["checked_arms"] + counts["checked_self"] + counts["checked_body"] == len(pairs.checked)
    assert counts["allowed_srdf"] + counts["allowed_adjacent"] + counts["allowed_touching_at_rest"] == \
        len(pairs.allowed)
    p = pairs.checked[0]
    assert p.label == f"{p.first} / {p.second}" and p.to_dict() == {"first": p.first, "second": p.second,
                                                                    "kind": str(p.kind)}
    assert pairs.allowed[0].to_dict()["reason"] == str(pairs.allowed[0].reason)
