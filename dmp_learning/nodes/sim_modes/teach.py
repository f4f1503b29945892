"""The ``sim`` node's teach mode: a built-in demonstration (:class:`dmp_learning.runtime.demonstration.
Demonstration`) played on ``joint_states`` in real time once someone listens, then the node exits."""
from __future__ import annotations

import numpy as np

from ...runtime.demonstration import Demonstration
from ..common import ParameterError


class TeachMode:
    """Plays the demonstration ``p.teach`` of ``node`` (the :class:`~dmp_learning.nodes.sim.Sim`)."""

    def __init__(self, node, p):
        self.node, self.tail = node, p.teach_tail
        try:
            self.demo = Demonstration.taught(node.robot, p.teach, p.teach_duration, node.publish_rate, p.teach_seed)
        except ValueError as exc:
            raise ParameterError(f"teach/teach_duration/robot: {exc}") from exc
        self.offered = f"; {self.demo.note}"
        self._t0 = None
        node.create_timer(1.0 / node.publish_rate, self.on_teach_tick)

    def on_teach_tick(self):
        node, demo = self.node, self.demo
        if self._t0 is None:
            if node.state_pub.get_subscription_count() == 0:    # hold the first pose until someone listens
                node.publish_state(demo.q[0], np.zeros_like(demo.q[0]), demo.effort[0])
                return
            self._t0 = node.now()
        state = demo.at(node.now() - self._t0, self.tail)
        if state is None:
            node.get_logger().info("demonstration played")
            node.done = True
            return
        node.publish_state(*state)
