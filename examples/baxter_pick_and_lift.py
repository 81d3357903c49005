"""Plan Baxter's pick of a carton: reach, approach, squeeze, lift 10 cm, hold; print the stages, save the trajectories.

Run: ``python examples/baxter_pick_and_lift.py`` (``--out FILE`` for the trajectory JSON, default
``baxter_pick.json``; ``--view`` to play the pick in the browser; ``--html FILE`` for a page that plays offline).

The JSON's ``"stages"`` are ``{"name": ..., "trajectory": {"joint_names", "points": [{"positions",
"velocities", "time_from_start": {"sec", "nanosec"}}, ...]}}``: each one fills a ROS
``trajectory_msgs/JointTrajectory`` field for field.
"""

from __future__ import annotations

import argparse

from planner import Box
from planner.pick import plan_pick
from planner.transforms import make_transform, rot_z


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="baxter_pick.json", help="where to write the trajectories (JSON)")
    parser.add_argument("--view", action="store_true", help="play the pick in meshcat until Ctrl-C")
    parser.add_argument("--html", metavar="FILE", help="write the animation as a self-contained page")
    args = parser.parse_args()

    box = Box(size=(0.30, 0.40, 0.30),                                # [m] along the box's own axes
              pose=make_transform(rot_z(0.2), (0.75, 0.0, 0.10)))     # T_world_box
    plan = plan_pick(box, robot="baxter", mu=0.5, palm_radius=0.06,   # mu [1], palm radius [m]
                     standoff_m=0.08, squeeze_m=0.005, lift_m=0.10)   # [m]; starts at the home posture

    print("verified pick" if plan.success else f"no verified pick: {plan.reason}")
    print(f"grasp: {plan.faces}, closure margin of the contacts {plan.margin} m")
    for stage in plan.stages:
        traj = stage.trajectory
        timing = f"{traj.duration_s:5.2f} s, {len(traj):3d} points" if traj is not None else "not planned"
        print(f"  {stage.stage:9s} {timing}  {'verified' if stage.success else 'FAILED: ' + stage.reason}")
    print(f"the whole pick takes {plan.duration_s:.2f} s; planned in {1000 * plan.time_s:.0f} ms")
    plan.save(args.out)
    print(f"wrote {args.out} (planner.pick.load_pick reads it back)")
    if args.html:
        from planner.viz.animation import save_pick_html

        print(f"wrote {args.html} ({save_pick_html(plan, args.html) / 1e6:.1f} MB)")
    if args.view:
        from planner.viz.animation import view_pick

        view_pick(plan)
    return 0 if plan.success else 1


if __name__ == "__main__":
    import sys

    from planner.exceptions import PlannerError

    try:
        sys.exit(main())
    except PlannerError as e:  # e.g. without the motion extra (toppra, OMPL): one line and status 2
        print(f"baxter_pick_and_lift.py: error: {e}", file=sys.stderr)
        sys.exit(2)
