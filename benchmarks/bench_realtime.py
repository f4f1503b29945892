#!/usr/bin/env python3
"""Processor cost of the ``sim`` node's realtime mode (the simulated joint_trajectory_controller).

In realtime mode the node advances the arm every publish period: each timer tick simulates the control steps
since the last one (two at 500 Hz with the 1 kHz control rate, ten at 100 Hz) and publishes ``joint_states``
and ``controller_state``.  An arm that stands still costs the same as one that moves, so the node's processor
use while it holds the arm is what it takes from the other processes of a launch or a test on the same cores.

What is measured, in one run on one machine:

* in this process, :class:`~dmp_learning.runtime.twin.ControllerTwin` ``advance`` + ``judge`` per tick, median
  over ``--ticks`` ticks of 2 ms (500 Hz) and of 10 ms (100 Hz), holding the arm and following a 2 s goal;
* the node itself (``sim --ros-args -p mode:=realtime``), started at each ``publish_rate``: its processor
  time (all threads, ``/proc/<pid>/task/*/schedstat``) over ``--window`` s once it runs, as a share of one
  core.

Usage::

    .venv/bin/python benchmarks/bench_realtime.py [--out output/bench] [--ticks 1000] [--window 10]
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from nodes import cpu_seconds, isolated_env, start, stop  # noqa: E402  (benchmarks/nodes.py)

RATES = (500.0, 100.0)


class _Quiet:
    def info(self, *args, **kwargs):
        pass

    warning = error = info


def tick_costs(period, ticks):
    """Median ms of ``advance`` + ``judge`` per tick of ``period`` s: (holding, following a goal)."""
    from dmp_learning.robot.model import WAM7_Q_WORK, load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.runtime import jtc
    from dmp_learning.runtime.twin import ControllerTwin

    robot = load_robot("wam7")
    q0 = np.array(WAM7_Q_WORK, dtype=float)
    twin = ControllerTwin(ComputedTorqueSim(robot), robot.joint_names, q0.copy(), np.zeros(robot.nv),
                          jtc.Tolerances.uniform(robot.nv, 0.0, 0.0, 0.0, 0.01), name="arm", log=_Quiet())
    now = 100.0

    def timed(n):
        nonlocal now
        spent = []
        for _ in range(n):
            now += period
            start_ = time.perf_counter()
            tick = twin.advance(now)
            if tick is not None:
                twin.judge(tick, now)
            spent.append(time.perf_counter() - start_)
        return 1e3 * statistics.median(spent)

    hold = timed(ticks)
    goal = q0 + 0.2
    twin.replace(twin.plan(robot.joint_names, [2.0], [list(goal)], [[]], [[]], 0.0, now, twin.tolerances))
    follow = timed(min(ticks, int(2.0 / period)))
    return hold, follow


def node_share(rate, window, tmp):
    """The realtime sim node's processor time over ``window`` s at ``publish_rate`` ``rate``, as a share of a
    core, measured once its start-up is over (its first joint state was published a few seconds before)."""
    env = isolated_env(tmp)
    proc = start(["sim", "--ros-args", "-p", "mode:=realtime", "-p", f"publish_rate:={rate}"], env, tmp,
                 f"sim_{int(rate)}")
    try:
        deadline = time.monotonic() + 60
        while "realtime mode" not in proc.log() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(3.0)
        before = cpu_seconds(proc.popen.pid)
        time.sleep(window)
        used = cpu_seconds(proc.popen.pid) - before
    finally:
        code = stop(proc)
    return used / window, code


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("output/bench"), help="directory for realtime.md")
    parser.add_argument("--ticks", type=int, default=1000, help="ticks timed in process per case")
    parser.add_argument("--window", type=float, default=10.0, help="s over which the node's processor use is read")
    args = parser.parse_args(argv)

    rows = []
    for rate in RATES:
        hold, follow = tick_costs(1.0 / rate, args.ticks)
        rows.append((rate, hold, follow))
    shares = []
    with tempfile.TemporaryDirectory() as tmp:
        for rate in RATES:
            shares.append(node_share(rate, args.window, Path(tmp)))

    load = os.getloadavg()
    lines = [
        f"# Realtime sim: processor cost ({datetime.date.today()}, {platform.node()}, {os.cpu_count()} cores, "
        f"load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f})",
        "",
        "| publish_rate | control steps per tick | advance + judge, holding (ms/tick) | following a goal (ms/tick) "
        "| the idle node, share of one core |",
        "|---:|---:|---:|---:|---:|",
    ]
    for (rate, hold, follow), (share, code) in zip(rows, shares):
        lines.append(f"| {rate:g} Hz | {int(round(1000.0 / rate))} | {hold:.3f} | {follow:.3f} | "
                     f"{100 * share:.1f} %{'' if code == 0 else f' (exit code {code})'} |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "realtime.md").write_text(text)
    return 0 if all(code == 0 for _, code in shares) else 1


if __name__ == "__main__":
    sys.exit(main())
