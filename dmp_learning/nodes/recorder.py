"""``recorder``: record a demonstration from a sensor_msgs/JointState topic into a rosbag2 MCAP bag.

Parameters (all declared up front; see ``config/recorder.yaml``):
    topic, output, robot, joints, start_mode (service | motion | immediate), motion_threshold, still_time,
    duration, rate, no_data_timeout, qos_depth.

The subscription is raw: accepted messages are written to the bag as the CDR bytes that arrived, after
:class:`dmp_learning.recording.RecordingGate` has checked them.  ``~/start`` and ``~/stop``
(std_srvs/Trigger) control a ``service`` recording.  The node exits after the recording stops; the bag is
closed cleanly then, and on SIGINT or SIGTERM.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..bags import types
from ..bags.writer import BagWriter
from ..recording import MODES, RecordingGate
from .common import ParameterError, declare, node_main, non_negative, one_of, positive

INFO_TOPIC = "/recording_info"


class Recorder(Node):
    def __init__(self):
        super().__init__("recorder")
        self.topic = declare(self, "topic", "joint_states", "JointState topic to record")
        output = declare(self, "output", "", "bag folder to create (default: demo_<date-time>)")
        self.robot = declare(self, "robot", "wam7", "robot the demonstration belongs to (metadata)")
        joints = declare(self, "joints", [""], "joints of interest; empty: those of the first message")
        mode = declare(self, "start_mode", "service", "service | motion | immediate", one_of(*MODES))
        threshold = declare(self, "motion_threshold", 0.05, "rad/s that count as motion", positive)
        still = declare(self, "still_time", 1.0, "s of stillness that end a motion recording", positive)
        duration = declare(self, "duration", 0.0, "s after the start to stop; 0: no limit", non_negative)
        self.rate = declare(self, "rate", 0.0, "nominal sample rate of the source (metadata)", non_negative)
        self.no_data_timeout = declare(self, "no_data_timeout", 0.0,
                                       "s to wait for a first message before giving up; 0: wait forever",
                                       non_negative)
        depth = declare(self, "qos_depth", 10000, "subscription queue depth (10 s at 1 kHz)",
                        lambda v: int(positive(v)))
        joints = [j for j in joints if j] or None
        self.output = output or time.strftime("demo_%Y%m%d_%H%M%S")
        try:
            self.bag = BagWriter(self.output)
        except ValueError as exc:
            raise ParameterError(f"output: {exc}") from exc
        self.gate = RecordingGate(mode=mode, joints=joints, motion_threshold=threshold, still_time=still,
                                  duration=duration)
        self.done, self.exit_code = False, 0
        self.received = 0
        self.info_written = False
        self._started = time.monotonic()
        self._last_log = {}
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self.sub = self.create_subscription(JointState, self.topic, self.on_raw, qos, raw=True)
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.create_timer(1.0, self.on_tick)
        self.get_logger().info(f"recording {self.sub.topic_name} into {self.output} (start_mode={mode})")

    # ----------------------------------------------------------------------------------------------------------
    def on_raw(self, data):
        self.received += 1
        try:
            msg = deserialize_message(data, JointState)
        except Exception as exc:                 # rclpy raises a bare RuntimeError-like type on bad CDR
            self._warn("undecodable", f"dropped an undecodable message: {exc}")
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp == 0:
            stamp = self.get_clock().now().nanoseconds
        decision = self.gate.offer(stamp, msg.name, msg.position, msg.velocity)
        if decision.reason:
            self._warn(decision.reason.split(":")[0], f"rejected a joint state: {decision.reason}")
        if decision.event == "started":
            self.get_logger().info("motion detected: recording started")
        if decision.record:
            if not self.info_written:
                self._write_info(stamp)
            self.bag.write_raw(self.sub.topic_name, types.JOINT_STATE, bytes(data), stamp)
        if decision.event == "stopped":
            self.finish("recording stopped")

    def _write_info(self, stamp):
        info = types.make(types.RECORDING_INFO, stamp=stamp, robot=self.robot, topic=self.sub.topic_name,
                          joint_names=list(self.gate.joints), rate=float(self.rate),
                          note=f"start_mode={self.gate.mode}")
        self.bag.write(INFO_TOPIC, types.RECORDING_INFO, info, stamp)
        self.info_written = True

    def on_start(self, request, response):
        response.success = self.gate.start()
        response.message = "recording" if response.success else f"cannot start: recorder is {self.gate.state}"
        return response

    def on_stop(self, request, response):
        response.success = self.gate.state == "recording"
        response.message = f"stopped after {self.gate.accepted} samples" if response.success else \
            f"nothing to stop: recorder is {self.gate.state}"
        if response.success:
            self.finish("stop requested")
        return response

    def on_tick(self):
        if self.received == 0:
            waited = time.monotonic() - self._started
            self._warn("silent", f"no message on {self.sub.topic_name} after {waited:.0f} s")
            if self.no_data_timeout and waited >= self.no_data_timeout:
                self.get_logger().error(f"no message on {self.sub.topic_name} within {self.no_data_timeout} s; "
                                        f"giving up (the bag {self.output} is empty)")
                self.exit_code = 1
                self.finish("timeout")

    def _warn(self, key, text, every=5.0):
        now = time.monotonic()
        if now - self._last_log.get(key, -1e9) >= every:
            self._last_log[key] = now
            self.get_logger().warning(text)

    def finish(self, why):
        self.gate.stop()
        self.done = True
        self.get_logger().info(f"{why}: {self.gate.accepted} samples recorded, rejected: {self.gate.rejected or 0}")

    def close(self):
        self.bag.close()
        self.get_logger().info(f"bag closed: {self.output} ({self.bag.counts.get(self.sub.topic_name, 0)} joint "
                               f"states)")


def main(args=None):
    return node_main(Recorder, args)
