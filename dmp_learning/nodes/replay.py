"""``replay``: play a bag's joint states (or one rollout's executed trajectory) back onto a topic.

Parameters: ``bag`` (required), ``topic`` (the JointState topic to read; default: /joint_states or the only
one), ``rollout_update`` / ``rollout_index`` (>= 0: play that rollout of a learning run instead),
``output_topic`` (default ``joint_states``), ``speed`` (1.0: the recorded rate), ``restamp`` (true: stamp
with the current time; false: the recorded stamps; a rollout, which has only relative times, is always
re-stamped), ``wait_for_subscriber`` (s to wait for a listener before
starting, 0: do not wait).  The node exits when everything has been played.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ..bags.reader import Bag, joint_states
from .common import ParameterError, declare, node_main, non_negative, positive


def load_samples(bag_path, topic, update, index):
    """(stamps_ns, names, q, qd, effort) to play: a JointState topic, or one rollout of a learning run."""
    if update >= 0:
        from ..analysis import load_run, rollouts_of, trajectory
        run = load_run(bag_path)
        match = [r for r in rollouts_of(run, update) if int(r.index) == index]
        if not match:
            raise ValueError(f"rollout {index} of update {update} is not in {bag_path}")
        r = match[0]
        t, q = trajectory(r)
        n, d = q.shape
        shape = lambda a: np.asarray(a).reshape(n, d) if len(a) == n * d else None
        names = run.config.get("joint_names") or [f"joint{j + 1}" for j in range(d)]
        return (t * 1e9).astype(np.int64), names, q, shape(r.qd), shape(r.effort)
    stamps, names, q, qd, eff = joint_states(Bag(bag_path), topic or None, absolute=True)
    return stamps, names, q, qd, eff


class Replay(Node):
    def __init__(self):
        super().__init__("replay")
        bag = declare(self, "bag", "", "bag folder or .mcap file to play")
        topic = declare(self, "topic", "", "JointState topic to read ('' = /joint_states or the only one)")
        update = declare(self, "rollout_update", -1, "play a rollout of this update instead (>= 0)")
        index = declare(self, "rollout_index", -1, "index of that rollout (the noise-free one is the last)")
        out = declare(self, "output_topic", "joint_states", "topic to publish on")
        self.speed = declare(self, "speed", 1.0, "playback speed factor", positive)
        self.restamp = declare(self, "restamp", True, "stamp with the current time (else the recorded stamps)")
        self.wait = declare(self, "wait_for_subscriber", 10.0, "s to wait for a subscriber; 0: do not wait",
                            non_negative)
        if not bag:
            raise ParameterError("bag: a bag to play is required")
        if (update >= 0) != (index >= 0):
            raise ParameterError("rollout_update and rollout_index must be given together")
        try:
            self.stamps, self.names, self.q, self.qd, self.eff = load_samples(bag, topic, int(update), int(index))
        except ValueError as exc:
            raise ParameterError(f"bag: {exc}") from exc
        if update >= 0 and not self.restamp:
            self.get_logger().warning("a rollout has only relative times: it is always re-stamped")
            self.restamp = True
        self.pub = self.create_publisher(JointState, out, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.i, self.t0, self.created = 0, None, time.monotonic()
        self.done, self.exit_code = False, 0
        self.create_timer(0.001, self.tick)
        self.get_logger().info(f"replaying {len(self.stamps)} samples of {bag} on {self.pub.topic_name} at x{self.speed:g}")

    def tick(self):
        now = time.monotonic()
        if self.t0 is None:
            if self.wait and self.pub.get_subscription_count() == 0 and now - self.created < self.wait:
                return
            self.t0 = now
        elapsed_ns = (now - self.t0) * self.speed * 1e9
        while self.i < len(self.stamps) and self.stamps[self.i] - self.stamps[0] <= elapsed_ns:
            self.publish(self.i)
            self.i += 1
        if self.i >= len(self.stamps):
            self.get_logger().info(f"played {self.i} samples")
            self.done = True

    def publish(self, i):
        msg = JointState()
        if self.restamp:
            msg.header.stamp = self.get_clock().now().to_msg()
        else:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(self.stamps[i]), 1_000_000_000)
        msg.name = list(self.names)
        msg.position = self.q[i].tolist()
        if self.qd is not None:
            msg.velocity = self.qd[i].tolist()
        if self.eff is not None:
            msg.effort = self.eff[i].tolist()
        self.pub.publish(msg)

    def close(self):
        pass


def main(args=None):
    return node_main(Replay, args)
