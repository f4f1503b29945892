"""Overhead of the ROS pipeline per rollout, and learner wall time with one and two workers.

1. A 20 s, 500 Hz WAM rollout, measured two ways in alternation (so that a slow spell of the machine hits both):
   in this process, the safety-gated reference plus the 1 kHz simulation; and over DDS, with this process
   playing the learner against one batch worker (a ``generator`` process driving a ``sim`` process): it reads
   the worker's announcement on ``rollout/workers``, addresses a request to that worker's id, and times the
   round trip learner -> generator -> sim -> generator -> learner up to the ``ok`` result (the generator's
   ``accepted`` is skipped), followed by logging the rollout to the MCAP bag.  The executed trajectory crosses
   two hops on its way back, and the last one also carries the commanded ``q_cmd, qd_cmd, qdd_cmd``.  The sim
   reports the wall time of its simulation (``compute_ms``, passed through by the generator), so the
   pipeline's own cost per rollout (messages, serialisation, logging) is measured directly as round trip +
   logging - the sim's simulation time - the reference's time.  The processor time of the three processes
   (all threads, ``/proc/<pid>/task/*/schedstat``) is measured over each round trip too, with the sim's own
   processor time of the simulation (``compute_cpu_ms``): on a machine shared with other work it is less
   inflated than wall time.  The difference between the round trip and
   the in-process run is shown too; it also contains the process-to-process spread of the simulation's own
   speed.
2. The learner node with one and with two batch workers (sim + generator each) for ``--updates`` updates of
   10 rollouts (the same 20 s, 500 Hz task); the per-update time is also scaled to 200 updates, labelled as
   such.  ``--updates 0`` skips this part (the quickest run: part 1 only).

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

from nodes import cpu_seconds, isolated_env, start, start_batch_worker, stop  # noqa: E402  (benchmarks/nodes.py)

TIMEOUT = 60.0      # s to wait for the worker, and for each result, before giving up
IDLE_WINDOW = 3.0   # s over which the processes' idle processor time is measured before the round trips


def make_model(path):
    from dmp_learning.robot.model import load_robot
    from dmp_learning.tools.experiments.circle_bench import builtin_dmp
    robot = load_robot("wam7")
    dmp = builtin_dmp(robot, rate=500.0)
    dmp.save(path)
    return robot, dmp


def in_process_runner(robot, dmp):
    """A function timing one in-process rollout: (reference s, reference + simulation s, reference CPU s)."""
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.safety import Limits
    gen = ReferenceGenerator(dmp, Limits.from_robot(robot))
    sim = ComputedTorqueSim(robot)

    def run():
        t0, c0 = time.perf_counter(), time.thread_time()
        ref = gen.reference(dmp.theta)
        t1, c1 = time.perf_counter(), time.thread_time()
        sim.run(ref.t, ref.q, ref.qd, ref.qdd)
        return t1 - t0, time.perf_counter() - t0, c1 - c0
    return run


def _spin_until(ex, predicate, timeout, what):
    """Spin as a node does (``node_main``: ``spin_once`` returns as soon as a message comes) until
    ``predicate()``."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise RuntimeError(f"no {what} within {timeout:g} s")
        ex.spin_once(timeout_sec=0.1)


def round_trips(robot, dmp, env, n, tmp):
    """``n`` alternations of an in-process rollout and a DDS round trip + logging; arrays of seconds."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.nodes.generator import ANNOUNCE_QOS, REQUEST_QOS, RESULT_QOS
    from dmp_learning.runtime import wire
    from dmp_learning.runtime.run import Job, Outcome

    from dmp_learning.runtime.process_env import keep_freed_memory

    keep_freed_memory()                         # as every node does at start (nodes/common.py node_main)
    in_process = in_process_runner(robot, dmp)
    procs = start_batch_worker(1, tmp / "model.yaml", env, tmp)
    # (in-process ref, in-process total, trip, logging, sim compute, processor time of the three processes
    #  during trip + logging, the sim's processor time of the simulation, the reference's processor time)
    rows = []
    pids = [os.getpid()] + [p.pid for p in procs]
    ctx = node = ex = None
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = Node("bench_learner", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        workers, replies = {}, []

        def on_announce(msg):                                  # serialized, as the learner takes them
            pkt = wire.decode(msg)
            if pkt.kind == "worker":
                workers[pkt.id] = pkt

        node.create_subscription(Float64MultiArray, "/rollout/workers", on_announce, ANNOUNCE_QOS, raw=True)
        results = node.create_subscription(Float64MultiArray, "/rollout/result",
                                           lambda m: replies.append(wire.decode(m)), RESULT_QOS, raw=True)
        pub = node.create_publisher(Float64MultiArray, "/rollout/request", REQUEST_QOS)
        ready = lambda: [w for w in workers.values() if w.meta.get("ready") == "1"]
        # as the learner does: a worker whose sim is matched, and both rollout topics matched with it
        _spin_until(ex, lambda: ready() and pub.get_subscription_count() > 0 and results.get_publisher_count() > 0,
                    TIMEOUT, f"ready worker announced (see the logs in {tmp})")
        worker, name = ready()[0].id, ready()[0].meta.get("name", "")
        # the three processes' processor time while nothing happens but their timers and middleware threads
        idle0, w0 = sum(cpu_seconds(pid) for pid in pids), time.perf_counter()
        _spin_until(ex, lambda: time.perf_counter() - w0 > IDLE_WINDOW, IDLE_WINDOW + 5, "end of the idle window")
        idle = (sum(cpu_seconds(pid) for pid in pids) - idle0) / (time.perf_counter() - w0)
        bag = BagWriter(tmp / "bag")
        for i in range(n + 1):                                 # the first pair warms up, not counted
            ref_s, local_s, ref_cpu = in_process()
            rid = f"b{i}"
            replies.clear()
            final = lambda rid=rid: [p for p in replies if p.id == rid and p.meta.get("status") != "accepted"]
            cpu0 = sum(cpu_seconds(pid) for pid in pids)
            t0 = time.perf_counter()
            pub.publish(wire.encode(wire.pack("rollout_request", rid, {"theta": dmp.theta.reshape(1, -1)},
                                              list(dmp.joint_names), worker=worker, last=1)))
            _spin_until(ex, final, TIMEOUT, f"result for {rid}")
            pkt = final()[0]
            t1 = time.perf_counter()
            if pkt.meta["status"] != "ok":
                raise RuntimeError(f"rollout {rid} {pkt.meta['status']}: {pkt.meta.get('detail', '')}")
            job = Job(rid, 0, i, np.zeros((7, 30)), np.zeros((7, 30)), dmp.theta, None, False)
            out = Outcome("ok", worker=name, costs=np.zeros(len(pkt.group("t"))),
                          **{g: pkt.group(g) for g in ("t", "q", "qd", "qdd", "effort", "q_cmd", "qd_cmd", "qdd_cmd")})
            records.write_rollouts(bag, [job], [out], "standard", time.time_ns(), 7)
            t2 = time.perf_counter()
            cpu = sum(cpu_seconds(pid) for pid in pids) - cpu0
            if i:
                rows.append((ref_s, local_s, t1 - t0, t2 - t1, float(pkt.meta["compute_ms"]) / 1e3, cpu,
                             float(pkt.meta["compute_cpu_ms"]) / 1e3, ref_cpu, idle * (t2 - t0)))
        bag.close()
    finally:
        if ex is not None:
            ex.shutdown()
        if node is not None:
            node.destroy_node()
        if ctx is not None:
            rclpy.try_shutdown(context=ctx)
        codes = [stop(p) for p in reversed(procs)]
    return np.array(rows), codes


def learner_wall_time(n_workers, updates, env, tmp):
    model = tmp / "model.yaml"
    procs = []
    try:
        for i in range(1, n_workers + 1):
            procs += start_batch_worker(i, model, env, tmp, namespace=f"/w{i}", suffix=f"_of_{n_workers}")
        t0 = time.perf_counter()
        learner = start(["learner", "--ros-args", "-p", f"model:={model}", "-p", f"n_updates:={updates}",
                         "-p", f"output:={tmp / f'run{n_workers}'}", "-p", "robot:=wam7"], env, tmp,
                        f"learner_{n_workers}")
        procs.append(learner)
        learner.wait(timeout=3600)
        wall = time.perf_counter() - t0
    finally:
        codes = [stop(p) for p in reversed(procs)]      # the learner first, then each generator and its sim
    return wall, codes


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=10, help="timed round trips (default 10)")
    ap.add_argument("--updates", type=int, default=10, help="learner updates per worker count (default 10; 0: "
                    "skip the learner runs, time the round trips only)")
    ap.add_argument("--out", default="output/bench")
    args = ap.parse_args()
    args.load = os.getloadavg()
    if args.rollouts < 1 or args.updates < 0:
        ap.error("--rollouts: expected an integer >= 1; --updates: expected an integer >= 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="bench_pipeline_"))
    env = isolated_env(tmp)
    robot, dmp = make_model(tmp / "model.yaml")
    rows, codes = round_trips(robot, dmp, env, args.rollouts, tmp)
    ref, local, trips, logging, sim_compute, cpu_trip, sim_cpu, ref_cpu, idle_cpu = (np.median(rows[:, k])
                                                                                   for k in range(9))
    direct = np.median(rows[:, 2] + rows[:, 3] - rows[:, 4] - rows[:, 0])   # per pair, then the median
    compute = sim_compute + ref
    difference = trips + logging - local
    cpu_own = np.median(rows[:, 5] - rows[:, 6] - rows[:, 7])
    cpu_messages = np.median(rows[:, 5] - rows[:, 6] - rows[:, 7] - rows[:, 8])
    cpu_compute = sim_cpu + ref_cpu
    share = lambda ms: f"{100 * ms / (trips + logging):.1f} %"
    walls = {n: learner_wall_time(n, args.updates, env, tmp) for n in (1, 2)} if args.updates else {}
    per_update = {n: w / (args.updates + 1) for n, (w, _) in walls.items()}
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    lines = [f"# ROS pipeline overhead ({datetime.datetime.now().isoformat(timespec='seconds')}, {cpu}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()})", "",
             f"One rollout: WAM, 20 s at 500 Hz ({dmp.n_steps} samples), simulated at 1 kHz; medians of "
             f"{args.rollouts} alternating in-process / over-DDS pairs.", "",
             f"Load average before the run: {args.load[0]:.2f} (1 min), {args.load[1]:.2f} (5 min) on "
             f"{os.cpu_count()} cores.", "",
             "| step | ms | share of round trip + logging |", "|---|---:|---:|",
             f"| in-process: safety-gated reference + simulation | {1e3 * local:.1f} | - |",
             f"| over DDS: learner -> generator -> sim -> generator -> learner round trip | {1e3 * trips:.1f} | "
             f"{share(trips)} |",
             f"| of which the sim's simulation (reported by the sim) | {1e3 * sim_compute:.1f} | "
             f"{share(sim_compute)} |",
             f"| of which the reference (in-process time) | {1e3 * ref:.1f} | {share(ref)} |",
             f"| logging the rollout to the MCAP bag (written and handed to the OS) | {1e3 * logging:.1f} | "
             f"{share(logging)} |",
             f"| **pipeline's own cost: round trip + logging - simulation - reference** | "
             f"**{1e3 * direct:.1f} ({100 * direct / compute:.1f} % of the computation)** | {share(direct)} |",
             f"| round trip + logging - in-process run | {1e3 * difference:.1f} "
             f"({100 * difference / local:.1f} %) | - |",
             "",
             "Processor time of the three processes (this one, the generator, the sim; all their threads) during "
             "the round trip and the logging, which a loaded machine does not inflate as it does wall time:", "",
             "| processor time per rollout | ms |", "|---|---:|",
             f"| all three processes, round trip + logging | {1e3 * cpu_trip:.1f} |",
             f"| of which the sim's simulation | {1e3 * sim_cpu:.1f} |",
             f"| of which the reference (in-process) | {1e3 * ref_cpu:.1f} |",
             f"| **pipeline's own processor time** | **{1e3 * cpu_own:.1f} ({100 * cpu_own / cpu_compute:.1f} % of "
             f"the computation's)** |",
             f"| of which the processes' idle activity over the trip's duration (timers, middleware; measured "
             f"before the trips) | {1e3 * idle_cpu:.1f} |",
             f"| of which handling the rollout's messages and logging | {1e3 * cpu_messages:.1f} "
             f"({100 * cpu_messages / cpu_compute:.1f} %) |",
             "",
             "The round trip runs this process (playing the learner) -> the generator's process (the request: "
             "DMP weights; it computes the reference) -> the sim's process (the reference) -> the generator "
             "(the executed trajectory) -> this process (executed and commanded trajectories, after the "
             "generator's `accepted`). The big trajectory crosses two hops, the last one with the commanded "
             "q, qd, qdd as well.", "",
             "The last row also holds the spread of the simulation's speed between this process and the sim's "
             "(compare the in-process time with the sim's own).", ""]
    if walls:
        lines += [f"Learner node, {args.updates} updates x 10 rollouts (+1 noise-free each), same task; each worker "
                  f"is a sim and the generator driving it:", "",
                  "| workers | wall time (s) | per update (s) | 200 updates, scaled (min) |", "|---:|---:|---:|---:|"]
        for n, (w, _c) in walls.items():
            lines.append(f"| {n} | {w:.1f} | {per_update[n]:.2f} | {200 * per_update[n] / 60:.1f} |")
        lines += ["", f"Speed-up with two workers: {per_update[1] / per_update[2]:.2f}x "
                  f"(2 cores shared by the sims, the generators and the learner).", ""]
    else:
        lines += ["Learner wall time not measured (--updates 0).", ""]
    lines += [f"Exit codes: round-trip nodes (generator, sim) {codes}"
              + (f", learner runs (learner, then generator and sim per worker) {[c for _, c in walls.values()]}."
                 if walls else ".")]
    text = "\n".join(lines)
    print(text)
    (out / "pipeline.md").write_text(text + "\n")


if __name__ == "__main__":
    main()
