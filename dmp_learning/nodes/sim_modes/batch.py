"""The ``sim`` node's batch mode: ``batch/request`` in, ``batch/result`` out, each request simulated faster than
real time by :func:`dmp_learning.runtime.batch.answer`; results wait in an outbox until their reader is matched."""
from __future__ import annotations

from collections import deque

from std_msgs.msg import Float64MultiArray

from ...runtime import batch
from ..topics import BATCH_REQUEST, BATCH_RESULT, SIM_QOS


class BatchMode:
    """The batch interfaces of ``node`` (the :class:`~dmp_learning.nodes.sim.Sim`)."""

    offered = ""

    def __init__(self, node):
        self.node = node
        # reliable, volatile (a restarted sim gets no old request) and keep-all: a batch answers all its ids at
        # once, each result several MB, and none may be overwritten before its reader has it
        self.result_pub = node.create_publisher(Float64MultiArray, BATCH_RESULT, SIM_QOS)
        node.create_subscription(Float64MultiArray, BATCH_REQUEST, self.on_batch, SIM_QOS, raw=True)
        self.outbox = deque()                           # results waiting for their reader to be matched
        # runs only while results wait: an idle executor wake-up costs about a millisecond of processor
        self.flush_timer = node.create_timer(0.05, self.flush, autostart=False)
        node.create_timer(1.0, node.publish_state)

    def on_batch(self, msg):
        """A trajectory request: one reference, or K of them stacked row-wise with their request ids in ``ids``
        (:func:`dmp_learning.runtime.wire.split_batch`), simulated as one batch; one result per request id."""
        node = self.node
        out = batch.answer(node.sim, node.joints, msg)
        if out.error is not None:
            node.get_logger().error(f"rejected batch request {','.join(out.ids)}: {out.error}")
        else:
            node.q, node.qd = out.q, out.qd
        self.outbox.extend(out.results)
        self.flush()

    def flush(self):
        """Publish the results held back while no reader was matched (a volatile reliable message published
        before DDS matched its reader is lost)."""
        while self.outbox and self.result_pub.get_subscription_count() > 0:
            self.result_pub.publish(self.outbox.popleft())
        if self.outbox:
            if self.flush_timer.is_canceled():
                self.flush_timer.reset()
        else:
            self.flush_timer.cancel()
