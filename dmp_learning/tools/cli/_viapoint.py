"""``dmp-learning bench viapoint``: the 10-DoF via-point task of Fig. 4, exploration strategies and optimisers."""
from __future__ import annotations

import argparse

from . import _types as arg

EPILOG_VIAPOINT = """examples:
  dmp-learning bench viapoint                          # the paper's settings, 10 reps, into output/viapoint
  dmp-learning bench viapoint --reps 3 --updates 50 --strategies standard,dual
  dmp-learning bench viapoint --exploration standard=100,dual=1000
  dmp-learning bench viapoint --sweep                  # best exploration per strategy, then compare
  dmp-learning bench viapoint --n-basis 10,20,30       # Fig. 4 with 10, 20 and 30 kernels per joint
  dmp-learning bench viapoint --optimizers pi2,pi2-cma,pibb,cmaes --sweep   # optimisers, each at its best
"""


def add_viapoint(sub):
    """``bench viapoint``: the 10-DoF via-point task of Fig. 4."""
    via = sub.add_parser("viapoint", help="10-DoF via-point task, exploration strategies (Fig. 4)",
                         epilog=EPILOG_VIAPOINT, formatter_class=argparse.RawDescriptionHelpFormatter)
    via.add_argument("--strategies", type=arg.strategies, default=None,
                     help="comma-separated: standard,relevant,dual,coordinated (default: all)")
    via.add_argument("--reps", type=arg.positive_int, default=10, help="repetitions per strategy (default 10)")
    via.add_argument("--updates", type=arg.positive_int, default=100, help="PI2 updates (default 100)")
    via.add_argument("--rollouts", type=arg.positive_int, default=10, help="rollouts per update (default 10)")
    via.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    via.add_argument("--n-basis", type=arg.positive_ints, default=None, metavar="N[,N...]",
                     help="kernels per DoF of the main DMP (default 10); a list, e.g. 10,20,30, runs each count and "
                          "writes one table with a kernels column and a picture per count")
    via.add_argument("--exploration", type=arg.exploration, default=None,
                     help="initial exploration variance per strategy, e.g. standard=1e2,dual=1e3 "
                          "(default: the paper's 1e4 / 1e5 / 1e4 / 1e4)")
    via.add_argument("--sweep", action="store_true",
                     help="first find each strategy's best initial exploration on a 1e0..1e5 grid")
    via.add_argument("--optimizers", type=arg.optimizers, default=None, metavar="NAME[,NAME...]",
                     help="compare optimisers (pi2, pi2-cma, pibb, pibb-cma, cmaes) at every strategy, each pair at "
                          "its best exploration with --sweep; writes viapoint_optimisers.{md,csv,png}")
    via.add_argument("--jobs", type=arg.positive_int, default=None,
                     help="processes for --optimizers (default: cores); the results do not depend on it")
    via.add_argument("--out", default="output/viapoint", help="output folder (default output/viapoint)")
    via.set_defaults(func=cmd_viapoint)


def cmd_viapoint(args):
    from ..experiments import viapoint_bench as viapoint
    if args.optimizers:
        return cmd_viapoint_optimizers(args)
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


def cmd_viapoint_optimizers(args):
    from ..experiments import optimizers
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
