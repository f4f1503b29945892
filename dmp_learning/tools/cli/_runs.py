"""``dmp-learning info``, ``export``, ``analyse`` and ``compare``: reading bags and learning runs."""
from __future__ import annotations

import argparse
import sys


def add_info(sub):
    """``info``: what a bag or a run folder holds."""
    info = sub.add_parser("info", help="what a bag or run folder holds: topics, counts, robot, learning summary",
                          epilog="examples:\n  dmp-learning info output/demo_20261214_170124\n"
                                 "  dmp-learning info output/demo_20261214_170124/demonstration",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    info.add_argument("bag", help="a bag folder, an .mcap or .db3 file, or a learning run's output folder")
    info.set_defaults(func=cmd_info)


def cmd_info(args):
    from ..analysis import info_text
    print(info_text(args.bag))
    return 0


def add_export(sub):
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
    exp.set_defaults(func=cmd_export)


def cmd_export(args):
    from ..analysis import export
    out, n, warnings = export(args.bag, args.topic, args.format, args.output)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {n} messages of {args.topic} to {out}")
    return 0


def add_analyse(sub):
    """``analyse``: figures and a report of one learning run."""
    ana = sub.add_parser("analyse", help="figures and a Markdown report of one learning run",
                         epilog="examples:\n  dmp-learning analyse output/demo_20261214_170124 --out report/\n"
                                "  dmp-learning analyse run1/rollouts --demo circle_demo --out report/",
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    ana.add_argument("bag", help="a learning run's output folder or its rollouts bag")
    ana.add_argument("--demo", default=None, help="demonstration bag (default: <run>/demonstration if present)")
    ana.add_argument("--out", default=None, help="output folder (default <run>/analysis)")
    ana.set_defaults(func=cmd_analyse)


def cmd_analyse(args):
    from pathlib import Path

    from ..plots import analyse
    out = args.out or str(Path(args.bag) / "analysis")
    text, figures = analyse(args.bag, out, demo=args.demo)
    print(text)
    print(f"wrote {len(figures)} figures and report.md to {out}")
    return 0


def add_compare(sub):
    """``compare``: the learning curves of several runs."""
    cmp_ = sub.add_parser("compare", help="learning curves of several runs on one plot, with a table",
                          epilog="examples:\n  dmp-learning compare runA runB --labels cmu,r=4 --out cmp/\n"
                                 "  dmp-learning compare a1 a2 b1 b2 --labels cmu,cmu,r4,r4   # repetitions",
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    cmp_.add_argument("bags", nargs="+")
    cmp_.add_argument("--labels", default=None, help="comma-separated, one per run; equal labels = repetitions")
    cmp_.add_argument("--out", default="output/compare")
    cmp_.set_defaults(func=cmd_compare)


def cmd_compare(args):
    from ..plots import compare
    labels = [ln.strip() for ln in args.labels.split(",")] if args.labels else None
    print(compare(args.bags, labels, args.out))
    print(f"wrote {args.out}/compare.png and compare.md")
    return 0
