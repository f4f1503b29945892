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

One small private module per command: ``_viapoint``, ``_circle`` (the two ``bench`` experiments), ``_fit``,
``_demo``, ``_runs`` (``info``, ``export``, ``analyse``, ``compare``) and ``_play``; ``_types`` holds the argument
types that check an option's text.
"""
from __future__ import annotations

import argparse
import sys

from . import _circle, _demo, _fit, _play, _runs, _viapoint


def build_parser():
    parser = argparse.ArgumentParser(prog="dmp-learning", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_bench, _fit.add_fit, _demo.add_demo, _runs.add_info, _runs.add_export, _runs.add_analyse,
                _runs.add_compare, _play.add_play):
        add(sub)
    return parser


def _add_bench(sub):
    """``bench viapoint`` and ``bench circle``: the paper's experiments."""
    bench = sub.add_parser("bench", help="run one of the paper's experiments")
    experiments = bench.add_subparsers(dest="experiment", required=True)
    _viapoint.add_viapoint(experiments)
    _circle.add_circle(experiments)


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

