"""Plan Baxter's two-palm grasp of a carton and print the joint targets of both arms.

Run: ``python examples/baxter_carton.py`` (add ``--view`` to see it in the browser).
"""

from __future__ import annotations

import argparse

import numpy as np

from planner import Box, plan_grasp
from planner.transforms import make_transform, rot_z


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--view", action="store_true", help="show the plan in meshcat until Ctrl-C")
    args = parser.parse_args()

    box = Box(
        size=(0.30, 0.40, 0.30),  # [m] along the box's own axes
        pose=make_transform(rot_z(0.2), (0.75, 0.0, 0.10)),  # T_world_box: centre 0.75 m in front, turned 0.2 rad
    )
    plan = plan_grasp(box, robot="baxter", mu=0.5, palm_radius=0.06)  # mu [1], palm radius [m]

    print("verified grasp" if plan.success else f"no verified grasp: {plan.reason}")
    if plan.faces:
        print(f"faces: {plan.faces}, margin {plan.margin:.4f} m (best possible {plan.margin_bound:.4f} m), "
              f"holds for mu > {plan.required_friction:.3f}")
        for arm, names in plan.arm_joints.items():
            print(f"{arm} arm joint targets [rad]:")
            for name in names:
                print(f"  {name:10s} {plan.joint_targets[name]:+.5f}")
        print("palm poses T_world_palm:")
        for arm, T in plan.palm_poses.items():
            print(f"  {arm}:\n{np.array2string(T, precision=4, suppress_small=True)}")
    if args.view:
        from planner.viz import view_plan

        view_plan(plan)
    return 0 if plan.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
