"""``dmp-learning``: the package's command line (benchmarks now; fitting and bag analysis as they land).

Errors in the user's input end the command with a one-line message on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import sys

EPILOG_BENCH = """examples:
  dmp-learning bench viapoint                          # the seed's settings, 10 reps, into output/viapoint
  dmp-learning bench viapoint --reps 3 --updates 50 --strategies standard,dual
  dmp-learning bench viapoint --exploration standard=100,dual=1000
  dmp-learning bench viapoint --sweep                  # best exploration per strategy, then compare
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
