#!/usr/bin/env python3
"""Speed of the computed-torque simulator (dmp_learning.robot.simulator) on the 7-DOF Barrett WAM.

What is measured, in one run on one machine:

* batch simulation: ``ComputedTorqueSim(load_robot("wam7")).run(...)`` of a 20 s joint-space sinusoid around
  the working configuration q_c, given at 500 Hz and simulated at 1 kHz (20,000 control steps, one
  ``rnea`` + one ``aba`` each, semi-implicit Euler, no substeps) -- wall time, real-time factor (simulated
  seconds per wall-clock second) and cost per control step;
* for comparison, Pinocchio's raw per-call cost of ``pinocchio.rnea`` and ``pinocchio.aba`` on the same model,
  called from Python in a tight loop (so the per-step overhead of the simulator is the difference).

Times are medians over repetitions (``time.perf_counter``, garbage collector off during each timed call, one
untimed warm-up first).  Usage::

    .venv/bin/python benchmarks/bench_sim.py [--out output/bench] [--repeats 5]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import gc
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

try:
    from dmp_learning.robot.model import WAM7_Q_WORK, load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from dmp_learning.robot.model import WAM7_Q_WORK, load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim

import pinocchio as pin

TARGET_RTF = 50.0  # the simulator should run at least 50x faster than real time


def reference(duration, ref_rate, period=2.0):
    """q_c + A sin(2 pi t / period) with A = 0.3 rad (0.15 on J2, J4), and its exact derivatives."""
    t = np.arange(int(round(duration * ref_rate)) + 1) / ref_rate
    amplitude = 0.3 * np.array([1.0, 0.5, 1.0, 0.5, 1.0, 1.0, 1.0])
    w = 2 * np.pi / period
    s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
    return t, WAM7_Q_WORK + amplitude * s, amplitude * w * c, -amplitude * w**2 * s


def timed(func, repeats):
    func()  # warm-up
    times = []
    for _ in range(repeats):
        gc.disable()
        try:
            start = time.perf_counter()
            func()
            times.append(time.perf_counter() - start)
        finally:
            gc.enable()
    return statistics.median(times), min(times)


def raw_call_cost(robot, calls, repeats):
    """Median per-call cost (s) of pinocchio.rnea and pinocchio.aba at states drawn around q_c."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    q = WAM7_Q_WORK + 0.3 * rng.standard_normal((calls, 7))
    v = rng.standard_normal((calls, 7))
    a = rng.standard_normal((calls, 7))
    rnea, aba = pin.rnea, pin.aba

    def loop_rnea():
        for i in range(calls):
            rnea(model, data, q[i], v[i], a[i])

    def loop_aba():
        for i in range(calls):
            aba(model, data, q[i], v[i], a[i])

    return timed(loop_rnea, repeats)[0] / calls, timed(loop_aba, repeats)[0] / calls


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/bench"), help="directory for sim.md")
    parser.add_argument("--duration", type=float, default=20.0, help="trajectory length (s)")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate (Hz)")
    parser.add_argument("--ref-rate", type=float, default=500.0, help="reference sample rate (Hz)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions (median reported)")
    args = parser.parse_args(argv)

    robot = load_robot("wam7")
    sim = ComputedTorqueSim(robot, rate=args.rate)
    t, q, qd, qdd = reference(args.duration, args.ref_rate)
    result = sim.run(t, q, qd, qdd)
    steps = int(round(args.duration * args.rate)) + 1
    wall, best = timed(lambda: sim.run(t, q, qd, qdd), args.repeats)
    per_step = wall / steps
    rnea_cost, aba_cost = raw_call_cost(robot, steps, args.repeats)
    rtf = args.duration / wall

    rows = [
        ("trajectory", f"WAM 7-DOF, {args.duration:g} s, reference {args.ref_rate:g} Hz, control {args.rate:g} Hz "
                       f"({steps} steps, semi-implicit Euler, 1 substep)"),
        ("wall time (median / best)", f"{wall:.3f} s / {best:.3f} s"),
        ("real-time factor", f"{rtf:.0f}x (target >= {TARGET_RTF:g}x: {'met' if rtf >= TARGET_RTF else 'NOT met'})"),
        ("cost per control step", f"{per_step * 1e6:.2f} us"),
        ("pinocchio rnea per call", f"{rnea_cost * 1e6:.2f} us"),
        ("pinocchio aba per call", f"{aba_cost * 1e6:.2f} us"),
        ("pinocchio rnea + aba", f"{(rnea_cost + aba_cost) * 1e6:.2f} us "
                                 f"({100 * (rnea_cost + aba_cost) / per_step:.0f} % of a step)"),
        ("simulator overhead per step", f"{(per_step - rnea_cost - aba_cost) * 1e6:.2f} us"),
        ("max tracking error (check)", f"{np.abs(result.tracking_error()).max():.2e} rad, "
                                       f"{result.saturated} saturated samples"),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f"| {'metric':<{width}} | value |", f"|{'-' * (width + 2)}|-------|"]
    lines += [f"| {name:<{width}} | {value} |" for name, value in rows]
    header = [
        "# Computed-torque simulator speed",
        "",
        f"{_dt.datetime.now().isoformat(timespec='seconds')}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, pinocchio {pin.__version__}, {platform.machine()} "
        f"({platform.processor() or 'unknown CPU'}), one core; medians of {args.repeats} runs.",
        "",
    ]
    text = "\n".join(header + lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sim.md").write_text(text)
    print(f"written to {args.out / 'sim.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
