"""``generator``: turns DMP weight sets from the learner into joint references for a robot, behind a safety gate.

Subscribes ``rollout/request`` (std_msgs/Float64MultiArray, kind=rollout_request, columns ``theta[,theta_e]``,
``worker=<namespace>``).  For each request it rolls the DMP out, checks the reference against the robot's
position, velocity and acceleration limits (URDF plus ``margin``; :mod:`dmp_learning.safety`) and either
sends it to ``<worker>/batch/request`` (kind=trajectory_request, same id) or, if unsafe or malformed, does not
execute it and publishes ``rollout/result`` with ``status=refused`` and the reason.  The worker's
``batch/result`` goes straight to the learner.

Parameters: model (a file from ``dmp-learning fit`` or a learner checkpoint), robot, margin,
acceleration_limit (see ``config/generator.yaml``).
"""
from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from .. import safety, wire
from ..dmp import Dmp
from ..generator import ReferenceGenerator
from ..robot.model import load_robot
from .common import REQUEST_DEPTH, ParameterError, bulk_qos, declare, node_main, non_negative, positive


class Generator(Node):
    def __init__(self):
        super().__init__("generator")
        model = declare(self, "model", "", "DMP model file (.yaml/.npz) from dmp-learning fit")
        robot_name = declare(self, "robot", "wam7", "robot whose limits gate the references")
        margin = declare(self, "margin", safety.MARGIN, "fraction kept inside every limit", non_negative)
        acc = declare(self, "acceleration_limit", safety.ACCELERATION_LIMIT, "rad/s^2 for every joint", positive)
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
            self.refusals.publish(wire.to_msg(wire.pack("rollout_result", pkt.id, {}, self.joints,
                                                        status="refused", detail=str(exc), worker=worker)))
            return
        if worker not in self.workers:
            self.workers[worker] = self.create_publisher(Float64MultiArray, f"{worker}/batch/request", self.qos)
        groups = {"t": ref.t, "q": ref.q, "qd": ref.qd, "qdd": ref.qdd}
        self.workers[worker].publish(wire.to_msg(wire.pack("trajectory_request", pkt.id, groups, self.joints)))

    def close(self):
        self.get_logger().info(f"generator stopping; {self.gen.refused} reference(s) refused")


def main(args=None):
    return node_main(Generator, args)
