"""Speed of ``dmp-learning info`` and ``analyse`` on a large learning run.

Writes a run folder as the learner does (same record writer, same topics): ``--updates`` updates x
``--rollouts`` rollouts (+ the noise-free one) of a 20 s, 500 Hz, 7-joint circle DMP, each with its full
executed trajectory (here the DMP rollout plus sensor-like noise instead of a simulation: what is measured is
reading, not simulating).  Then times both commands as separate processes.

Usage: python benchmarks/bench_analysis.py [--updates 200] [--rollouts 10] [--out output/bench] [--keep]
"""
from __future__ import annotations

import argparse
import datetime
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent


def write_run(folder, updates, rollouts):
    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.robot.model import load_robot
    from dmp_learning.runtime.run import LearningRun, Outcome
    from dmp_learning.tools.experiments.circle_bench import builtin_dmp

    folder.mkdir(parents=True)
    robot = load_robot("wam7")
    dmp = builtin_dmp(robot, rate=500.0)
    dmp.save(folder / "model.yaml")
    cfg = LearnConfig(coordination="cmu", variance=1.0, cma=True, n_updates=updates, n_rollouts=rollouts)

    class FlatTask:                     # costs without forward kinematics: only the bag's size matters here
        def costs(self, y, yd, ydd):
            return np.sum(ydd**2, axis=-1)

    run = LearningRun(Learner(dmp, cfg), FlatTask())
    config = {"model": str(folder / "model.yaml"), "robot": "wam7", "task": "circle", **cfg.to_dict(),
              "coordination_param": "cmu", "joint_names": list(dmp.joint_names)}
    rng = np.random.default_rng(0)
    with BagWriter(folder / "rollouts") as bag:
        records.write_run_config(bag, config, 1)
        stamp = 1_000_000_000
        while not run.done:
            jobs = run.start_update()
            for job in jobs:
                q, qd, qdd = dmp.rollout(job.theta)
                noisy = q + 1e-4 * rng.standard_normal(q.shape)
                run.record(job.id, Outcome("ok", worker="/sim1", t=dmp.times(), q=noisy, qd=qd, qdd=qdd, effort=qdd,
                                           q_cmd=q, qd_cmd=qd, qdd_cmd=qdd))
            stamp += 1_000_000_000
            rec = run.finish_update(
                before_tell=lambda j, o, s=stamp: records.write_rollouts(bag, j, o, "standard", s, 7))
            records.write_update(bag, rec, stamp)
    return dmp


def timed(*args):
    t0 = time.perf_counter()
    proc = subprocess.run([str(BIN / "dmp-learning"), *map(str, args)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=200)
    ap.add_argument("--rollouts", type=int, default=10)
    ap.add_argument("--out", default="output/bench")
    ap.add_argument("--keep", action="store_true", help="keep the generated run folder")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_analysis_"))
    folder = tmp / "run"
    t0 = time.perf_counter()
    dmp = write_run(folder, args.updates, args.rollouts)
    t_write = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in (folder / "rollouts").iterdir())
    n = args.updates * (args.rollouts + 1) + 1
    t_info = timed("info", folder)
    t_analyse = timed("analyse", folder, "--out", tmp / "analysis")
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    text = "\n".join([
        f"# info / analyse speed ({datetime.datetime.now().isoformat(timespec='seconds')}, {cpu}, "
        f"{os.cpu_count()} cores)",
        "", f"A run of {args.updates} updates x {args.rollouts} rollouts (+1 noise-free each): {n} rollouts of "
        f"{dmp.duration:.0f} s at {1 / dmp.dt:.0f} Hz, 7 joints; bag {size / 1e9:.2f} GB "
        f"(written in {t_write:.0f} s).",
        "", "| command | wall time (s) |", "|---|---:|",
        f"| dmp-learning info | {t_info:.2f} |", f"| dmp-learning analyse (6 figures + report) | {t_analyse:.2f} |",
        "", "Both include starting Python and importing numpy, rosbags and (analyse) matplotlib and Pinocchio."])
    print(text)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "analysis.md").write_text(text + "\n")
    if not args.keep:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
