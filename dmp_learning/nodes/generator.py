"""``generator``: turns DMP weight sets from the learner into joint references for a robot, behind a safety gate.

Subscribes ``rollout/request`` (std_msgs/Float64MultiArray, kind=rollout_request, columns ``theta[,theta_e]``,
``worker=<namespace>``).  For each request it rolls the DMP out, checks the reference against the robot's
position, velocity and acceleration limits (URDF plus ``margin``; :mod:`dmp_learning.safety`) and either
sends it to ``<worker>/batch/request`` (kind=trajectory_request, same id) or, if unsafe or malformed, does not
execute it and publishes ``rollout/result`` with ``status=refused`` and the reason.  The worker's
``batch/result`` goes straight to the learner.

In ``mode: realtime`` (a real robot's driver, or ``sim`` in realtime mode) the reference is instead streamed
point by point on ``<worker>/joint_reference`` (trajectory_msgs/JointTrajectory) at the DMP's rate while the
worker's ``<worker>/joint_states`` are recorded; the executed trajectory, resampled onto the reference times,
is then published on ``<worker>/batch/result`` like a batch result.  The workers must be listed (``workers``).

Parameters: model (a file from ``dmp-learning fit`` or a learner checkpoint), robot, margin,
acceleration_limit, mode, workers (see ``config/generator.yaml``).
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import safety, wire
from ..dmp import Dmp
from ..generator import ReferenceGenerator
from ..robot.model import load_robot
from ..streaming import executed_on_reference_grid, point_index
from .common import REQUEST_DEPTH, ParameterError, bulk_qos, declare, node_main, non_negative, one_of, positive


class Generator(Node):
    def __init__(self):
        super().__init__("generator")
        model = declare(self, "model", "", "DMP model file (.yaml/.npz) from dmp-learning fit")
        robot_name = declare(self, "robot", "wam7", "robot whose limits gate the references")
        margin = declare(self, "margin", safety.MARGIN, "fraction kept inside every limit", non_negative)
        acc = declare(self, "acceleration_limit", safety.ACCELERATION_LIMIT, "rad/s^2 for every joint", positive)
        self.mode = declare(self, "mode", "batch", "batch (whole trajectories) | realtime (streamed points)",
                            one_of("batch", "realtime"))
        stream_to = declare(self, "workers", [""], "realtime mode: namespaces of the robots to stream to")
        self.approach_time = declare(self, "approach_time", 2.0, "realtime mode: s of the move to each reference's "
                                     "start", positive)
        if not model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        try:
            dmp = Dmp.load(model)
            robot = load_robot(robot_name)
            self.gen = ReferenceGenerator(dmp, safety.Limits.from_robot(robot, acc, margin))
        except ValueError as exc:
            raise ParameterError(f"model/robot: {exc}") from exc
        self.joints = list(robot.joint_names)
        self.qos = bulk_qos()
        self.workers = {}
        small = bulk_qos(REQUEST_DEPTH)
        self.refusals = self.create_publisher(Float64MultiArray, "rollout/result", small)
        self.create_subscription(Float64MultiArray, "rollout/request", self.on_request, small)
        self.streams = {}
        if self.mode == "realtime":
            names = [w.rstrip("/") for w in stream_to if w]
            if not names:
                raise ParameterError("workers: realtime mode needs the namespaces of the robots to stream to")
            for ns in names:
                self.streams[ns] = {"ref": self.create_publisher(JointTrajectory, f"{ns}/joint_reference", 10),
                                    "result": self.create_publisher(Float64MultiArray, f"{ns}/batch/result",
                                                                    self.qos),
                                    "queue": [], "current": None}
                self.streams[ns]["states"] = self.create_subscription(
                    JointState, f"{ns}/joint_states", lambda m, ns=ns: self.on_state(ns, m), QoSProfile(depth=1000))
            self.create_timer(self.gen.dmp.dt, self.on_stream_tick)
        self.done, self.exit_code = False, 0
        self.get_logger().info(f"generator for {robot_name}: {dmp.n_dof} joints x {dmp.n_basis} kernels, "
                               f"{dmp.duration:.1f} s, margin {margin:g}")

    def on_request(self, msg):
        try:
            pkt = wire.from_msg(msg)
            if pkt.kind != "rollout_request":
                raise ValueError(f"expected kind=rollout_request, got {pkt.kind}")
        except ValueError as exc:
            self.get_logger().error(f"ignored a malformed rollout request: {exc}")
            return
        worker = pkt.meta.get("worker", "")
        try:
            theta = pkt.group("theta")
            theta_e = pkt.group("theta_e") if "theta_e" in pkt.columns else None
            ref = self.gen.reference(theta, theta_e)
        except (safety.Refused, ValueError) as exc:
            self.get_logger().warning(f"refused rollout {pkt.id}: {exc}")
            self.refuse(pkt.id, str(exc), worker)
            return
        if self.mode == "realtime":
            if worker not in self.streams:
                self.refuse(pkt.id, f"unknown realtime worker {worker!r}", worker)
                return
            st = self.streams[worker]
            busy = {rid for rid, _ in st["queue"]} | ({st["current"]["id"]} if st["current"] else set())
            if pkt.id not in busy:                       # a retry of a rollout already queued or playing
                st["queue"].append((pkt.id, ref))
            return
        if worker not in self.workers:
            self.workers[worker] = self.create_publisher(Float64MultiArray, f"{worker}/batch/request", self.qos)
        groups = {"t": ref.t, "q": ref.q, "qd": ref.qd, "qdd": ref.qdd}
        self.workers[worker].publish(wire.to_msg(wire.pack("trajectory_request", pkt.id, groups, self.joints)))

    def refuse(self, rid, detail, worker):
        """Tell the learner that rollout ``rid`` was not executed, and why."""
        self.refusals.publish(wire.to_msg(wire.pack("rollout_result", rid, {}, self.joints, status="refused",
                                                    detail=detail, worker=worker)))

    # ------------------------------------------------------------------------------------------- realtime
    def on_state(self, ns, msg):
        st = self.streams[ns]
        names = list(msg.name)
        try:
            idx = [names.index(j) for j in self.joints]
        except ValueError:
            return
        if len(msg.position) != len(names) or not np.all(np.isfinite(msg.position)):
            return                                       # a malformed state is skipped, not recorded
        arr = lambda a: np.asarray(a, dtype=float)[idx] if len(a) == len(names) else None
        st["last_q"] = arr(msg.position)
        cur = st["current"]
        if cur is not None and cur["phase"] == "reference":
            cur["states"].append((time.monotonic() - cur["t0"], arr(msg.position), arr(msg.velocity),
                                  arr(msg.effort)))

    def on_stream_tick(self):
        now = time.monotonic()
        for ns, st in self.streams.items():
            # start only once the robot hears our points and we hear its states (DDS matching takes a moment)
            ready = st["ref"].get_subscription_count() > 0 and st["states"].get_publisher_count() > 0
            if st["current"] is None and st["queue"] and ready and st.get("last_q") is not None:
                rid, ref = st["queue"].pop(0)
                st["current"] = self.start_stream(ns, rid, ref, st["last_q"], now)
            cur = st["current"]
            if cur is None:
                continue
            traj = cur["approach"] if cur["phase"] == "approach" else cur["ref"]
            i = point_index(now - cur["t0"], self.gen.dmp.dt, len(traj.t))
            if i is not None:
                msg = JointTrajectory()
                msg.joint_names = self.joints
                msg.points = [JointTrajectoryPoint(positions=traj.q[i].tolist(), velocities=traj.qd[i].tolist(),
                                                   accelerations=traj.qdd[i].tolist())]
                st["ref"].publish(msg)
            elif cur["phase"] == "approach":
                cur["phase"], cur["t0"] = "reference", now      # at the start: play the rollout itself
            elif now - cur["t0"] > traj.t[-1] + 0.1:            # played, and the last states are in
                st["current"] = None
                self.finish_stream(ns, st, cur)

    def start_stream(self, ns, rid, ref, q_now, now):
        """A rollout for a real-time robot: first a minimum-jerk move from where it is to the reference's start
        (over ``approach_time``, checked by the same gate), then the reference itself, whose states are kept."""
        try:
            approach = self.gen.approach(q_now, ref.q[0], self.approach_time)
        except safety.Refused as exc:
            self.get_logger().error(f"rollout {rid}: the move to its start is unsafe ({exc}); not executed")
            self.refuse(rid, f"approach: {exc}", ns)
            return None
        return {"id": rid, "ref": ref, "approach": approach, "phase": "approach", "t0": now, "states": []}

    def finish_stream(self, ns, st, cur):
        ref, states = cur["ref"], cur["states"]
        try:
            t = [s[0] for s in states]
            # a column (velocity, effort) is used only if every state carried it
            stack = lambda k: None if any(s[k] is None for s in states) else np.array([s[k] for s in states])
            q, qd, qdd, eff = executed_on_reference_grid(t, stack(1), stack(2), stack(3), ref.t)
        except (ValueError, IndexError) as exc:
            self.get_logger().error(f"rollout {cur['id']} on {ns}: {exc}")
            st["result"].publish(wire.to_msg(wire.pack("trajectory_result", cur["id"], {}, self.joints,
                                                       status="error", detail=str(exc), worker=ns)))
            return
        st["result"].publish(wire.to_msg(wire.pack("trajectory_result", cur["id"], {"t": ref.t, "q": q, "qd": qd,
                                                   "qdd": qdd, "effort": eff}, self.joints, status="ok", worker=ns)))

    def close(self):
        self.get_logger().info(f"generator stopping; {self.gen.refused} reference(s) refused")


def main(args=None):
    return node_main(Generator, args)
