"""``sim``: a simulated robot (Pinocchio dynamics, computed-torque control) behind standard ROS topics.

Modes (parameter ``mode``):

``batch``     Subscribes to ``batch/request`` (std_msgs/Float64MultiArray, a whole reference trajectory in the
              layout of :mod:`dmp_learning.wire`), simulates it in simulated time as fast as the machine
              allows and publishes the executed trajectory on ``batch/result`` with the request's id.
``realtime``  Subscribes to ``joint_reference`` (trajectory_msgs/JointTrajectory; the last point of the
              latest message is held) and advances the simulation against the wall clock, publishing
              ``joint_states`` at ``publish_rate`` -- what a real robot driver does.
``teach``     Plays the built-in kinesthetic demonstration (``teach: circle | coaching``) on ``joint_states``
              in real time, then holds the last pose for ``teach_tail`` s and exits.

All names are relative, so ``--ros-args -r __ns:=/worker1`` runs a namespaced worker.  Gains, rates and the
model mismatch are parameters (``config/sim.yaml``).
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from .. import wire
from ..robot.model import load_robot
from ..robot.simulator import ComputedTorqueSim
from .common import ParameterError, bulk_qos, declare, node_main, non_negative, one_of, positive

DEFAULT_POSE = {"wam7": [0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0]}


class Sim(Node):
    def __init__(self):
        super().__init__("sim")
        robot_name = declare(self, "robot", "wam7", "wam7, an example-robot-data name, or a URDF path")
        self.mode = declare(self, "mode", "batch", "batch | realtime | teach", one_of("batch", "realtime", "teach"))
        rate = declare(self, "rate", 1000.0, "control rate (Hz)", positive)
        kp = declare(self, "kp", 900.0, "proportional gain of the error dynamics (1/s^2)", positive)
        kd = declare(self, "kd", 60.0, "derivative gain of the error dynamics (1/s)", positive)
        payload = declare(self, "payload", 0.0, "model mismatch: payload mass at the end effector (kg)",
                          non_negative)
        friction = declare(self, "viscous_friction", 0.0, "model mismatch: viscous friction (N m s/rad)",
                           non_negative)
        noise = declare(self, "noise_std", 0.0, "measurement noise on q (rad)", non_negative)
        seed = declare(self, "seed", 0, "seed of the measurement noise")
        self.publish_rate = declare(self, "publish_rate", 500.0, "joint_states rate in realtime/teach (Hz)",
                                    positive)
        q0 = declare(self, "initial_position", [0.0], "initial joint positions; [0.0]: the robot's default")
        self.teach = declare(self, "teach", "circle", "circle | coaching", one_of("circle", "coaching"))
        self.teach_duration = declare(self, "teach_duration", 20.0, "duration of the taught loop (s)", positive)
        self.teach_tail = declare(self, "teach_tail", 2.0, "s to hold the last pose after teaching", non_negative)
        self.teach_seed = declare(self, "teach_seed", 0, "seed of the demonstration's imperfections")
        try:
            self.robot = load_robot(robot_name)
            self.sim = ComputedTorqueSim(self.robot, kp=kp, kd=kd, rate=rate, payload=payload,
                                         viscous_friction=friction, noise_std=noise, seed=seed)
        except ValueError as exc:
            raise ParameterError(f"robot/sim: {exc}") from exc
        default = DEFAULT_POSE.get(robot_name, list(np.zeros(self.robot.nv)))
        q0 = default if list(q0) == [0.0] else list(q0)
        if len(q0) != self.robot.nv:
            raise ParameterError(f"initial_position: expected {self.robot.nv} values for {robot_name}, "
                                 f"got {len(q0)}")
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.robot.nv)
        self.done, self.exit_code = False, 0
        reliable = bulk_qos()
        self.state_pub = self.create_publisher(JointState, "joint_states", QoSProfile(depth=100))
        if self.mode == "batch":
            self.result_pub = self.create_publisher(Float64MultiArray, "batch/result", reliable)
            self.create_subscription(Float64MultiArray, "batch/request", self.on_batch, reliable)
            self.create_timer(1.0, self.publish_state)
        elif self.mode == "realtime":
            self.reference = None
            self.create_subscription(JointTrajectory, "joint_reference", self.on_reference, QoSProfile(depth=10))
            self._wall_last = time.monotonic()
            self.create_timer(1.0 / self.publish_rate, self.on_realtime_tick)
        else:
            self._start_teach()
        self.get_logger().info(f"{robot_name} simulator in {self.mode} mode, {rate:g} Hz control")

    # ----------------------------------------------------------------------------------------------- batch
    def on_batch(self, msg):
        rid = "unknown"
        try:
            pkt = wire.from_msg(msg)
            rid = pkt.id
            if pkt.kind != "trajectory_request":
                raise ValueError(f"expected kind=trajectory_request, got {pkt.kind}")
            if pkt.joints and pkt.joints != self.robot.joint_names:
                raise ValueError(f"joints {pkt.joints} are not this robot's {self.robot.joint_names}")
            start = time.perf_counter()
            res = self.sim.run(pkt.group("t"), pkt.group("q"), pkt.group("qd"), pkt.group("qdd"))
            compute_ms = 1e3 * (time.perf_counter() - start)
        except (ValueError, KeyError) as exc:
            self.get_logger().error(f"rejected batch request {rid}: {exc}")
            self.result_pub.publish(wire.to_msg(wire.pack("trajectory_result", rid, {}, self.robot.joint_names,
                                                          status="error", detail=str(exc))))
            return
        self.q, self.qd = res.q_true[-1].copy(), res.qd_true[-1].copy()
        groups = {"t": res.t, "q": res.q, "qd": res.qd, "qdd": res.qdd, "effort": res.effort}
        self.result_pub.publish(wire.to_msg(wire.pack(
            "trajectory_result", pkt.id, groups, self.robot.joint_names, status="ok",
            worker=self.get_namespace(), saturated=int(res.saturated), limit_hits=int(res.limit_hits),
            compute_ms=f"{compute_ms:.3f}")))

    # -------------------------------------------------------------------------------------------- realtime
    def on_reference(self, msg):
        if not msg.points:
            return
        names = list(msg.joint_names)
        if names and names != self.robot.joint_names:
            self.get_logger().error(f"ignored a reference for joints {names}; this robot has "
                                    f"{self.robot.joint_names}", throttle_duration_sec=5.0)
            return
        point = msg.points[-1]
        ref = [np.asarray(a, dtype=float) for a in (point.positions, point.velocities, point.accelerations)]
        ref = [a if a.size else np.zeros(self.robot.nv) for a in ref]
        if any(a.size != self.robot.nv or not np.all(np.isfinite(a)) for a in ref):
            self.get_logger().error("ignored a reference with wrong sizes or NaN", throttle_duration_sec=5.0)
            return
        self.reference = ref

    def on_realtime_tick(self):
        now = time.monotonic()
        elapsed = min(now - self._wall_last, 0.1)          # never try to catch up more than 100 ms at once
        self._wall_last = now
        steps = max(int(round(elapsed * self.sim.rate)), 1)
        q_ref, qd_ref, qdd_ref = self.reference if self.reference is not None else \
            (self.q, np.zeros_like(self.q), np.zeros_like(self.q))
        t = np.array([0.0, steps / self.sim.rate])
        hold = lambda a: np.stack([a, a])            # the latest reference held over the interval
        res = self.sim.run(t, hold(q_ref), hold(qd_ref), hold(qdd_ref), q0=self.q, qd0=self.qd)
        self.q, self.qd = res.q_true[-1].copy(), res.qd_true[-1].copy()
        self.publish_state(res.q[-1], res.qd[-1], res.effort[-1])

    # ----------------------------------------------------------------------------------------------- teach
    def _start_teach(self):
        from ..dmp import differentiate
        from ..robot import teach
        from ..robot.model import inverse_dynamics

        make = teach.circle_demonstration if self.teach == "circle" else teach.coaching_demonstration
        t, q = make(self.robot, duration=self.teach_duration, rate=self.publish_rate, seed=self.teach_seed)
        qd, qdd = differentiate(q, t[1] - t[0])
        self.demo = (t, q, qd, inverse_dynamics(self.robot, q, qd, qdd))
        self.demo_index = 0
        self._teach_t0 = None
        self.create_timer(1.0 / self.publish_rate, self.on_teach_tick)

    def on_teach_tick(self):
        t, q, qd, eff = self.demo
        if self._teach_t0 is None:
            if self.state_pub.get_subscription_count() == 0:
                self.publish_state(q[0], np.zeros_like(q[0]), eff[0])   # hold the first pose until someone listens
                return
            self._teach_t0 = time.monotonic()
        elapsed = time.monotonic() - self._teach_t0
        i = int(np.searchsorted(t, elapsed, side="right")) - 1
        if i >= len(t) - 1 and elapsed > t[-1] + self.teach_tail:
            self.get_logger().info("demonstration played")
            self.done = True
            return
        i = min(i, len(t) - 1)
        moving = i < len(t) - 1
        self.publish_state(q[i], qd[i] if moving else np.zeros_like(qd[i]), eff[i])

    # -------------------------------------------------------------------------------------------------------
    def publish_state(self, q=None, qd=None, effort=None):
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.robot.joint_names)
        msg.position = (self.q if q is None else q).tolist()
        msg.velocity = (self.qd if qd is None else qd).tolist()
        msg.effort = [] if effort is None else np.asarray(effort).tolist()
        self.state_pub.publish(msg)

    def close(self):
        pass


def main(args=None):
    return node_main(Sim, args)
