#!/usr/bin/env python3
"""Speed of the built-in demonstrations (dmp_learning.robot.teach): a target, so timed here, not in the tests.

``circle_demonstration(load_robot("wam7"))`` with its defaults (a 20 s loop between 1 s holds, 500 Hz: 11,001
samples, solved by wrist IK sample by sample) should take under 1.5 s, so that the tests and the teach-mode
simulator that call it start quickly; ``coaching_demonstration`` is timed alongside.  Wall-clock medians of
``--repeats`` calls after one untimed warm-up; the load average is printed because the machine is shared.

    .venv/bin/python benchmarks/bench_teach.py [--out output/bench] [--repeats 5]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import statistics
import sys
import time
from pathlib import Path

try:
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration, coaching_demonstration
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration, coaching_demonstration

TARGET_S = 1.5


def median_wall(call, repeats):
    call()
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), min(walls)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/bench"), help="directory for teach.md")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per function (median reported)")
    args = parser.parse_args(argv)

    robot = load_robot("wam7")
    rows = []
    for name, call in (("circle_demonstration (defaults)", lambda: circle_demonstration(robot)),
                       ("coaching_demonstration (defaults)", lambda: coaching_demonstration(robot))):
        median, best = median_wall(call, args.repeats)
        verdict = "met" if median < TARGET_S else "NOT met"
        rows.append(f"| {name} | {median:.3f} s | {best:.3f} s | < {TARGET_S:g} s: {verdict} |")
    text = "\n".join([
        "# Built-in demonstrations: generation time",
        "",
        f"{_dt.datetime.now().isoformat(timespec='seconds')}, Python {platform.python_version()}, "
        f"{platform.machine()}, load average {os.getloadavg()[0]:.2f}; medians of {args.repeats} calls.",
        "",
        "| function | median | best | target |",
        "|---|---|---|---|",
        *rows,
    ]) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "teach.md").write_text(text)
    print(f"written to {args.out / 'teach.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
