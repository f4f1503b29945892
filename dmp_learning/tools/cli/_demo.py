"""``dmp-learning demo``: record, fit and learn on a simulated arm (separate node processes)."""
from __future__ import annotations

import argparse

from . import _types as arg


def add_demo(sub):
    """``demo``: record, fit and learn on a simulated arm."""
    demo = sub.add_parser("demo", help="the main job on a simulated arm: record, fit, learn (separate nodes)",
                          epilog="examples:\n  dmp-learning demo                                   # the WAM circle\n"
                                 "  dmp-learning demo --robot panda --task viapoint\n"
                                 "  dmp-learning demo --robot ur5 --task viapoint --updates 60",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    demo.add_argument("--robot", default="wam7",
                      help="wam7, an example-robot-data name (panda, ur5, ...) or a URDF path (default wam7)")
    demo.add_argument("--task", default="circle", choices=("circle", "viapoint"),
                      help="circle (Sec. IV-B) or viapoint (a via-point and a goal in the robot's workspace)")
    demo.add_argument("--out", default=None, help="output folder (default output/demo_<date>_<time>)")
    demo.add_argument("--updates", type=arg.positive_int, default=None, help="PI2 updates (default 130, about 5 min)")
    demo.add_argument("--coordination", default="cmu", help="none | cmu | r (default cmu)")
    demo.add_argument("--strategy", default="standard", choices=("standard", "relevant", "dual"))
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--blas-threads", type=arg.threads, default=1, metavar="N",
                      help="BLAS/OpenMP threads of each node process (default 1: the processes share the cores); "
                           "0: the libraries' own choice (OPENBLAS_NUM_THREADS etc., else one per core)")
    demo.set_defaults(func=cmd_demo)


def cmd_demo(args):
    import time

    from .. import demo
    out = args.out or time.strftime("output/demo_%Y%m%d_%H%M%S")
    return demo.run(out, n_updates=args.updates or demo.DEFAULT_UPDATES, coordination=args.coordination,
                    strategy=args.strategy, seed=args.seed, robot=args.robot, task=args.task,
                    blas_threads=args.blas_threads)
