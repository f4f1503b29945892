"""Load and soak: the recorder taking joint states at 1 kHz for a long time, optionally with the learner running.

A publisher in this process sends sensor_msgs/JointState at ``--rate`` Hz with a sequence number in
``header.frame_id``; the recorder node (separate process) records them.  At the end the bag is read back and
the sequence checked for gaps; the recorder's resident memory is sampled every second from /proc.  With
``--learner`` a learner and two batch workers (each a sim and the generator driving it) run a circle-learning
job at the same time.

The publisher is reliable and keeps ``--history`` messages (1 s at 1 kHz by default, as a driver would): a
recorder starved of CPU for longer than that loses the oldest.  ``--history 0`` keeps every message of the
run, so that nothing can be lost before the recorder reads it, however loaded the machine.  After the last
message the publisher sends an end marker on the same publisher, a joint state the recorder rejects (NaN):
once the recorder has logged that rejection it has handled every message before it, and only then is it
stopped.

Usage: python benchmarks/bench_soak.py [--duration 60] [--rate 1000] [--history 1000] [--learner]
       [--out output/bench]
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent

from nodes import isolated_env, start, start_batch_worker, stop  # noqa: E402  (benchmarks/nodes.py)



def rss_mb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return float("nan")
    return float("nan")




def publish(args, env, logs, bag, tmp, procs):
    """Start the recorder (and the learner's processes) into ``procs``, publish for ``--duration`` s; returns
    ``(messages sent, [(s, recorder RSS MB)])``."""
    procs["recorder"] = start(["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "topic:=/soak/joint_states",
                               "-p", "start_mode:=immediate"], env, logs)
    if args.learner:
        from dmp_learning.robot.model import load_robot
        from dmp_learning.tools.experiments.circle_bench import builtin_dmp
        builtin_dmp(load_robot("wam7")).save(tmp / "model.yaml")
        for i in (1, 2):
            for p in start_batch_worker(i, tmp / "model.yaml", env, logs):
                procs[p.name] = p
        procs["learner"] = start(["learner", "--ros-args", "-p", f"model:={tmp / 'model.yaml'}", "-p",
                                  "n_updates:=100000", "-p", f"output:={tmp / 'run'}", "-p", "robot:=wam7"],
                                 env, logs)

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    rclpy.init(domain_id=int(env["ROS_DOMAIN_ID"]))
    node = Node("soak_publisher")
    depth = args.history or int(np.ceil(args.duration * args.rate)) + 10
    pub = node.create_publisher(JointState, "/soak/joint_states",
                                QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    names = [f"wam_j{i}" for i in range(1, 8)]
    msg = JointState()
    msg.name = names
    period = 1.0 / args.rate
    sent, memory = 0, []
    t0 = time.monotonic()
    next_sample = t0
    while True:
        now = time.monotonic()
        if now - t0 >= args.duration:
            break
        due = int((now - t0) / period) + 1
        while sent < due:
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = str(sent)
            msg.position = [0.001 * (sent % 1000)] * 7
            pub.publish(msg)
            sent += 1
        if now >= next_sample:
            memory.append((now - t0, rss_mb(procs["recorder"].pid)))
            next_sample += 1.0
        time.sleep(max(0.0, period * 0.5))
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = "end"
    msg.position = [float("nan")] * 7
    pub.publish(msg)
    handled = wait_for_log(logs / "recorder.log", END_MARKER_SEEN, args.drain_timeout)
    node.destroy_node()
    rclpy.shutdown()
    if not handled:
        print(f"warning: the recorder did not reach the end marker within {args.drain_timeout:g} s",
              file=sys.stderr)
    return sent, memory


#: what the recorder logs when it rejects the end marker (the first NaN it meets)
END_MARKER_SEEN = "NaN or infinite values"


def wait_for_log(path, text, timeout):
    """Whether ``text`` appears in the file ``path`` within ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return False


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of publishing (default 60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="joint-state rate in Hz (default 1000)")
    ap.add_argument("--history", type=int, default=1000,
                    help="messages the publisher keeps for a slow reader (default 1000); 0: the whole run")
    ap.add_argument("--drain-timeout", type=float, default=60.0,
                    help="s to wait for the recorder to handle the last message (default 60)")
    ap.add_argument("--learner", action="store_true", help="also run a learner and 2 workers (sim + generator each)")
    ap.add_argument("--out", default="output/bench")
    args = ap.parse_args(argv)
    if args.history < 0:
        ap.error(f"--history: expected a whole number of messages >= 0, got {args.history}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="soak_"))
    env = isolated_env(tmp)
    logs = tmp
    bag = tmp / "soak_bag"
    procs = {}
    try:
        sent, memory = publish(args, env, logs, bag, tmp, procs)
    finally:                                          # every process this benchmark started, also on an error
        codes = {name: stop(p) for name, p in reversed(list(procs.items()))}

    from dmp_learning.bags.reader import Bag
    b = Bag(bag)
    seqs = np.array([int(m.header.frame_id) for *_, m in b.messages(["/soak/joint_states"])])
    missing = int(sent - len(np.unique(seqs)))
    mem = np.array(memory)
    first = mem[: max(len(mem) // 10, 1), 1].mean()
    last = mem[-max(len(mem) // 10, 1):, 1].mean()
    slope = np.polyfit(mem[:, 0], mem[:, 1], 1)[0] * 60 if len(mem) > 2 else float("nan")
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")), "?")
    lines = [f"# Soak ({datetime.datetime.now().isoformat(timespec='seconds')}, {cpu}, {os.cpu_count()} cores)", "",
             f"Recorder at {args.rate:g} Hz for {args.duration:g} s, publisher history "
             f"{args.history or 'the whole run'}" + (" with a learner and 2 workers (sim + generator each) running"
                                                                      if args.learner else "") + ".", "",
             "| quantity | value |", "|---|---:|",
             f"| joint states published | {sent} |",
             f"| recorded | {len(seqs)} |",
             f"| lost | {missing} |",
             f"| duplicates | {len(seqs) - len(np.unique(seqs))} |",
             f"| achieved publish rate (Hz) | {sent / args.duration:.1f} |",
             f"| recorder RSS first / last 10 % (MB) | {first:.1f} / {last:.1f} |",
             f"| recorder RSS trend (MB per minute) | {slope:+.2f} |",
             f"| bag size (MB) | {sum(f.stat().st_size for f in bag.iterdir()) / 1e6:.1f} |",
             f"| exit codes | {codes} |"]
    if args.learner:
        from dmp_learning.bags.runs import load_run
        try:
            run = load_run(tmp / "run")
            lines.append(f"| learner updates done meanwhile | {run.n_updates} |")
        except ValueError:
            lines.append("| learner updates done meanwhile | 0 |")
    text = "\n".join(lines)
    print(text)
    name = "soak_learner.md" if args.learner else "soak.md"
    (out / name).write_text(text + "\n")
    return 0 if missing == 0 and all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
