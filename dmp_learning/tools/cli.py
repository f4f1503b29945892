"""``dmp-learning``: fit a DMP to a demonstration, learn on a simulated arm, run the paper's benchmarks, read runs.

Commands:

``fit``       a DMP from a joint-state recording in a bag, written to a model file (.yaml or .npz)
``demo``      the whole job on a simulated arm: record a demonstration, fit it, learn (separate nodes)
``bench``     the paper's experiments: ``viapoint`` (Fig. 4) and ``circle`` (Fig. 5)
``info``      what a bag or a run folder holds
``export``    one topic's data as plain arrays (CSV or npz)
``analyse``   figures and a Markdown report of one learning run
``compare``   the learning curves of several runs on one plot, with a table
``play``      a model on the arm, to a new start, goal and duration (``--dry-run``: plan only)

``dmp-learning <command> --help`` gives each command's options and examples.  Errors in the user's input end
the command with a one-line message on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


# ------------------------------------------------------------------------------------------- argument types

def _strategies(text):
    from .experiments.viapoint_bench import STRATEGIES
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in STRATEGIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {','.join(STRATEGIES)}, "
                                         f"got {text!r}")
    return names


def _exploration(text):
    from .experiments.viapoint_bench import STRATEGIES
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


def _optimizers(text):
    from .experiments.optimizers import OPTIMIZERS
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in OPTIMIZERS]
    if bad or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct optimizers of "
                                         f"{','.join(OPTIMIZERS)}, got {text!r}")
    return names


def _optimizer(text):
    names = _optimizers(text)
    if len(names) != 1:
        raise argparse.ArgumentTypeError(f"expected one optimizer, got {text!r}")
    return names[0]


def _circle_variants(text, allow_best=False):
    from .experiments.circle_bench import parse_variant
    names = tuple(v.strip() for v in text.split(",") if v.strip())
    try:
        for v in names:
            if not (allow_best and v == "best"):
                parse_variant(v)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of variants: {exc}") from None
    if not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct variants, got {text!r}")
    return names


def _mismatch_variants(text):
    return _circle_variants(text, allow_best=True)


def _variant_values(text):
    from .experiments.circle_bench import parse_variant
    out = {}
    for item in text.split(","):
        name, sep, value = item.rpartition("=")          # r=4=2: variant r=4, variance 2
        try:
            var = float(value)
            parse_variant(name)
        except ValueError:
            var = -1.0
        if not sep or not var > 0 or not np.isfinite(var):
            raise argparse.ArgumentTypeError(f"expected VARIANT=VARIANCE[,...] with a positive variance and a variant "
                                             f"like r=4, cmu or cmu+dual, got {item!r}")
        out[name.strip()] = var
    return out


def _positive_floats(text):
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = ()
    if not values or not all(np.isfinite(v) and v > 0 for v in values) or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of distinct positive numbers, got {text!r}")
    return values


def _positive_ints(text):
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        values = ()
    if not values or not all(v > 0 for v in values) or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"expected a positive integer or a comma-separated list of distinct "
                                         f"positive integers, got {text!r}")
    return values


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _threads(text):
    from ..runtime.threads import parse_threads
    try:
        return parse_threads(text, "value")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("value: ")) from None


def build_parser():
    parser = argparse.ArgumentParser(prog="dmp-learning", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_bench, _add_fit, _add_demo, _add_info, _add_export, _add_analyse, _add_compare,
                _add_play):
        add(sub)
    return parser


# ------------------------------------------------------------------------------------------------------ bench

def _add_bench(sub):
    """``bench viapoint`` and ``bench circle``: the paper's experiments."""
    bench = sub.add_parser("bench", help="run one of the paper's experiments")
    experiments = bench.add_subparsers(dest="experiment", required=True)
    _add_viapoint(experiments)
    _add_circle(experiments)


EPILOG_VIAPOINT = """examples:
  dmp-learning bench viapoint                          # the paper's settings, 10 reps, into output/viapoint
  dmp-learning bench viapoint --reps 3 --updates 50 --strategies standard,dual
  dmp-learning bench viapoint --exploration standard=100,dual=1000
  dmp-learning bench viapoint --sweep                  # best exploration per strategy, then compare
  dmp-learning bench viapoint --n-basis 10,20,30       # Fig. 4 with 10, 20 and 30 kernels per joint
  dmp-learning bench viapoint --optimizers pi2,pi2-cma,pibb,cmaes --sweep   # optimisers, each at its best
"""


def _add_viapoint(sub):
    """``bench viapoint``: the 10-DoF via-point task of Fig. 4."""
    via = sub.add_parser("viapoint", help="10-DoF via-point task, exploration strategies (Fig. 4)",
                         epilog=EPILOG_VIAPOINT, formatter_class=argparse.RawDescriptionHelpFormatter)
    via.add_argument("--strategies", type=_strategies, default=None,
                     help="comma-separated: standard,relevant,dual,coordinated (default: all)")
    via.add_argument("--reps", type=_positive_int, default=10, help="repetitions per strategy (default 10)")
    via.add_argument("--updates", type=_positive_int, default=100, help="PI2 updates (default 100)")
    via.add_argument("--rollouts", type=_positive_int, default=10, help="rollouts per update (default 10)")
    via.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    via.add_argument("--n-basis", type=_positive_ints, default=None, metavar="N[,N...]",
                     help="kernels per DoF of the main DMP (default 10); a list, e.g. 10,20,30, runs each count and "
                          "writes one table with a kernels column and a picture per count")
    via.add_argument("--exploration", type=_exploration, default=None,
                     help="initial exploration variance per strategy, e.g. standard=1e2,dual=1e3 "
                          "(default: the paper's 1e4 / 1e5 / 1e4 / 1e4)")
    via.add_argument("--sweep", action="store_true",
                     help="first find each strategy's best initial exploration on a 1e0..1e5 grid")
    via.add_argument("--optimizers", type=_optimizers, default=None, metavar="NAME[,NAME...]",
                     help="compare optimisers (pi2, pi2-cma, pibb, pibb-cma, cmaes) at every strategy, each pair at "
                          "its best exploration with --sweep; writes viapoint_optimisers.{md,csv,png}")
    via.add_argument("--jobs", type=_positive_int, default=None,
                     help="processes for --optimizers (default: cores); the results do not depend on it")
    via.add_argument("--out", default="output/viapoint", help="output folder (default output/viapoint)")
    via.set_defaults(func=_cmd_viapoint)


def _cmd_viapoint(args):
    from .experiments import viapoint_bench as viapoint
    if args.optimizers:
        return _cmd_viapoint_optimizers(args)
    settings = viapoint.ViaPointSettings(reps=args.reps, updates=args.updates, rollouts=args.rollouts,
                                         seed=args.seed, exploration=args.exploration)
    if args.strategies:
        settings.strategies = args.strategies
    if args.n_basis:
        settings.n_basis = args.n_basis if len(args.n_basis) > 1 else args.n_basis[0]
    viapoint.main(settings, args.out, do_sweep=args.sweep)
    if isinstance(settings.n_basis, tuple):
        pictures = ", ".join(f"viapoint_k{n}.png" for n in settings.n_basis)
    else:
        pictures = "viapoint.png"
    print(f"\nwrote {args.out}/viapoint.csv, {pictures}, viapoint.md")
    return 0


def _cmd_viapoint_optimizers(args):
    from .experiments import optimizers
    if args.n_basis and len(args.n_basis) > 1:
        raise ValueError("--optimizers takes one --n-basis count")
    s = optimizers.OptimizerSettings(optimizers=args.optimizers, reps=args.reps, updates=args.updates,
                                     rollouts=args.rollouts, seed=args.seed, sweep=args.sweep,
                                     exploration=dict(args.exploration or {}))
    if args.strategies:
        s.strategies = args.strategies
    if args.n_basis:
        s.n_basis = args.n_basis[0]
    import os
    optimizers.main(s, args.out, jobs=args.jobs or os.cpu_count() or 1)
    print(f"\nwrote {args.out}/viapoint_optimisers.csv, viapoint_optimisers.md, viapoint_optimisers.png"
          + (", viapoint_optimisers_sweep.csv" if args.sweep else ""))
    return 0


EPILOG_CIRCLE = """examples:
  dmp-learning bench circle --full                          # all variants, --mismatch, --eta-sweep, 10 reps
  dmp-learning bench circle                                 # the paper's Fig. 5: r=3..7 and cmu, 10 reps, 500 Hz
  dmp-learning bench circle --variants r=4,cmu,cmu+dual --reps 3 --updates 50
  dmp-learning bench circle --variants cmu --eta-sweep 5,10,20,40,80
  dmp-learning bench circle --variants r=7,cmu,cmu+dual,cmu+relevant --mismatch
  dmp-learning bench circle --optimizer cmaes --variance 0.3     # Fig. 5 with CMA-ES instead of PI2-CMA

--full = --variants r=3,r=4,r=5,r=6,r=7,cmu,cmu+dual,cmu+relevant --mismatch --eta-sweep 5,10,20,40,80.
The more-kernels Fig. 4 is the via-point benchmark: dmp-learning bench viapoint --n-basis 10,20,30
Progress: one line per finished run with the elapsed time and an ETA on stderr.  Files in --out: circle.csv,
circle_stats.csv, circle.md and circle*.png; with more than the paper's runs, also fig5/ (the paper's runs alone,
written as soon as they are in).
"""


def _add_circle(sub):
    """``bench circle``: the WAM circle task of Fig. 5, and variants past the paper."""
    circ = sub.add_parser("circle", help="WAM circle task: fixed r against CMU (Fig. 5), and past the paper",
                          epilog=EPILOG_CIRCLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    circ.add_argument("--full", action="store_true",
                      help="all variants incl. cmu+dual and cmu+relevant, --mismatch and --eta-sweep (see below)")
    circ.add_argument("--reps", type=_positive_int, default=10, help="repetitions per variant (default 10)")
    circ.add_argument("--updates", type=_positive_int, default=200, help="PI2 updates (default 200)")
    circ.add_argument("--rollouts", type=_positive_int, default=10, help="rollouts per update (default 10)")
    circ.add_argument("--variants", type=_circle_variants, default=None,
                      help="comma-separated: r=3,r=4,r=5,r=6,r=7,cmu (default) and cmu+dual, cmu+relevant")
    circ.add_argument("--optimizer", type=_optimizer, default=None,
                      help="pi2-cma (the paper's, default), pi2, pibb, pibb-cma or cmaes")
    circ.add_argument("--variance", type=float, default=None, help="initial exploration variance (default 1)")
    circ.add_argument("--variances", type=_variant_values, default=None, metavar="VARIANT=V,...",
                      help="initial exploration variance per variant, e.g. cmu+dual=3 (others: --variance)")
    circ.add_argument("--n-explore", type=_positive_int, default=None,
                      help="relevant directions / second-layer kernels per joint of the combinations (default 5)")
    circ.add_argument("--sim-rate", type=float, default=None,
                      help="simulator control rate in Hz (default 500, the WAM's own control loop)")
    circ.add_argument("--eta", type=float, default=None, help="CMU threshold on sigma_1 / sigma_r (default 20)")
    circ.add_argument("--eta-sweep", type=_positive_floats, nargs="?", const="5,10,20,40,80", default=None,
                      metavar="ETA,...", help="also run cmu with each of these thresholds (default list 5,10,20,40,80)")
    circ.add_argument("--off-span", choices=("project", "keep"), default=None,
                      help="the model's weights outside span(K_co): project (Eq. 7; default) drops them for fixed "
                           "r and at CMU drops alike, keep holds them as a fixed offset")
    circ.add_argument("--mismatch", action="store_true",
                      help="also run r=7 and the best CMU combination on a plant with an unmodelled payload at the "
                           "wrist and viscous friction")
    circ.add_argument("--mismatch-variants", type=_mismatch_variants, default=None, metavar="VARIANT,...",
                      help="variants for --mismatch; 'best' is the CMU variant with the lowest final median cost "
                           "(default r=7,best)")
    circ.add_argument("--payload", type=float, default=None, help="payload (kg) of the mismatched plant (default 1.5)")
    circ.add_argument("--friction-share", type=float, default=None, metavar="S",
                      help="viscous friction of the mismatched plant, per joint S * tau_max N m s/rad (default 0.01)")
    circ.add_argument("--jobs", type=_positive_int, default=None, help="parallel processes (default: cores)")
    circ.add_argument("--together", type=_positive_int, default=None, metavar="N",
                      help="runs each process steps in lockstep, their rollouts one simulator batch (default 2); "
                           "the results do not depend on it")
    circ.add_argument("--seed", type=int, default=0)
    circ.add_argument("--report-from", default=None, metavar="CSV",
                      help="run nothing: rebuild circle.md, the statistics and the pictures from a finished run's "
                           "circle.csv (give --eta, --variance, --rollouts if they were not the defaults)")
    circ.add_argument("--out", default="output/circle", help="output folder (default output/circle)")
    circ.set_defaults(func=_cmd_circle)


def _cmd_circle(args):
    from .experiments import circle_bench as circle
    s = (circle.CircleSettings.full if args.full else circle.CircleSettings)(
        reps=args.reps, updates=args.updates, rollouts=args.rollouts, seed=args.seed, eta=args.eta, jobs=args.jobs)
    for name, value, low in (("--variance", args.variance, "positive"), ("--sim-rate", args.sim_rate, "positive"),
                             ("--eta", args.eta, "positive"), ("--payload", args.payload, "non-negative"),
                             ("--friction-share", args.friction_share, "non-negative")):
        if value is not None and not (np.isfinite(value) and (value > 0 or (low == "non-negative" and value == 0))):
            raise ValueError(f"{name} must be a {low} number, got {value}")
    if args.variance is not None:
        s.variance = args.variance
    if args.optimizer:
        s.optimizer = args.optimizer
    if args.sim_rate is not None:
        s.sim_rate = args.sim_rate
    if args.variants:
        s.variants = args.variants
    if args.variances:
        s.variances = args.variances
    if args.n_explore:
        s.n_explore = args.n_explore
    if args.eta_sweep:
        s.eta_sweep = args.eta_sweep
    if args.mismatch or args.mismatch_variants:
        s.mismatch = True
    if args.mismatch_variants:
        s.mismatch_variants = args.mismatch_variants
    if args.together is not None:
        s.together = args.together
    if args.off_span is not None:
        s.off_span = args.off_span
    if args.payload is not None:
        s.payload = args.payload
    if args.friction_share is not None:
        s.friction_share = args.friction_share
    if args.report_from:
        circle.report(args.report_from, s, args.out)
    else:
        circle.bench(s, args.out)
    print(f"\nwrote {args.out}/circle.csv, circle_stats.csv, circle.md and the circle*.png pictures")
    return 0


# ---------------------------------------------------------------------------------------------------- fit, demo

EPILOG_FIT = """examples:
  dmp-learning fit demo_bag -o demo.yaml
  dmp-learning fit demo_bag --n-basis 30 --coordination 4 -o demo.yaml
  dmp-learning fit robot.mcap --topic /wam/joint_states --joints j1,j2,j3,j4,j5,j6,j7 -o demo.npz
  dmp-learning fit panda_bag --robot panda -o demo.yaml      # the panda's 7 joints in its order, fingers ignored
  dmp-learning fit arm_bag --robot arm.urdf --joints j1,j2,j3,j4,j5,j6 -o demo.yaml   # URDF without its gripper
"""


def _add_fit(sub):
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


def _cmd_fit(args):
    from .fit import fit_bag

    fit_bag(args.bag, args.output, topic=args.topic, joints=args.joints, robot=args.robot, n_basis=args.n_basis,
            rate=args.rate, still_threshold=args.still_threshold, smoothing=args.smoothing,
            coordination=args.coordination, coach=args.coach)
    return 0


def _add_demo(sub):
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
    demo.add_argument("--updates", type=_positive_int, default=None, help="PI2 updates (default 130, about 5 min)")
    demo.add_argument("--coordination", default="cmu", help="none | cmu | r (default cmu)")
    demo.add_argument("--strategy", default="standard", choices=("standard", "relevant", "dual"))
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--blas-threads", type=_threads, default=1, metavar="N",
                      help="BLAS/OpenMP threads of each node process (default 1: the processes share the cores); "
                           "0: the libraries' own choice (OPENBLAS_NUM_THREADS etc., else one per core)")
    demo.set_defaults(func=_cmd_demo)


def _cmd_demo(args):
    import time

    from . import demo
    out = args.out or time.strftime("output/demo_%Y%m%d_%H%M%S")
    return demo.run(out, n_updates=args.updates or demo.DEFAULT_UPDATES, coordination=args.coordination,
                    strategy=args.strategy, seed=args.seed, robot=args.robot, task=args.task,
                    blas_threads=args.blas_threads)


# ------------------------------------------------------------------------------------------- bags and runs

def _add_info(sub):
    """``info``: what a bag or a run folder holds."""
    info = sub.add_parser("info", help="what a bag or run folder holds: topics, counts, robot, learning summary",
                          epilog="examples:\n  dmp-learning info output/demo_20261214_170124\n"
                                 "  dmp-learning info output/demo_20261214_170124/demonstration",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    info.add_argument("bag", help="a bag folder, an .mcap or .db3 file, or a learning run's output folder")
    info.set_defaults(func=_cmd_info)


def _cmd_info(args):
    from .analysis import info_text
    print(info_text(args.bag))
    return 0


def _add_export(sub):
    """``export``: one topic's data as plain arrays."""
    exp = sub.add_parser("export", help="one topic's data as plain arrays (CSV or npz)",
                         epilog="examples:\n"
                                "  dmp-learning export demo_bag --topic /joint_states --format csv -o q.csv\n"
                                "  dmp-learning export run/rollouts --topic /updates --format npz -o updates.npz",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    exp.add_argument("bag")
    exp.add_argument("--topic", required=True)
    exp.add_argument("--format", choices=("csv", "npz"), default="csv")
    exp.add_argument("-o", "--output", required=True)
    exp.set_defaults(func=_cmd_export)


def _cmd_export(args):
    from .analysis import export
    out, n, warnings = export(args.bag, args.topic, args.format, args.output)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {n} messages of {args.topic} to {out}")
    return 0


def _add_analyse(sub):
    """``analyse``: figures and a report of one learning run."""
    ana = sub.add_parser("analyse", help="figures and a Markdown report of one learning run",
                         epilog="examples:\n  dmp-learning analyse output/demo_20261214_170124 --out report/\n"
                                "  dmp-learning analyse run1/rollouts --demo circle_demo --out report/",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    ana.add_argument("bag", help="a learning run's output folder or its rollouts bag")
    ana.add_argument("--demo", default=None, help="demonstration bag (default: <run>/demonstration if present)")
    ana.add_argument("--out", default=None, help="output folder (default <run>/analysis)")
    ana.set_defaults(func=_cmd_analyse)


def _cmd_analyse(args):
    from pathlib import Path

    from .plots import analyse
    out = args.out or str(Path(args.bag) / "analysis")
    text, figures = analyse(args.bag, out, demo=args.demo)
    print(text)
    print(f"wrote {len(figures)} figures and report.md to {out}")
    return 0


def _add_compare(sub):
    """``compare``: the learning curves of several runs."""
    cmp_ = sub.add_parser("compare", help="learning curves of several runs on one plot, with a table",
                          epilog="examples:\n  dmp-learning compare runA runB --labels cmu,r=4 --out cmp/\n"
                                 "  dmp-learning compare a1 a2 b1 b2 --labels cmu,cmu,r4,r4   # repetitions",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    cmp_.add_argument("bags", nargs="+")
    cmp_.add_argument("--labels", default=None, help="comma-separated, one per run; equal labels = repetitions")
    cmp_.add_argument("--out", default="output/compare")
    cmp_.set_defaults(func=_cmd_compare)


def _cmd_compare(args):
    from .plots import compare
    labels = [ln.strip() for ln in args.labels.split(",")] if args.labels else None
    print(compare(args.bags, labels, args.out))
    print(f"wrote {args.out}/compare.png and compare.md")
    return 0


# ------------------------------------------------------------------------------------------------------- play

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


def _add_play(sub):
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
    play.set_defaults(func=_cmd_play)


def _cmd_play(args):
    import time
    from pathlib import Path

    from . import play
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


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"dmp-learning: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:                      # a step of a job that failed (the demo's processes)
        print(f"dmp-learning: {args.command} failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("dmp-learning: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
