"""``replay``: play a bag's joint states (or one rollout's executed trajectory) back onto a topic.

Parameters: :attr:`Replay.PARAMETERS` (``ros2 run dmp_learning replay --help``; defaults in
``config/replay.yaml``).  ``bag`` is required; ``rollout_update`` / ``rollout_index`` (>= 0) play that
rollout of a learning run instead (a rollout has only relative times and is always re-stamped).  ``speed``
can be changed while it plays; the others are read-only.  Playback and stamps follow the node's clock, so
``use_sim_time:=true`` works.  The node exits when everything has been played.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..bags.reader import Bag, joint_states
from .common import Param, ParameterError, declare_all, node_main, non_negative, positive
from .topics import JOINT_STATES, REPLAY_QOS


def load_samples(bag_path, topic, update, index):
    """(stamps_ns, names, q, qd, effort) to play: a JointState topic, or one rollout of a learning run."""
    if update >= 0:
        from ..bags.runs import executed, load_run, rollouts_of
        run = load_run(bag_path)
        match = [r for r in rollouts_of(run, update) if int(r.index) == index]
        if not match:
            raise ValueError(f"rollout {index} of update {update} is not in {bag_path}")
        ex = executed(match[0])             # velocities recomputed when the record kept positions only
        names = run.config.get("joint_names") or [f"joint{j + 1}" for j in range(ex.q.shape[1])]
        return (ex.t * 1e9).astype(np.int64), names, ex.q, ex.qd, ex.effort
    stamps, names, q, qd, eff = joint_states(Bag(bag_path), topic or None, absolute=True)
    return stamps, names, q, qd, eff


class Replay(Node):
    NODE_NAME = "replay"
    PARAMETERS = (
        Param("bag", "", "bag folder, .mcap or .db3 file to play (required)"),
        Param("topic", "", "JointState topic to read ('': /joint_states or the only one)"),
        Param("rollout_update", -1, "play a rollout of this update instead (>= 0)"),
        Param("rollout_index", -1, "index of that rollout (the noise-free one is the last)"),
        Param("output_topic", JOINT_STATES, "topic to publish on"),
        Param("speed", 1.0, "playback speed factor (1.0: as recorded)", check=positive, apply="set_speed"),
        Param("restamp", True, "stamp with the node's clock (false: the recorded stamps)"),
        Param("wait_for_subscriber", 10.0, "s to wait for a subscriber before starting; 0: do not wait",
              check=non_negative),
    )
    INTERFACES = ("<output_topic> (default joint_states): sensor_msgs/JointState, published reliable",)

    def __init__(self):
        super().__init__(self.NODE_NAME)
        p = declare_all(self)
        self.speed, self.restamp, self.wait = p.speed, p.restamp, p.wait_for_subscriber
        if not p.bag:
            raise ParameterError("bag: a bag to play is required")
        update, index = p.rollout_update, p.rollout_index
        if (update >= 0) != (index >= 0):
            raise ParameterError("rollout_update and rollout_index must be given together")
        try:
            self.stamps, self.names, self.q, self.qd, self.eff = load_samples(p.bag, p.topic, int(update),
                                                                              int(index))
        except ValueError as exc:
            raise ParameterError(f"bag: {exc}") from exc
        if update >= 0 and not self.restamp:
            self.get_logger().warning("a rollout has only relative times: it is always re-stamped")
            self.restamp = True
        self.pub = self.create_publisher(JointState, p.output_topic, REPLAY_QOS)
        # playback follows the node's clock (simulation time under use_sim_time): bag time advances by
        # speed x the clock's advance, so a speed change holds from the next tick on
        self.i, self.played_ns, self.last_ns = 0, None, None
        self.created_ns = self._now_ns()
        self.done, self.exit_code = False, 0
        self.create_timer(0.001, self.tick)
        self.get_logger().info(f"replaying {len(self.stamps)} samples of {p.bag} on {self.pub.topic_name} "
                               f"at x{self.speed:g}")

    def set_speed(self, value):
        self.speed = value

    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def tick(self):
        now = self._now_ns()
        if self.played_ns is None:
            if self.wait and self.pub.get_subscription_count() == 0 and now - self.created_ns < self.wait * 1e9:
                return
            self.played_ns, self.last_ns = 0.0, now
        self.played_ns += (now - self.last_ns) * self.speed
        self.last_ns = now
        while self.i < len(self.stamps) and self.stamps[self.i] - self.stamps[0] <= self.played_ns:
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
