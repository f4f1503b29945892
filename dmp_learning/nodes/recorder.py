"""``recorder``: record a demonstration from a sensor_msgs/JointState topic into a rosbag2 MCAP bag.

Parameters: :attr:`Recorder.PARAMETERS` (``ros2 run dmp_learning recorder --help`` lists them; defaults in
``config/recorder.yaml``); ``motion_threshold``, ``still_time``, ``duration`` and ``no_data_timeout`` can be
changed while it runs (``ros2 param set /recorder still_time 0.5``), the others are read-only.

The subscription (:class:`~dmp_learning.nodes.common.JointStateSource`) follows the publishers' reliability,
so it hears reliable and best-effort (sensor-data) publishers alike and loses nothing from reliable ones;
the log names every publisher and its reliability.  It is raw: accepted messages are written to the bag
as the CDR bytes that arrived, after :class:`dmp_learning.runtime.recording.RecordingGate` has checked them.
``~/start`` and ``~/stop`` (std_srvs/Trigger) control a ``service`` recording.  Without ``robot``, the recording
names the robot of ``robot_description`` (the ``<robot name>`` of the URDF robot_state_publisher publishes), if
one has arrived by the first recorded sample.  The node exits after the
recording stops; the bag is closed cleanly then, and on SIGINT or SIGTERM.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..bags import types
from ..bags.writer import BagWriter
from ..runtime.recording import MODES, RecordingGate
from .common import (JointStateSource, Param, ParameterError, declare_all, node_main, non_negative, now_s, one_of,
                     positive, positive_int)
from .topics import DESCRIPTION_TOPIC, INFO_TOPIC, JOINT_STATE_DEPTH, JOINT_STATES, description_qos


class Recorder(Node):
    NODE_NAME = "recorder"
    PARAMETERS = (
        Param("topic", JOINT_STATES, "JointState topic to record"),
        Param("output", "", "bag folder to create (default: demo_<date-time>); an existing path is refused"),
        Param("robot", "", "robot the demonstration belongs to (metadata); '': the name in robot_description"),
        Param("joints", [""], "joints of interest; ['']: those of the first message"),
        Param("start_mode", "service", "when recording starts (service: on ~/start)",
              check=one_of(*MODES)),
        Param("motion_threshold", 0.05, "rad/s that count as motion", check=positive,
              apply="set_motion_threshold"),
        Param("still_time", 1.0, "s of stillness that end a motion recording", check=positive,
              apply="set_still_time"),
        Param("duration", 0.0, "s after the start to stop; 0: no limit", check=non_negative,
              apply="set_duration"),
        Param("rate", 0.0, "nominal sample rate of the source (metadata)", check=non_negative),
        Param("no_data_timeout", 0.0, "s to wait for a first message before giving up; 0: wait forever",
              check=non_negative, apply="set_no_data_timeout"),
        Param("qos_depth", JOINT_STATE_DEPTH, "subscription queue depth (10 s at 1 kHz)", check=positive_int),
    )
    INTERFACES = (
        "<topic> (default joint_states): sensor_msgs/JointState, reliable or best-effort as its publishers",
        f"{INFO_TOPIC}: written into the bag only (recording metadata)",
        "~/start, ~/stop: std_srvs/Trigger (start_mode service)",
    )

    def __init__(self):
        super().__init__(self.NODE_NAME)
        p = declare_all(self)
        self.topic, self.robot, self.rate = p.topic, p.robot, p.rate
        self.no_data_timeout = p.no_data_timeout
        joints = [j for j in p.joints if j] or None
        self.output = p.output or time.strftime("demo_%Y%m%d_%H%M%S")      # a wall-clock date names the folder
        try:
            self.bag = BagWriter(self.output)
        except ValueError as exc:
            raise ParameterError(f"output: {exc}") from exc
        self.gate = RecordingGate(mode=p.start_mode, joints=joints, motion_threshold=p.motion_threshold,
                                  still_time=p.still_time, duration=p.duration)
        self.done, self.exit_code = False, 0
        self.received = 0
        self.info_written = False
        self._started = now_s(self)
        self._last_log = {}
        if not self.robot:                          # named by the robot's own description when it arrives
            from std_msgs.msg import String
            self.create_subscription(String, DESCRIPTION_TOPIC, self.on_description, description_qos())
        self.source = JointStateSource(self, self.topic, self.on_raw, depth=p.qos_depth, raw=True)
        self.topic_name = self.source.topic_name
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.create_timer(1.0, self.on_tick)
        self.get_logger().info(f"recording {self.topic_name} into {self.output} (start_mode={p.start_mode}); "
                               f"subscribing when a publisher appears, with its reliability")
        self.source.poll()

    # run-time parameter hooks (called with values already checked) --------------------------------------------
    # (the gate reads these on every sample, so a change holds from the next message on)
    def set_motion_threshold(self, value):
        self.gate.motion_threshold = value

    def set_still_time(self, value):
        self.gate.still_time = value

    def set_duration(self, value):
        self.gate.duration = value

    def set_no_data_timeout(self, value):
        self.no_data_timeout = value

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
            self.bag.write_raw(self.topic_name, types.JOINT_STATE, bytes(data), stamp)
        if decision.event == "stopped":
            self.finish("recording stopped")

    def on_description(self, msg):
        from ..robot.model import urdf_robot_name
        if not self.robot and msg.data.lstrip().startswith("<"):
            self.robot = urdf_robot_name(msg.data)
            self.get_logger().info(f"robot {self.robot} (from {self.resolve_topic_name(DESCRIPTION_TOPIC)})")

    def _write_info(self, stamp):
        if not self.robot:
            self.get_logger().warning(f"no robot given and none on {self.resolve_topic_name(DESCRIPTION_TOPIC)}: "
                                      f"the recording names no robot (set robot:=...)")
        info = types.make(types.RECORDING_INFO, stamp=stamp, robot=self.robot, topic=self.topic_name,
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
            waited = now_s(self) - self._started
            self._warn("silent", f"no message on {self.topic_name} after {waited:.0f} s")
            if self.no_data_timeout and waited >= self.no_data_timeout:
                self.get_logger().error(f"no message on {self.topic_name} within {self.no_data_timeout} s; "
                                        f"giving up (the bag {self.output} is empty)")
                self.exit_code = 1
                self.finish("timeout")

    def _warn(self, key, text, every=5.0):
        now = time.monotonic()                 # log throttling: wall time on purpose, also when sim time stands
        if now - self._last_log.get(key, -1e9) >= every:
            self._last_log[key] = now
            self.get_logger().warning(text)

    def finish(self, why):
        self.gate.stop()
        self.done = True
        self.get_logger().info(f"{why}: {self.gate.accepted} samples recorded, rejected: {self.gate.rejected or 0}")

    def close(self):
        self.bag.close()
        self.get_logger().info(f"bag closed: {self.output} ({self.bag.counts.get(self.topic_name, 0)} joint "
                               f"states)")


def main(args=None):
    return node_main(Recorder, args)
