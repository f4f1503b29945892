"""``dmp-learning``: the package's command line (benchmarks now; fitting and bag analysis as they land).

Errors in the user's input end the command with a one-line message on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

EPILOG_BENCH = """examples:
  dmp-learning bench viapoint                          # the seed's settings, 10 reps, into output/viapoint
  dmp-learning bench viapoint --reps 3 --updates 50 --strategies standard,dual
  dmp-learning bench viapoint --exploration standard=100,dual=1000
  dmp-learning bench viapoint --sweep                  # best exploration per strategy, then compare
"""


EPILOG_FIT = """examples:
  dmp-learning fit demo_bag -o demo.yaml
  dmp-learning fit demo_bag --n-basis 30 --coordination 4 -o demo.yaml
  dmp-learning fit robot.mcap --topic /wam/joint_states --joints j1,j2,j3,j4,j5,j6,j7 -o demo.npz
  dmp-learning fit panda_bag --robot panda -o demo.yaml      # the panda's 7 joints in its order, fingers ignored
  dmp-learning fit arm_bag --robot arm.urdf --joints j1,j2,j3,j4,j5,j6 -o demo.yaml   # URDF without its gripper
"""


EPILOG_CIRCLE = """examples:
  dmp-learning bench circle --reps 2 --updates 200          # the paper's comparison, fewer repetitions
  dmp-learning bench circle --variants r=4,cmu --reps 1 --updates 50 --sim-rate 500
"""


def _strategies(text):
    from .experiments.viapoint import STRATEGIES
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in STRATEGIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {','.join(STRATEGIES)}, "
                                         f"got {text!r}")
    return names


def _exploration(text):
    from .experiments.viapoint import STRATEGIES
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            var = float(value)
        except ValueError:
            var = -1.0
        if not sep or name.strip() not in STRATEGIES or not var > 0:
            raise argparse.ArgumentTypeError(f"expected STRATEGY=VARIANCE[,...] with a positive variance and "
                                             f"STRATEGY in {','.join(STRATEGIES)}, got {item!r}")
        out[name.strip()] = var
    return out


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def build_parser():
    parser = argparse.ArgumentParser(prog="dmp-learning", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="run one of the seed paper's experiments")
    bench_sub = bench.add_subparsers(dest="experiment", required=True)
    via = bench_sub.add_parser("viapoint", help="10-DoF via-point task, exploration strategies (Fig. 4)",
                               epilog=EPILOG_BENCH, formatter_class=argparse.RawDescriptionHelpFormatter)
    via.add_argument("--strategies", type=_strategies, default=None,
                     help="comma-separated: standard,relevant,dual,coordinated (default: all)")
    via.add_argument("--reps", type=_positive_int, default=10, help="repetitions per strategy (default 10)")
    via.add_argument("--updates", type=_positive_int, default=100, help="PI2 updates (default 100)")
    via.add_argument("--rollouts", type=_positive_int, default=10, help="rollouts per update (default 10)")
    via.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    via.add_argument("--n-basis", type=_positive_int, default=None, help="kernels per DoF of the main DMP")
    via.add_argument("--exploration", type=_exploration, default=None,
                     help="initial exploration variance per strategy, e.g. standard=1e2,dual=1e3 "
                          "(default: the seed's 1e4 / 1e5 / 1e4 / 1e4)")
    via.add_argument("--sweep", action="store_true",
                     help="first find each strategy's best initial exploration on a 1e0..1e5 grid")
    via.add_argument("--out", default="output/viapoint", help="output folder (default output/viapoint)")
    via.set_defaults(func=_cmd_viapoint)

    fit = sub.add_parser("fit", help="fit a DMP to a demonstration recorded in a bag",
                         epilog=EPILOG_FIT, formatter_class=argparse.RawDescriptionHelpFormatter)
    fit.add_argument("bag", help="rosbag2 folder (MCAP or sqlite3) or .mcap file with sensor_msgs/JointState")
    fit.add_argument("-o", "--output", required=True, help="model file to write (.yaml or .npz)")
    fit.add_argument("--topic", default=None, help="JointState topic (default: /joint_states or the only one)")
    fit.add_argument("--joints", default=None,
                     help="comma-separated joints to fit (default: the recording's, else all in the messages; "
                          "with --robot: a subset of its joints, fitted in the robot's order)")
    fit.add_argument("--robot", default=None,
                     help="wam7, an example-robot-data name or a URDF path: fit exactly this robot's joints "
                          "(those of --joints if given) in its order, whatever the bag's order and extra joints")
    fit.add_argument("--n-basis", type=_positive_int, default=30, help="kernels per joint (default 30)")
    fit.add_argument("--rate", type=float, default=None, help="resampling rate in Hz (default: the recording's)")
    fit.add_argument("--still-threshold", type=float, default=0.005,
                     help="rad/s below which the start and end are trimmed as still (default 0.005)")
    fit.add_argument("--smoothing", type=float, default=0.5,
                     help="s of the Savitzky-Golay window used to differentiate the recording (default 0.5)")
    fit.add_argument("--coordination", type=_positive_int, default=None, metavar="R",
                     help="also store a PCA coordination matrix of rank R (Sec. III-B) in the model")
    fit.add_argument("--coach", action="append", default=[], metavar="BAG",
                     help="coaching demonstration (Sec. III-C): K_co is computed from the demonstration plus "
                          "this one (repeatable; needs --coordination)")
    fit.set_defaults(func=_cmd_fit)

    demo = sub.add_parser("demo", help="the main job on the simulated WAM: record, fit, learn (separate nodes)")
    demo.add_argument("--out", default=None, help="output folder (default output/demo_<date>_<time>)")
    demo.add_argument("--updates", type=_positive_int, default=None, help="PI2 updates (default 130, about 5 min)")
    demo.add_argument("--coordination", default="cmu", help="none | cmu | r (default cmu)")
    demo.add_argument("--strategy", default="standard", choices=("standard", "relevant", "dual"))
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=_cmd_demo)

    circ = bench_sub.add_parser("circle", help="WAM circle task: fixed r against CMU (Fig. 5)",
                                epilog=EPILOG_CIRCLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    circ.add_argument("--reps", type=_positive_int, default=10, help="repetitions per variant (default 10)")
    circ.add_argument("--updates", type=_positive_int, default=200, help="PI2 updates (default 200)")
    circ.add_argument("--rollouts", type=_positive_int, default=10, help="rollouts per update (default 10)")
    circ.add_argument("--variants", default=None, help="comma-separated subset of r=3,r=4,r=5,r=6,r=7,cmu")
    circ.add_argument("--variance", type=float, default=None, help="initial exploration variance (default 1)")
    circ.add_argument("--sim-rate", type=float, default=1000.0, help="simulator control rate in Hz (default 1000)")
    circ.add_argument("--eta", type=float, default=None, help="CMU threshold on sigma_1 / sigma_r")
    circ.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: cores)")
    circ.add_argument("--seed", type=int, default=0)
    circ.add_argument("--out", default="output/circle", help="output folder (default output/circle)")
    circ.set_defaults(func=_cmd_circle)

    info = sub.add_parser("info", help="what a bag or run folder holds: topics, counts, robot, learning summary",
                          epilog="examples:\n  dmp-learning info output/demo_20261214_170124\n"
                                 "  dmp-learning info output/demo_20261214_170124/demonstration",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    info.add_argument("bag", help="a bag folder, an .mcap file, or a learning run's output folder")
    info.set_defaults(func=_cmd_info)

    exp = sub.add_parser("export", help="one topic's data as plain arrays (CSV or npz)",
                         epilog="examples:\n  dmp-learning export demo_bag --topic /joint_states --format csv -o q.csv\n"
                                "  dmp-learning export run/rollouts --topic /updates --format npz -o updates.npz",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    exp.add_argument("bag")
    exp.add_argument("--topic", required=True)
    exp.add_argument("--format", choices=("csv", "npz"), default="csv")
    exp.add_argument("-o", "--output", required=True)
    exp.set_defaults(func=_cmd_export)

    ana = sub.add_parser("analyse", help="figures and a Markdown report of one learning run",
                         epilog="examples:\n  dmp-learning analyse output/demo_20261214_170124 --out report/\n"
                                "  dmp-learning analyse run1/rollouts --demo circle_demo --out report/",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    ana.add_argument("bag", help="a learning run's output folder or its rollouts bag")
    ana.add_argument("--demo", default=None, help="demonstration bag (default: <run>/demonstration if present)")
    ana.add_argument("--out", default=None, help="output folder (default <run>/analysis)")
    ana.set_defaults(func=_cmd_analyse)

    cmp_ = sub.add_parser("compare", help="learning curves of several runs on one plot, with a table",
                          epilog="examples:\n  dmp-learning compare runA runB --labels cmu,r=4 --out cmp/\n"
                                 "  dmp-learning compare a1 a2 b1 b2 --labels cmu,cmu,r4,r4   # repetitions",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    cmp_.add_argument("bags", nargs="+")
    cmp_.add_argument("--labels", default=None, help="comma-separated, one per run; equal labels = repetitions")
    cmp_.add_argument("--out", default="output/compare")
    cmp_.set_defaults(func=_cmd_compare)
    return parser


def _cmd_viapoint(args):
    from .experiments import viapoint
    settings = viapoint.ViaPointSettings(reps=args.reps, updates=args.updates, rollouts=args.rollouts,
                                         seed=args.seed, exploration=args.exploration)
    if args.strategies:
        settings.strategies = args.strategies
    if args.n_basis:
        settings.n_basis = args.n_basis
    viapoint.main(settings, args.out, do_sweep=args.sweep)
    print(f"\nwrote {args.out}/viapoint.csv, viapoint.png, viapoint.md")
    return 0


def _cmd_fit(args):
    from pathlib import Path

    from .bags.reader import Bag, joint_states
    from .bags.types import RECORDING_INFO
    from .coordination import pca, reconstruction_error
    from .demonstration import fit_recording

    out = Path(args.output)
    if out.suffix not in (".yaml", ".yml", ".npz"):
        raise ValueError(f"--output must end in .yaml, .yml or .npz, got {out.name!r}")
    bag = Bag(args.bag)
    joints = [j.strip() for j in args.joints.split(",") if j.strip()] if args.joints else None
    if args.robot is not None:
        from .robot.model import load_robot
        try:
            robot = load_robot(args.robot, joints=joints)
        except ValueError as exc:
            raise ValueError(f"--robot{'/--joints' if joints else ''}: {exc}") from None
        joints = list(robot.joint_names)             # the robot's order, whatever the bag's or --joints's
    meta = {"source": str(bag.path)}
    info_topics = [t for t, m in bag.types.items() if m == RECORDING_INFO]
    if info_topics:
        info = next(msg for *_, msg in bag.messages(info_topics[:1]))
        meta.update(robot=str(info.robot), topic=str(info.topic))
        joints = joints or [str(j) for j in info.joint_names] or None
    if args.robot is not None:
        meta["robot"] = str(args.robot)
    t, names, q, _, _ = joint_states(bag, args.topic, joints)
    for warning in bag.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    report = fit_recording(t, q, n_basis=args.n_basis, rate=args.rate, still_threshold=args.still_threshold,
                           smoothing=args.smoothing, joint_names=names, metadata=meta)
    print(report.text())
    if args.coach and not args.coordination:
        raise ValueError("--coach needs --coordination R (the rank of the coordination matrix to compute)")
    if args.coordination:
        if args.coordination > len(names):
            raise ValueError(f"--coordination must be at most the number of joints ({len(names)}), "
                             f"got {args.coordination}")
        forcing = report.dmp.forcing().T
        k_co, sigma = pca(forcing, args.coordination)
        if args.coach:
            from .coordination import coordination_matrix
            from .demonstration import moving_part, smoothing_window
            from .dmp import differentiate
            dt = report.dmp.dt
            window = smoothing_window(args.smoothing, dt)
            demos = [(report.q, *differentiate(report.q, dt, window))]
            for path in args.coach:
                t_c, _, q_c, _, _ = joint_states(Bag(path), args.topic, names)
                _, q_c, window_c, _ = moving_part(t_c, q_c, 1.0 / dt, args.still_threshold, args.smoothing)
                demos.append((q_c, *differentiate(q_c, dt, window_c)))
            k_co = coordination_matrix(report.dmp, demos, args.coordination)
            print(f"coordination matrix from the demonstration and {len(args.coach)} coaching demonstration(s)")
        kept = 1.0 - reconstruction_error(forcing, k_co) / max(float(np.sum(sigma**2)), 1e-300)
        report.dmp.metadata["k_co"] = k_co.tolist()
        print(f"coordination matrix r = {args.coordination}: keeps {100 * kept:.2f} % of the demonstration's "
              f"forcing-term variance (singular values {', '.join(f'{s:.3g}' for s in sigma)})")
    report.dmp.save(out)
    print(f"wrote {out}")
    return 0


def _cmd_demo(args):
    import time

    from . import demo
    out = args.out or time.strftime("output/demo_%Y%m%d_%H%M%S")
    return demo.run(out, n_updates=args.updates or demo.DEFAULT_UPDATES, coordination=args.coordination,
                    strategy=args.strategy, seed=args.seed)


def _cmd_circle(args):
    from .experiments import circle
    s = circle.CircleSettings(reps=args.reps, updates=args.updates, rollouts=args.rollouts, seed=args.seed,
                              sim_rate=args.sim_rate, eta=args.eta, jobs=args.jobs)
    if args.variance is not None:
        if not args.variance > 0:
            raise ValueError(f"--variance must be positive, got {args.variance}")
        s.variance = args.variance
    if args.variants:
        names = tuple(v.strip() for v in args.variants.split(",") if v.strip())
        bad = [v for v in names if v not in circle.VARIANTS]
        if bad or not names:
            raise ValueError(f"--variants expected a comma-separated subset of {','.join(circle.VARIANTS)}, "
                             f"got {args.variants!r}")
        s.variants = names
    circle.bench(s, args.out)
    print(f"\nwrote {args.out}/circle.csv, circle.png, circle.md")
    return 0


def _cmd_info(args):
    from .analysis import info_text
    print(info_text(args.bag))
    return 0


def _cmd_export(args):
    from .analysis import export
    out, n, warnings = export(args.bag, args.topic, args.format, args.output)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {n} messages of {args.topic} to {out}")
    return 0


def _cmd_analyse(args):
    from pathlib import Path

    from .plots import analyse
    out = args.out or str(Path(args.bag) / "analysis")
    text, figures = analyse(args.bag, out, demo=args.demo)
    print(text)
    print(f"wrote {len(figures)} figures and report.md to {out}")
    return 0


def _cmd_compare(args):
    from .plots import compare
    labels = [l.strip() for l in args.labels.split(",")] if args.labels else None
    print(compare(args.bags, labels, args.out))
    print(f"wrote {args.out}/compare.png and compare.md")
    return 0


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"dmp-learning: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dmp-learning: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
