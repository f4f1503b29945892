"""``dmp-learning bench circle``: the WAM circle task of Fig. 5, and variants past the paper."""
from __future__ import annotations

import argparse

import numpy as np

from . import _types as arg

EPILOG_CIRCLE = """examples:
  dmp-learning bench circle --full                          # all variants, --mismatch, --eta-sweep, 10 reps
  dmp-learning bench circle                                 # the paper's Fig. 5: r=3..7 and cmu, 10 reps, 500 Hz
  dmp-learning bench circle --variants r=4,cmu,cmu+dual --reps 3 --updates 50
  dmp-learning bench circle --variants cmu --eta-sweep 5,10,20,40,80
  dmp-learning bench circle --variants r=7,cmu,cmu+dual,cmu+relevant --mismatch
  dmp-learning bench circle --optimizer cmaes --variance 0.3     # Fig. 5 with CMA-ES instead of PI2-CMA
  dmp-learning bench circle --optimizers pi2,pi2-cma,pibb,cmaes  # CMU with each optimiser at its best variance
  dmp-learning bench circle --combinations                  # cmu+dual, cmu+relevant, r=7, r=7+dual at their best

--full = --variants r=3,r=4,r=5,r=6,r=7,cmu,cmu+dual,cmu+relevant --mismatch --eta-sweep 5,10,20,40,80.
The more-kernels Fig. 4 is the via-point benchmark: dmp-learning bench viapoint --n-basis 10,20,30
Progress: one line per finished run with the elapsed time and an ETA on stderr.  Files in --out: circle.csv,
circle_stats.csv, circle.md and circle*.png; with more than the paper's runs, also fig5/ (the paper's runs alone,
written as soon as they are in).
--optimizers and --combinations sweep the initial variance on seeds of their own (--sweep-reps runs of
--sweep-updates updates per value of --grid, going on past an end of the grid while the best is there), then
run --reps runs of --updates updates per (optimiser, variant) at its best on the benchmark's seeds; files:
circle_optimisers.* or circle_combinations.* in --out.
"""


def add_circle(sub):
    """``bench circle``: the WAM circle task of Fig. 5, and variants past the paper."""
    circ = sub.add_parser("circle", help="WAM circle task: fixed r against CMU (Fig. 5), and past the paper",
                          epilog=EPILOG_CIRCLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    circ.add_argument("--full", action="store_true",
                      help="all variants incl. cmu+dual and cmu+relevant, --mismatch and --eta-sweep (see below)")
    circ.add_argument("--reps", type=arg.positive_int, default=10, help="repetitions per variant (default 10)")
    circ.add_argument("--updates", type=arg.positive_int, default=200, help="PI2 updates (default 200)")
    circ.add_argument("--rollouts", type=arg.positive_int, default=10, help="rollouts per update (default 10)")
    circ.add_argument("--variants", type=arg.circle_variants, default=None,
                      help="comma-separated: r=3,r=4,r=5,r=6,r=7,cmu (default) and cmu+dual, cmu+relevant")
    circ.add_argument("--optimizer", type=arg.optimizer, default=None,
                      help="pi2-cma (the paper's, default), pi2, pibb, pibb-cma or cmaes")
    circ.add_argument("--variance", type=float, default=None, help="initial exploration variance (default 1)")
    circ.add_argument("--variances", type=arg.variant_values, default=None, metavar="VARIANT=V,...",
                      help="initial exploration variance per variant, e.g. cmu+dual=3 (others: --variance)")
    circ.add_argument("--n-explore", type=arg.positive_int, default=None,
                      help="relevant directions / second-layer kernels per joint of the combinations (default 5)")
    circ.add_argument("--sim-rate", type=float, default=None,
                      help="simulator control rate in Hz (default 500, the WAM's own control loop)")
    circ.add_argument("--eta", type=float, default=None, help="CMU threshold on sigma_1 / sigma_r (default 20)")
    circ.add_argument("--eta-sweep", type=arg.positive_floats, nargs="?", const="5,10,20,40,80", default=None,
                      metavar="ETA,...", help="also run cmu with each of these thresholds (default list 5,10,20,40,80)")
    circ.add_argument("--off-span", choices=("project", "keep"), default=None,
                      help="the model's weights outside span(K_co): project (Eq. 7; default) drops them for fixed "
                           "r and at CMU drops alike, keep holds them as a fixed offset")
    circ.add_argument("--mismatch", action="store_true",
                      help="also run r=7 and the best CMU combination on a plant with an unmodelled payload at the "
                           "wrist and viscous friction")
    circ.add_argument("--mismatch-variants", type=arg.mismatch_variants, default=None, metavar="VARIANT,...",
                      help="variants for --mismatch; 'best' is the CMU variant with the lowest final median cost "
                           "(default r=7,best)")
    circ.add_argument("--payload", type=float, default=None, help="payload (kg) of the mismatched plant (default 1.5)")
    circ.add_argument("--friction-share", type=float, default=None, metavar="S",
                      help="viscous friction of the mismatched plant, per joint S * tau_max N m s/rad (default 0.01)")
    circ.add_argument("--jobs", type=arg.positive_int, default=None, help="parallel processes (default: cores)")
    circ.add_argument("--together", type=arg.positive_int, default=None, metavar="N",
                      help="runs each process steps in lockstep, their rollouts one simulator batch (default 2); "
                           "the results do not depend on it")
    circ.add_argument("--seed", type=int, default=0)
    circ.add_argument("--report-from", default=None, metavar="CSV",
                      help="run nothing: rebuild circle.md, the statistics and the pictures from a finished run's "
                           "circle.csv (give --eta, --variance, --rollouts if they were not the defaults); with "
                           "--combinations, the finished comparison's folder")
    circ.add_argument("--optimizers", type=arg.optimizers, default=None, metavar="NAME[,NAME...]",
                      help="compare these optimisers on --variants (default cmu), each at its best variance")
    circ.add_argument("--combinations", action="store_true",
                      help="compare cmu+dual and cmu+relevant with r=7 and r=7+dual (PI2-CMA), each at its best "
                           "variance: does cmu+dual reach r=7's final cost in half the updates?")
    circ.add_argument("--grid", type=arg.positive_floats, default=None, metavar="V,...",
                      help="variances the sweep of --optimizers / --combinations starts from (default 0.316,1,3.16; "
                           "1,3.16,10 for --combinations)")
    circ.add_argument("--sweep-updates", type=arg.positive_int, default=50, help="updates of a sweep run (default 50)")
    circ.add_argument("--sweep-reps", type=arg.positive_int, default=2, help="runs per swept variance (default 2)")
    circ.add_argument("--out", default="output/circle", help="output folder (default output/circle)")
    circ.set_defaults(func=cmd_circle)


def cmd_circle_comparison(args):
    """``--optimizers`` and ``--combinations``: :mod:`~dmp_learning.tools.experiments.circle_optimizers`."""
    import os

    from ..experiments import circle_optimizers as co
    if args.optimizers and args.combinations:
        raise ValueError("--optimizers and --combinations are two comparisons: give one")
    given = [f"--{name.replace('_', '-')}" for name in ("full", "optimizer", "variance", "variances", "sim_rate", "eta",
                                                         "eta_sweep", "mismatch", "mismatch_variants", "payload",
                                                         "friction_share") if getattr(args, name) not in (None, False)]
    if args.optimizers and args.report_from:
        given.append("--report-from")
    if given:
        raise ValueError(f"{', '.join(given)}: not an option of --optimizers / --combinations, which sweep the "
                         f"variance themselves (see --help)")
    kw = dict(reps=args.reps, updates=args.updates, rollouts=args.rollouts, seed=args.seed,
              sweep_updates=args.sweep_updates, sweep_reps=args.sweep_reps)
    for name in ("n_explore", "together", "off_span"):
        if getattr(args, name) is not None:
            kw[name] = getattr(args, name)
    if args.grid:
        kw["grid"] = tuple(args.grid)
    if args.variants:
        kw["strategies"] = tuple(args.variants)
    jobs = args.jobs or os.cpu_count() or 1
    if args.combinations:
        s = co.combination_settings(**kw)
        if args.report_from:
            co.combinations_report_from(args.report_from, s)
        else:
            co.combinations_main(s, args.out, jobs=jobs)
    else:
        s = co.CircleOptimizerSettings(optimizers=tuple(args.optimizers), **kw)
        co.main(s, args.out, jobs=jobs)
    return 0


def cmd_circle(args):
    if args.optimizers or args.combinations:
        return cmd_circle_comparison(args)
    from ..experiments import circle_bench as circle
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
