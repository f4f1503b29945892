#!/usr/bin/env python3
"""Bytes per rollout record for each ``rollout_record`` choice of the learner, measured side by side in one run.

The demo's movement: the taught circle (20 s loop of the built-in teacher on the WAM), fitted with 30 kernels on
a 100 Hz grid as ``dmp-learning demo`` fits it; the circle task (Sec. IV-B) scores it.  ``--updates`` updates of
``--rollouts`` explorations plus the noise-free rollout are executed by the computed-torque simulator (1 kHz,
the sim node's default rate, results on the reference grid) and each rollout is logged by the learner's own
record writer into three bags at once, one per choice: the same outcomes, so the sizes compare exactly.

Reported per choice: the serialised size of one exploration record and of one noise-free record (CDR bytes),
the bag's bytes per rollout (MCAP file size over the number of Rollout records: chunk, index and Update
records included), what a run of the demo's length and of the paper's 200 updates would write, the time to
read every record back with its velocities (recomputed where the record has none), and how far the
recomputed velocities and accelerations are from the simulator's own.

Usage: python benchmarks/bench_footprint.py [--updates 3] [--rollouts 10] [--out output/bench]
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

try:
    import dmp_learning  # noqa: F401
except ImportError:  # run from a checkout without the package installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DEMO_UPDATES = 130          # dmp_learning.tools.demo.DEFAULT_UPDATES
PAPER_UPDATES = 200


def simulate(folder, updates, rollouts):
    """Run the learning loop in-process and log every rollout with each choice; returns (folders, outcomes, n)."""
    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.demonstration import fit_recording
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.robot.teach import circle_demonstration
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.run import LearningRun, Outcome
    from dmp_learning.runtime.safety import Limits
    from dmp_learning.tools.experiments.circle_bench import circle_task

    robot = load_robot("wam7")
    t, q = circle_demonstration(robot, duration=20.0, hold=0.5, seed=0)
    dmp = fit_recording(t, q, n_basis=30, rate=100.0, joint_names=list(robot.joint_names)).dmp
    dmp.save(folder / "model.yaml")
    cfg = LearnConfig(coordination="cmu", n_updates=updates, n_rollouts=rollouts)
    run = LearningRun(Learner(dmp, cfg), circle_task(dmp, robot))
    gen, sim = ReferenceGenerator(dmp, Limits.from_robot(robot)), ComputedTorqueSim(robot, rate=1000.0)
    folders, bags = {}, {}
    for keep in records.RECORD_CHOICES:
        folders[keep] = folder / keep
        folders[keep].mkdir()
        bags[keep] = BagWriter(folders[keep] / "rollouts")
        config = {"model": str(folder / "model.yaml"), "robot": "wam7", "task": "circle", **cfg.to_dict(),
                  "coordination_param": "cmu", "joint_names": list(robot.joint_names), "rollout_record": keep}
        records.write_run_config(bags[keep], config, 1)
    outcomes, stamp = {}, 1_000_000_000
    while not run.done:
        jobs = run.start_update()
        for job in jobs:
            ref = gen.reference(job.theta, job.theta_e)
            res = sim.run(ref.t, ref.q, ref.qd, ref.qdd)
            out = Outcome("ok", worker="/sim1", t=res.t, q=res.q, qd=res.qd, qdd=res.qdd, effort=res.effort,
                          q_cmd=ref.q, qd_cmd=ref.qd, qdd_cmd=ref.qdd)
            run.record(job.id, out)
            outcomes[job.update, job.index] = (job, out)
        stamp += 1_000_000_000

        def log(jobs, outs, s=stamp):
            for keep, bag in bags.items():
                records.write_rollouts(bag, jobs, outs, cfg.strategy, s, dmp.n_dof, keep=keep)

        rec = run.finish_update(before_tell=log)
        for bag in bags.values():
            records.write_update(bag, rec, stamp)
    for bag in bags.values():
        bag.close()
    return folders, outcomes, dmp


def record_bytes(job, outcome, keep, n_dof):
    from dmp_learning.bags import records, types

    msg = records.rollout_message(job, outcome, "standard", 1, n_dof, keep)
    return len(types.typestore().serialize_cdr(msg, types.ROLLOUT))


def read_back(folder, outcomes):
    """Seconds to read every Rollout record with its velocities, and the worst relative derivative errors."""
    from dmp_learning.bags import records
    from dmp_learning.bags.reader import Bag
    from dmp_learning.bags.runs import executed, has_trajectory

    start = time.perf_counter()
    got = []
    for *_, m in Bag(folder / "rollouts").messages([records.ROLLOUTS_TOPIC]):
        got.append((int(m.update), int(m.index), executed(m) if has_trajectory(m) else None))
    seconds = time.perf_counter() - start
    err_v, err_a, with_traj = 0.0, 0.0, 0
    for u, i, ex in got:
        if ex is None:
            continue
        with_traj += 1
        out = outcomes[u, i][1]
        err_v = max(err_v, np.abs(ex.qd - out.qd).max() / np.abs(out.qd).max())
        err_a = max(err_a, np.abs(ex.qdd - out.qdd).max() / np.abs(out.qdd).max())
    return seconds, len(got), with_traj, err_v, err_a


def fmt_bytes(n):
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("KB", 1e3)):
        if n >= size:
            return f"{n / size:,.1f} {unit}"
    return f"{n:,.0f} B"


def main(argv=None):
    from dmp_learning.bags import records

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=3, help="learning updates to execute (default: 3)")
    ap.add_argument("--rollouts", type=int, default=10, help="explorations per update (default: 10)")
    ap.add_argument("--out", type=Path, default=Path("output/bench"), help="directory for footprint.md")
    ap.add_argument("--keep", action="store_true", help="keep the generated run folders")
    args = ap.parse_args(argv)
    if args.updates < 1 or args.rollouts < 1:
        ap.error("--updates and --rollouts must be at least 1")
    load = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="bench_footprint_"))
    try:
        t0 = time.perf_counter()
        folders, outcomes, dmp = simulate(tmp, args.updates, args.rollouts)
        t_run = time.perf_counter() - t0
        n_steps = next(iter(outcomes.values()))[1].t.size
        explore = next((j, o) for j, o in outcomes.values() if not j.noise_free)
        noise_free = next((j, o) for j, o in outcomes.values() if j.noise_free)
        per_update = args.rollouts + 1
        rows, full_bag = [], None
        for keep, _meaning in records.RECORD_CHOICES.items():
            b_exp = record_bytes(*explore, keep, dmp.n_dof)
            b_nf = record_bytes(*noise_free, keep, dmp.n_dof)
            bag = sum(f.stat().st_size for f in (folders[keep] / "rollouts").glob("*.mcap"))
            seconds, n_read, with_traj, err_v, err_a = read_back(folders[keep], outcomes)
            per_rollout = bag / n_read
            full_bag = full_bag or per_rollout
            recomputed = keep == "positions"
            rows.append(
                f"| `{keep}` | {fmt_bytes(b_exp)} | {fmt_bytes(b_nf)} | {fmt_bytes(per_rollout)} | "
                f"{per_rollout / full_bag:.1%} | {fmt_bytes(per_rollout * (DEMO_UPDATES * per_update + 1))} | "
                f"{fmt_bytes(per_rollout * (PAPER_UPDATES * per_update + 1))} | {1e3 * seconds / n_read:.2f} | "
                + (f"{err_v:.2%} / {err_a:.2%}" if recomputed else "recorded" if with_traj else "-") + " |")
        lines = [
            "# Rollout record footprint per `rollout_record` choice",
            "",
            f"- Date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}; "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; load average before the run "
            f"{load[0]:.2f} (1 min), {load[1]:.2f} (5 min)",
            f"- Movement: the demo's taught circle, {dmp.n_dof} joints, {n_steps:,} steps of {1e3 * dmp.dt:g} ms "
            f"({dmp.duration:.1f} s); circle task (cost terms and distances logged); {args.updates} updates x "
            f"({args.rollouts} explorations + the noise-free rollout), executed by the simulator and logged with "
            f"every choice in the same run ({len(outcomes)} rollouts, {t_run:.0f} s)",
            f"- Projections: bag bytes per rollout x the rollouts of the demo's {DEMO_UPDATES} updates and of the "
            f"paper's {PAPER_UPDATES} ({per_update} rollouts per update, plus the final noise-free one)",
            "- Read: ms per record to read the whole bag back (rosbags) with `bags.runs.executed` (velocities and "
            "accelerations recomputed where the record has none); error: the largest difference between the "
            "recomputed and the simulator's own velocities / accelerations, relative to the rollout's peak",
            "",
            "| choice | exploration record | noise-free record | bag per rollout | of `full` | demo run | "
            f"{PAPER_UPDATES}-update run | read (ms/record) | recomputed qd / qdd error |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
            *rows,
            "",
            *(f"- `{keep}`: {meaning}" for keep, meaning in records.RECORD_CHOICES.items()),
            "",
        ]
        text = "\n".join(lines)
        print(text)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "footprint.md").write_text(text)
        print(f"written to {args.out / 'footprint.md'}")
        if args.keep:
            print(f"run folders kept in {tmp}")
    finally:
        if not args.keep:
            shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
