"""``dmp-learning fit``: a DMP from a demonstration in a bag."""
from __future__ import annotations

import argparse

from . import _types as arg

EPILOG_FIT = """examples:
  dmp-learning fit demo_bag -o demo.yaml
  dmp-learning fit demo_bag --n-basis 30 --coordination 4 -o demo.yaml
  dmp-learning fit robot.mcap --topic /wam/joint_states --joints j1,j2,j3,j4,j5,j6,j7 -o demo.npz
  dmp-learning fit panda_bag --robot panda -o demo.yaml      # the panda's 7 joints in its order, fingers ignored
  dmp-learning fit arm_bag --robot arm.urdf --joints j1,j2,j3,j4,j5,j6 -o demo.yaml   # URDF without its gripper
"""


def add_fit(sub):
    """``fit``: a DMP from a demonstration in a bag."""
    fit = sub.add_parser("fit", help="fit a DMP to a demonstration recorded in a bag",
                         epilog=EPILOG_FIT, formatter_class=argparse.RawDescriptionHelpFormatter)
    fit.add_argument("bag", help="rosbag2 folder (MCAP or sqlite3), .mcap or .db3 file with sensor_msgs/JointState")
    fit.add_argument("-o", "--output", required=True, help="model file to write (.yaml or .npz)")
    fit.add_argument("--topic", default=None, help="JointState topic (default: /joint_states or the only one)")
    fit.add_argument("--joints", default=None,
                     help="comma-separated joints to fit (default: the recording's, else all in the messages; "
                          "with --robot: a subset of its joints, fitted in the robot's order)")
    fit.add_argument("--robot", default=None,
                     help="wam7, an example-robot-data name or a URDF path: fit exactly this robot's joints "
                          "(those of --joints if given) in its order, whatever the bag's order and extra joints")
    fit.add_argument("--n-basis", type=arg.positive_int, default=30, help="kernels per joint (default 30)")
    fit.add_argument("--rate", type=float, default=None, help="resampling rate in Hz (default: the recording's)")
    fit.add_argument("--still-threshold", type=float, default=0.005,
                     help="rad/s below which the start and end are trimmed as still (default 0.005)")
    fit.add_argument("--smoothing", type=float, default=0.5,
                     help="s of the Savitzky-Golay window used to differentiate the recording (default 0.5)")
    fit.add_argument("--coordination", type=arg.positive_int, default=None, metavar="R",
                     help="also store a PCA coordination matrix of rank R (Sec. III-B) in the model")
    fit.add_argument("--coach", action="append", default=[], metavar="BAG",
                     help="coaching demonstration (Sec. III-C): K_co is computed from the demonstration plus "
                          "this one (repeatable; needs --coordination)")
    fit.set_defaults(func=cmd_fit)


def cmd_fit(args):
    from ..fit import fit_bag

    fit_bag(args.bag, args.output, topic=args.topic, joints=args.joints, robot=args.robot, n_basis=args.n_basis,
            rate=args.rate, still_threshold=args.still_threshold, smoothing=args.smoothing,
            coordination=args.coordination, coach=args.coach)
    return 0
