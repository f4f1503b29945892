"""``dmp-learning play``: a model planned to a new start, goal and duration, checked by the gate, then run."""
from __future__ import annotations

import argparse

EPILOG_PLAY = """examples:
  dmp-learning play output/demo/learned.yaml --dry-run
  dmp-learning play learned.yaml --dry-run --goal wam_j1=0.3,wam_j4=1.9 --tau 25
  dmp-learning play learned.yaml --dry-run --goal-xyz 0.45,0.1,0.6 --out plan/
  dmp-learning play learned.yaml --goal wam_j1=0.3 --controller /arm_controller --record executed/

The plan is the model's movement (its learned weights, both layers) from the start to the goal over --tau s,
from rest, checked by the same safety gate as learning; a refused plan prints the gate's reason (for speed:
by which factor it is too fast and the least --tau that passes) and moves nothing.  Without --dry-run the
plan starts from the arm's measured state (or, with --start, after a minimum-jerk approach to it) and is
sent to the controller as one FollowJointTrajectory goal; the command prints the controller's result.
"""


def add_play(sub):
    """``play``: a model planned to a new start, goal and duration."""
    play = sub.add_parser("play", help="a model on the arm, to a new start, goal and duration",
                          epilog=EPILOG_PLAY, formatter_class=argparse.RawDescriptionHelpFormatter)
    play.add_argument("model", help="a model file written by fit or the learner (.yaml or .npz)")
    play.add_argument("--robot", default=None,
                      help="wam7, an example-robot-data name or a URDF path (default: the model's robot, else wam7)")
    play.add_argument("--goal", default=None,
                      help="joint goal: name=rad[,name=rad...] (other joints keep the model's goal) or one value "
                           "per joint in the model's order")
    play.add_argument("--goal-xyz", default=None,
                      help="tool goal x,y,z in m (base frame), solved by IK from the model's goal inside the limits")
    play.add_argument("--frame", default=None, help="the frame --goal-xyz places (default: the robot's tool frame)")
    play.add_argument("--start", default=None,
                      help="start, as --goal (default: the model's start for --dry-run, the measured state on the arm)")
    play.add_argument("--tau", "--duration", dest="tau", type=float, default=None,
                      help="duration in s (default: the model's); the movement is replayed at that speed")
    play.add_argument("--dry-run", action="store_true",
                      help="move nothing: write the plan as a bag and a plot and print what the gate says")
    play.add_argument("--out", default=None,
                      help="folder for --dry-run's plan bag and plot (default output/play_<time>)")
    play.add_argument("--controller", default="/arm_controller",
                      help="the joint_trajectory_controller's namespace: FollowJointTrajectory on "
                           "<controller>/follow_joint_trajectory (the package's sim offers the same)")
    play.add_argument("--joint-states", default="/joint_states", help="the arm's JointState topic")
    play.add_argument("--record", default=None, help="a bag folder for the joint states while the arm moves")
    play.set_defaults(func=cmd_play)


def cmd_play(args):
    import time
    from pathlib import Path

    from .. import play
    dmp, arm = play.load_model(args.model, args.robot)
    request = play.Request(goal=args.goal, goal_xyz=args.goal_xyz, frame=args.frame, start=args.start,
                           tau=args.tau)
    plan = play.make_plan(dmp, arm, request)
    print(play.describe(plan))
    if not args.dry_run:
        print(play.execute(args.model, args.robot, request, args.controller, args.joint_states, args.record))
        return 0
    out = Path(args.out or time.strftime("output/play_%Y%m%d_%H%M%S"))
    out.mkdir(parents=True, exist_ok=True)
    bag = play.write_plan_bag(plan, out / "plan")
    figure = play.plot_plan(plan, out / "plan.png")
    print(f"wrote {bag} (/plan, /plan/joint_states) and {figure}")
    return 0
