"""Plan a two-palm grasp with two UR5 arms (two copies of one URDF) and print both arms' joint targets.

Run: ``python examples/dual_ur5_box.py`` (add ``--view`` to see it in the browser).
The joint names carry the copies' prefixes (``left_``, ``right_``), as a controller of
the two-arm cell would name them.
"""

from __future__ import annotations

import argparse

from planner import Box, plan_grasp
from planner.transforms import make_transform, rpy_to_matrix


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--view", action="store_true", help="show the plan in meshcat until Ctrl-C")
    args = parser.parse_args()

    box = Box(
        size=(0.30, 0.40, 0.25),  # [m]
        pose=make_transform(rpy_to_matrix(0.0, 0.1, -0.3), (0.62, 0.02, 0.30)),  # T_world_box, tilted and turned
    )
    plan = plan_grasp(box, robot="dual_ur5", mu=0.6, palm_radius=0.05)  # mu [1], palm radius [m]

    print("verified grasp" if plan.success else f"no verified grasp: {plan.reason}")
    if plan.faces:
        print(f"faces: {plan.faces}, margin {plan.margin:.4f} m, holds for mu > {plan.required_friction:.3f}")
        for arm, names in plan.arm_joints.items():
            targets = ", ".join(f"{name}={plan.joint_targets[name]:+.4f}" for name in names)
            print(f"{arm}: {targets}")
        failed = [c.name for c in plan.verification.checks if not c.passed]
        print("verification:", "all checks passed" if not failed else f"failed {failed}")
    if args.view:
        from planner.viz import view_plan

        view_plan(plan)
    return 0 if plan.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
