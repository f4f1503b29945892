#!/usr/bin/env python3
"""Speed of the computed-torque simulator (dmp_learning.robot.simulator) on the 7-DOF Barrett WAM.

What is measured, in one run on one machine:

* one trajectory: ``ComputedTorqueSim(load_robot("wam7")).run(...)`` of a 20 s joint-space sinusoid around
  the working configuration q_c, given at 500 Hz and simulated at 1 kHz (20,001 control steps, one
  ``rnea`` + one ``aba`` each, semi-implicit Euler, no substeps) -- wall time, real-time factor (simulated
  seconds per wall-clock second) and cost per control step;
* a batch of K = 10 such trajectories (different amplitudes, periods and phases), run as one batch
  (``run`` with arrays of shape (K, N, 7)) and, for comparison, as K single runs one after the other --
  wall times and the cost per robot and control step;
* the same batch with the simulator's default exact cancellation (a perfect model without noise needs no
  ``aba`` where no torque saturates: ``qdd = a_cmd``), which the in-process benchmarks get; the target below
  is about the general path, so the other rows call ``aba`` at every step (``exact_cancellation=False``);
* Pinocchio's raw costs on the same model, called from Python: ``pinocchio.rnea`` and ``pinocchio.aba``
  (default, LOCAL convention) per call in a tight loop, ``aba`` in the WORLD convention (the one
  ``abaInParallel`` uses), and ``rneaInParallel`` + ``abaInParallel`` on (7, K) blocks per robot.

The target is a ratio within this run: the batch's cost per robot and step at most 1.5x one
``pinocchio.rnea`` + one ``pinocchio.aba`` call.  The machine may be shared, so every repetition times the raw
Pinocchio loops just before and just after the simulator runs and forms its ratio from those; the table gives
the median ratio and each repetition's.  Times are medians over repetitions (``time.perf_counter``; the ratio
also with ``time.process_time``, which leaves out the time the process waited for a core), garbage collector
off during each timed call, one untimed warm-up first.  Usage::

    .venv/bin/python benchmarks/bench_sim.py [--out output/bench] [--repeats 5] [--batch 10]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import gc
import os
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
TARGET_BATCH_RATIO = 1.5  # batch cost per robot and step / (one rnea + one aba call)


def reference(duration, ref_rate, period=2.0, scale=1.0, phase=0.0):
    """q_c + A sin(2 pi t / period + phase) with A = 0.3 scale rad (halved on J2, J4), and its exact derivatives."""
    t = np.arange(int(round(duration * ref_rate)) + 1) / ref_rate
    amplitude = 0.3 * scale * np.array([1.0, 0.5, 1.0, 0.5, 1.0, 1.0, 1.0])
    w = 2 * np.pi / period
    s, c = np.sin(w * t + phase)[:, None], np.cos(w * t + phase)[:, None]
    return t, WAM7_Q_WORK + amplitude * s, amplitude * w * c, -amplitude * w**2 * s


def batch_reference(duration, ref_rate, n_traj):
    """K sinusoids like :func:`reference`, with amplitudes 0.6-1.0 x, periods 1.6-2.5 s and phases spread."""
    parts = [reference(duration, ref_rate, period=1.6 + 0.9 * k / max(n_traj - 1, 1),
                       scale=0.6 + 0.4 * k / max(n_traj - 1, 1), phase=2 * np.pi * k / n_traj)
             for k in range(n_traj)]
    return (parts[0][0],) + tuple(np.stack([p[i] for p in parts]) for i in (1, 2, 3))


def clocked(func):
    """One call of ``func`` with the garbage collector off: (wall-clock s, CPU s of this process)."""
    gc.disable()
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        func()
        return time.perf_counter() - wall, time.process_time() - cpu
    finally:
        gc.enable()


def raw_call_loops(robot, calls, n_traj):
    """Loops of ``calls`` pinocchio.rnea, pinocchio.aba (LOCAL), pinocchio.aba (WORLD) calls, and of
    ``calls // n_traj`` rneaInParallel / abaInParallel calls on (7, n_traj) blocks (one thread), at states
    drawn around q_c; name -> (loop, robot evaluations per loop)."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    q = WAM7_Q_WORK + 0.3 * rng.standard_normal((calls, 7))
    v = rng.standard_normal((calls, 7))
    a = rng.standard_normal((calls, 7))
    rnea, aba, world = pin.rnea, pin.aba, pin.Convention.WORLD

    def loop_rnea():
        for i in range(calls):
            rnea(model, data, q[i], v[i], a[i])

    def loop_aba():
        for i in range(calls):
            aba(model, data, q[i], v[i], a[i])

    def loop_aba_world():
        for i in range(calls):
            aba(model, data, q[i], v[i], a[i], world)

    blocks = calls // n_traj
    pool = pin.ModelPool(model, 1)
    qb, vb, ab = (x[:blocks * n_traj].reshape(blocks, n_traj, 7).transpose(0, 2, 1) for x in (q, v, a))
    out = np.empty((n_traj, 7)).T
    rnea_par, aba_par = pin.rneaInParallel, pin.abaInParallel

    def loop_rnea_par():
        for i in range(blocks):
            rnea_par(1, pool, qb[i], vb[i], ab[i], out)

    def loop_aba_par():
        for i in range(blocks):
            aba_par(1, pool, qb[i], vb[i], ab[i], out)

    return {"rnea": (loop_rnea, calls), "aba": (loop_aba, calls), "aba_world": (loop_aba_world, calls),
            "rnea_par": (loop_rnea_par, blocks * n_traj), "aba_par": (loop_aba_par, blocks * n_traj)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("output/bench"), help="directory for sim.md")
    parser.add_argument("--duration", type=float, default=20.0, help="trajectory length (s)")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate (Hz)")
    parser.add_argument("--ref-rate", type=float, default=500.0, help="reference sample rate (Hz)")
    parser.add_argument("--batch", type=int, default=10, help="rollouts in the batch (K)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions (median reported)")
    args = parser.parse_args(argv)

    robot = load_robot("wam7")
    # The target is about the general plant path: one aba per step.  The perfect-model plant without noise
    # skips it where nothing saturates (exact cancellation); that is timed separately ("batch_cancel").
    sim = ComputedTorqueSim(robot, rate=args.rate, exact_cancellation=False)
    sim_cancel = ComputedTorqueSim(robot, rate=args.rate)
    n_traj = args.batch
    steps = int(round(args.duration * args.rate)) + 1
    t, q, qd, qdd = reference(args.duration, args.ref_rate)
    tb, qb, qdb, qddb = batch_reference(args.duration, args.ref_rate, n_traj)

    def one_by_one():
        for k in range(n_traj):
            sim.run(tb, qb[k], qdb[k], qddb[k])

    raw = raw_call_loops(robot, steps, n_traj)
    runs = {"single": lambda: sim.run(t, q, qd, qdd), "batch": lambda: sim.run(tb, qb, qdb, qddb),
            "sequential": one_by_one, "batch_cancel": lambda: sim_cancel.run(tb, qb, qdb, qddb)}
    result, batch_result = sim.run(t, q, qd, qdd), sim.run(tb, qb, qdb, qddb)  # warm-up and checks
    for loop, _ in raw.values():
        loop()
    # Every repetition times the raw Pinocchio loops just before and just after the simulator runs, so the
    # ratio of a repetition compares costs measured under the same load; medians over repetitions.
    samples = {name: [] for name in list(runs) + list(raw)}  # per robot-step (or per call) costs: (wall, cpu)
    ratios = []
    for _ in range(args.repeats):
        before = {name: clocked(loop) for name, (loop, _) in raw.items()}
        timed_runs = {name: clocked(func) for name, func in runs.items()}
        after = {name: clocked(loop) for name, (loop, _) in raw.items()}
        for name, (_, evaluations) in raw.items():
            samples[name].append(tuple((b + a) / 2 / evaluations for b, a in zip(before[name], after[name])))
        samples["single"].append(tuple(x / steps for x in timed_runs["single"]))
        for name in ("batch", "sequential", "batch_cancel"):
            samples[name].append(tuple(x / (steps * n_traj) for x in timed_runs[name]))
        ratios.append(tuple(samples["batch"][-1][c] / (samples["rnea"][-1][c] + samples["aba"][-1][c])
                            for c in (0, 1)))

    def med(name, clock=0):
        return statistics.median(x[clock] for x in samples[name])

    per_step, per_robot_step, seq_robot_step = med("single"), med("batch"), med("sequential")
    rnea_cost, aba_cost = med("rnea"), med("aba")
    ratio_wall = statistics.median(r[0] for r in ratios)
    ratio_cpu = statistics.median(r[1] for r in ratios)
    def verdict(ratio):
        return "met" if ratio <= TARGET_BATCH_RATIO else "NOT met"

    rtf = args.duration / (per_step * steps)

    def us(x):
        return f"{x * 1e6:.2f} us"

    rows = [
        ("trajectory", f"WAM 7-DOF, {args.duration:g} s, reference {args.ref_rate:g} Hz, control {args.rate:g} Hz "
                       f"({steps} steps, semi-implicit Euler, 1 substep)"),
        ("K = 1: wall time", f"{per_step * steps:.3f} s"),
        ("K = 1: real-time factor",
         f"{rtf:.0f}x (target >= {TARGET_RTF:g}x: {'met' if rtf >= TARGET_RTF else 'NOT met'})"),
        ("K = 1: cost per control step", us(per_step)),
        (f"K = {n_traj}: one batch, wall time", f"{per_robot_step * steps * n_traj:.3f} s"),
        (f"K = {n_traj}: {n_traj} single runs in a row, wall time",
         f"{seq_robot_step * steps * n_traj:.3f} s (the batch is {seq_robot_step / per_robot_step:.2f}x faster)"),
        (f"K = {n_traj}: batch cost per control step", us(per_robot_step * n_traj)),
        (f"K = {n_traj}: batch cost per robot and step", us(per_robot_step)),
        (f"K = {n_traj}: the same with exact cancellation (perfect model, no noise: no aba where nothing "
         f"saturates)", us(med("batch_cancel"))),
        ("pinocchio rnea per call", us(rnea_cost)),
        ("pinocchio aba per call (LOCAL, default)", us(aba_cost)),
        ("pinocchio aba per call (WORLD)", us(med("aba_world"))),
        ("pinocchio rnea + aba", f"{us(rnea_cost + aba_cost)} ({100 * (rnea_cost + aba_cost) / per_step:.0f} % of a "
                                 f"K = 1 step)"),
        (f"rneaInParallel + abaInParallel per robot (K = {n_traj})",
         f"{us(med('rnea_par') + med('aba_par'))} ({us(med('rnea_par'))} + {us(med('aba_par'))})"),
        ("**batch per robot-step / (rnea + aba), wall clock**",
         f"**{ratio_wall:.2f}** (target <= {TARGET_BATCH_RATIO:g}: {verdict(ratio_wall)}); per repetition "
         + ", ".join(f"{r[0]:.2f}" for r in ratios)),
        ("**batch per robot-step / (rnea + aba), CPU time**",
         f"**{ratio_cpu:.2f}** (target <= {TARGET_BATCH_RATIO:g}: {verdict(ratio_cpu)}); per repetition "
         + ", ".join(f"{r[1]:.2f}" for r in ratios)),
        ("K = 1 overhead per step (beyond rnea + aba)", us(per_step - rnea_cost - aba_cost)),
        (f"K = {n_traj} overhead per robot-step (beyond the batched calls)",
         us(per_robot_step - med("rnea_par") - med("aba_par"))),
        ("max tracking error (check)", f"K = 1: {np.abs(result.tracking_error()).max():.2e} rad, "
                                       f"{result.saturated} saturated samples; K = {n_traj}: "
                                       f"{np.abs(batch_result.tracking_error()).max():.2e} rad, "
                                       f"{int(batch_result.saturated.sum())} saturated samples"),
    ]
    width = max(len(name) for name, _ in rows)
    lines = [f"| {'metric':<{width}} | value |", f"|{'-' * (width + 2)}|-------|"]
    lines += [f"| {name:<{width}} | {value} |" for name, value in rows]
    header = [
        "# Computed-torque simulator speed",
        "",
        f"{_dt.datetime.now().isoformat(timespec='seconds')}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, pinocchio {pin.__version__}, {platform.machine()} "
        f"({platform.processor() or 'unknown CPU'}, {os.cpu_count()} cores), one thread; wall-clock medians of "
        f"{args.repeats} repetitions, load average {os.getloadavg()[0]:.1f} at the end.",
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
