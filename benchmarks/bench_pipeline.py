"""Overhead of the ROS pipeline per rollout, and learner wall time with one and two workers.

1. A 20 s, 500 Hz WAM rollout, measured two ways in alternation (so that a slow spell of the machine hits both):
   in this process, the safety-gated reference plus the 1 kHz simulation; and over DDS, the round trip from a
   rollout request to a separate generator process, the reference to a separate sim process and the executed
   trajectory back, followed by logging the rollout to the MCAP bag.  The sim reports the wall time of its
   simulation (``compute_ms``), so the pipeline's own cost per rollout (messages, serialisation, logging) is
   measured directly as round trip + logging - the sim's simulation time - the reference's time.  The
   difference between the round trip and the in-process run is shown too; it also contains the
   process-to-process spread of the simulation's own speed.
2. The learner node with one and with two simulator workers for ``--updates`` updates of 10 rollouts (the
   same 20 s, 500 Hz task); the per-update time is also scaled to 200 updates, labelled as such.

Usage: python benchmarks/bench_pipeline.py [--rollouts 10] [--updates 10] [--out output/bench]
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent

from nodes import isolated_env, start, stop  # noqa: E402  (benchmarks/nodes.py)





def make_model(path):
    from dmp_learning.experiments.circle import builtin_dmp
    from dmp_learning.robot.model import load_robot
    robot = load_robot("wam7")
    dmp = builtin_dmp(robot, rate=500.0)
    dmp.save(path)
    return robot, dmp


def in_process_runner(robot, dmp):
    """A function timing one in-process rollout: (reference s, reference + simulation s)."""
    from dmp_learning.generator import ReferenceGenerator
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.safety import Limits
    gen = ReferenceGenerator(dmp, Limits.from_robot(robot))
    sim = ComputedTorqueSim(robot)

    def run():
        t0 = time.perf_counter()
        ref = gen.reference(dmp.theta)
        t1 = time.perf_counter()
        sim.run(ref.t, ref.q, ref.qd, ref.qdd)
        return t1 - t0, time.perf_counter() - t0
    return run


def round_trips(robot, dmp, env, n, tmp):
    """``n`` alternations of an in-process rollout and a DDS round trip + logging; arrays of seconds."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from dmp_learning import wire
    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.nodes.common import REQUEST_DEPTH, bulk_qos
    from dmp_learning.run import Job, Outcome

    in_process = in_process_runner(robot, dmp)
    procs = [start(["sim", "--ros-args", "-r", "__ns:=/w"], env, tmp),
             start(["generator", "--ros-args", "-p", f"model:={tmp / 'model.yaml'}"], env, tmp)]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node("bench_learner", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got = []
    node.create_subscription(Float64MultiArray, "/w/batch/result", lambda m: got.append(m), bulk_qos())
    pub = node.create_publisher(Float64MultiArray, "/rollout/request", bulk_qos(REQUEST_DEPTH))
    rows = []                                   # (in-process ref, in-process total, trip, logging, sim compute)
    try:
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        time.sleep(1.0)                                        # let the generator-sim pair match too
        bag = BagWriter(tmp / "bag")
        for i in range(n + 1):                                 # the first pair warms up, not counted
            ref_s, local_s = in_process()
            got.clear()
            t0 = time.perf_counter()
            pub.publish(wire.to_msg(wire.pack("rollout_request", f"b{i}", {"theta": dmp.theta.reshape(1, -1)},
                                              list(dmp.joint_names), worker="/w")))
            while not got:
                ex.spin_once(timeout_sec=0.01)
            pkt = wire.from_msg(got[0])
            t1 = time.perf_counter()
            job = Job(f"b{i}", 0, i, np.zeros((7, 30)), np.zeros((7, 30)), dmp.theta, None, False)
            out = Outcome("ok", worker="/w", t=pkt.group("t"), q=pkt.group("q"), qd=pkt.group("qd"),
                          qdd=pkt.group("qdd"), effort=pkt.group("effort"), costs=np.zeros(len(pkt.group("t"))))
            records.write_rollouts(bag, [job], [out], "standard", time.time_ns(), 7)
            t2 = time.perf_counter()
            if i:
                rows.append((ref_s, local_s, t1 - t0, t2 - t1, float(pkt.meta["compute_ms"]) / 1e3))
        bag.close()
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        codes = [stop(p) for p in procs]
    return np.array(rows), codes


def learner_wall_time(n_workers, updates, env, tmp):
    sims = [start(["sim", "--ros-args", "-r", f"__ns:=/w{i}"], env, tmp, f"sim{i}_of_{n_workers}")
            for i in range(n_workers)]
    gen = start(["generator", "--ros-args", "-p", f"model:={tmp / 'model.yaml'}"], env, tmp, f"generator_{n_workers}")
    t0 = time.perf_counter()
    learner = start(["learner", "--ros-args", "-p", f"model:={tmp / 'model.yaml'}", "-p", f"n_updates:={updates}",
                     "-p", f"output:={tmp / f'run{n_workers}'}"], env, tmp, f"learner_{n_workers}")
    learner.wait(timeout=3600)
    wall = time.perf_counter() - t0
    codes = [stop(learner)] + [stop(p) for p in [gen] + sims]
    return wall, codes


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=10, help="timed round trips (default 10)")
    ap.add_argument("--updates", type=int, default=10, help="learner updates per worker count (default 10)")
    ap.add_argument("--out", default="output/bench")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bench_pipeline_"))
    env = isolated_env(tmp)
    robot, dmp = make_model(tmp / "model.yaml")
    rows, codes = round_trips(robot, dmp, env, args.rollouts, tmp)
    ref, local, trips, logging, sim_compute = (np.median(rows[:, k]) for k in range(5))
    direct = np.median(rows[:, 2] + rows[:, 3] - rows[:, 4] - rows[:, 0])   # per pair, then the median
    compute = sim_compute + ref
    difference = trips + logging - local
    walls = {n: learner_wall_time(n, args.updates, env, tmp) for n in (1, 2)}
    per_update = {n: w / (args.updates + 1) for n, (w, _) in walls.items()}
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    lines = [f"# ROS pipeline overhead ({datetime.datetime.now().isoformat(timespec='seconds')}, {cpu}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()})", "",
             f"One rollout: WAM, 20 s at 500 Hz ({dmp.n_steps} samples), simulated at 1 kHz; medians of "
             f"{args.rollouts} alternating in-process / over-DDS pairs.", "",
             "| step | ms |", "|---|---:|",
             f"| in-process: safety-gated reference + simulation | {1e3 * local:.1f} |",
             f"| over DDS: learner -> generator -> sim -> learner round trip | {1e3 * trips:.1f} |",
             f"| of which the sim's simulation (reported by the sim) | {1e3 * sim_compute:.1f} |",
             f"| of which the reference (in-process time) | {1e3 * ref:.1f} |",
             f"| logging the rollout to the MCAP bag (written and handed to the OS) | {1e3 * logging:.1f} |",
             f"| **pipeline's own cost: round trip + logging - simulation - reference** | "
             f"**{1e3 * direct:.1f} ({100 * direct / compute:.1f} % of the computation)** |",
             f"| round trip + logging - in-process run | {1e3 * difference:.1f} ({100 * difference / local:.1f} %) |",
             "",
             "The last row also holds the spread of the simulation's speed between this process and the sim's "
             "(compare the in-process time with the sim's own).", "",
             f"Learner node, {args.updates} updates x 10 rollouts (+1 noise-free each), same task:", "",
             "| workers | wall time (s) | per update (s) | 200 updates, scaled (min) |", "|---:|---:|---:|---:|"]
    for n, (w, c) in walls.items():
        lines.append(f"| {n} | {w:.1f} | {per_update[n]:.2f} | {200 * per_update[n] / 60:.1f} |")
    lines += ["", f"Speed-up with two workers: {per_update[1] / per_update[2]:.2f}x "
              f"(2 cores shared by the sims, the generator and the learner).",
              f"Exit codes: round-trip nodes {codes}, learner runs {[c for _, c in walls.values()]}."]
    text = "\n".join(lines)
    print(text)
    (out / "pipeline.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
