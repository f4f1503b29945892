"""A scoring node of a user's own, for the external-task test: its own process, plain rclpy and standard types.

It scores each rollout on ``/task/rollout`` by the squared distance of the executed joint positions from a
target posture, per timestep, and answers on ``/task/cost``.  Options make it misbehave on purpose:
``--silent K`` never answers rollouts with index K, ``--short K`` answers them with too few values,
``--total K`` answers them with one total instead of per-timestep costs.

    python external_scorer.py --target 0,0.5,0,1.5,0,0,0 --silent 1 --short 2 --total 3
"""
import argparse
import sys

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory


def indices(text):
    return {int(k) for k in text.split(",") if k.strip()} if text else set()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--target", required=True)
    parser.add_argument("--silent", default="")
    parser.add_argument("--short", default="")
    parser.add_argument("--total", default="")
    args = parser.parse_args()
    target = np.array([float(v) for v in args.target.split(",")])
    silent, short, total = indices(args.silent), indices(args.short), indices(args.total)

    rclpy.init()
    node = Node("scorer")
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64MultiArray, "/task/cost", qos)

    def score(msg):
        rid = msg.header.frame_id
        k = int(rid.rsplit("-k", 1)[1])
        q = np.array([p.positions for p in msg.points])
        costs = np.sum((q - target) ** 2, axis=1)
        print(f"rollout {rid}: {len(msg.points)} points, total {costs.sum():.6g}", flush=True)
        if k in silent:
            return
        data = costs[:3] if k in short else [float(costs.sum())] if k in total else costs
        out = Float64MultiArray(data=[float(c) for c in data])
        out.layout.dim = [MultiArrayDimension(label=rid, size=len(out.data), stride=len(out.data))]
        pub.publish(out)

    node.create_subscription(JointTrajectory, "/task/rollout", score, qos)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
