"""``player``: a model (fitted or learned) for other nodes: plans to a new start, goal and duration, and their
execution on a ros2_control joint_trajectory_controller, with installed interfaces only.

``~/plan_request`` (trajectory_msgs/JointTrajectory)  a request: ``joint_names`` (any of the model's) and one
        point, the goal, whose ``time_from_start`` is the duration (0: the model's), or two points, the start
        and the goal.  Joints not named keep the model's values; the start defaults to the measured state.
``~/plan`` (trajectory_msgs/JointTrajectory, reliable + transient-local)  the last plan that passed the gate:
        the model's movement from rest, ending at rest (a settle segment where the model does not).
``~/plan_status`` (std_msgs/String, transient-local)  ``planned: ...`` or ``refused: <the gate's reason>``.
``~/execute`` (control_msgs/action/FollowJointTrajectory)  plan a request (no points: the last plan) and
        execute it on ``<controller>/follow_joint_trajectory``: a minimum-jerk approach from the measured state
        to the plan's start, then the plan, as one goal whose points all passed the gate.  The result is the
        controller's own (``error_code``, ``error_string``); a refused plan is aborted with
        ``INVALID_GOAL`` and the gate's reason, and nothing moves.  One goal at a time; cancelling it cancels
        the controller's goal (the arm holds), as does stopping the node.

The maths is :mod:`dmp_learning.runtime.play`; the goals follow the controller's rules of
:mod:`dmp_learning.runtime.jtc` (last point at rest, first point at the measured state).
"""
from __future__ import annotations

import sys

import numpy as np
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.dmp import Dmp, minimum_jerk
from ..robot.model import load_robot_for_model
from ..runtime import jtc, play, safety
from ..runtime.reference import Reference
from ..runtime.streaming import StateBuffer
from .common import (Param, ParameterError, declare_all, duration_msg, margin_fraction, node_main, non_negative, now_s,
                     positive, robot_argument, set_tolerances, subscribe_joint_states)
from .topics import (FOLLOW_JOINT_TRAJECTORY, JOINT_STATES, PLAN, PLAN_REQUEST, PLAN_REQUEST_DEPTH, PLAN_STATUS,
                     description_qos)

#: s a goal waits for fresh joint states of an arm at rest before it fails with the reason.
STATE_WAIT = 5.0
#: s the first point lies after the goal's start: the controller moves from where the arm is to it (no motion,
#: as it is the measured state), so no point of the goal is reached by an ungated jump.
LEAD = 0.05


class Player(Node):
    """Plans and executes a model for other nodes (module docstring)."""

    PARAMETERS = (
        Param("model", "", "model file (.yaml/.npz) written by dmp-learning fit or the learner (required)"),
        Param("robot", "", "wam7, an example-robot-data name, a .urdf or .xacro path; '': the URDF on "
                           "robot_description"),
        Param("description_timeout", 30.0, "s to wait for robot_description when robot is ''", check=positive),
        Param("controller", "/arm_controller", "the joint_trajectory_controller's namespace"),
        Param("joint_states", f"/{JOINT_STATES}", "the robot's sensor_msgs/JointState topic (joints by name)"),
        Param("approach_time", 3.0, "s of the minimum-jerk move from the measured state to a plan's start",
              check=positive),
        Param("settle_segment", 0.2, "s of the segment that brings a plan not ending at rest to rest",
              check=positive),
        Param("margin", safety.MARGIN, "fraction kept inside every limit of the safety gate (0 <= m < 0.5)",
              check=margin_fraction),
        Param("acceleration_limit", safety.ACCELERATION_LIMIT, "rad/s^2 for joints without their own",
              check=positive),
        Param("jerk_limit", safety.JERK_LIMIT, "rad/s^3 for joints without their own", check=positive),
        Param("joint_limits_file", "", "a ros2_control joint_limits YAML that tightens the URDF's limits"),
        Param("state_timeout", 0.1, "s: older joint states are stale and no goal is sent", check=positive),
        Param("rest_velocity", 0.01, "rad/s every joint must be below before a goal is sent", check=positive),
        Param("goal_tolerance", 0.05, "rad from the goal the arm must end within (0: the controller's)",
              check=non_negative),
        Param("goal_time_tolerance", 1.0, "s after the last point to get within goal_tolerance",
              check=non_negative),
    )

    def __init__(self):
        super().__init__("player")
        p = self.params = declare_all(self)
        if not p.model:
            raise ParameterError("model: a model file is required (make one with dmp-learning fit)")
        robot, label = robot_argument(self, p.robot, timeout=p.description_timeout)
        try:
            dmp = Dmp.load(p.model)
            self.robot = load_robot_for_model(robot, dmp.joint_names)
            self.dmp = dmp.reordered(self.robot.joint_names)
            limits = (safety.load_joint_limits(p.joint_limits_file, self.robot.joint_names)
                      if p.joint_limits_file else None)
            self.limits = safety.Limits.from_robot(self.robot, p.acceleration_limit, p.margin, p.jerk_limit,
                                                   limits)
        except ValueError as exc:
            raise ParameterError(f"model/robot: {exc}") from exc
        self.joints = list(self.robot.joint_names)
        self.states = StateBuffer(self.joints, horizon=10.0)
        subscribe_joint_states(self, p.joint_states, self.on_state)
        latched = description_qos()
        self.plan_pub = self.create_publisher(JointTrajectory, PLAN, latched)
        self.status_pub = self.create_publisher(String, PLAN_STATUS, latched)
        self.create_subscription(JointTrajectory, PLAN_REQUEST, self.on_plan_request, PLAN_REQUEST_DEPTH)
        from control_msgs.action import FollowJointTrajectory
        self.action_type = FollowJointTrajectory
        group = ReentrantCallbackGroup()
        self.client = ActionClient(self, FollowJointTrajectory, f"{p.controller.rstrip('/')}/{FOLLOW_JOINT_TRAJECTORY}",
                                   callback_group=group)
        self.server = ActionServer(self, FollowJointTrajectory, "~/execute", self.execute,
                                   goal_callback=self.on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
                                   callback_group=group)
        self.last_plan, self.running = None, None
        self.get_logger().info(f"player for {label}: {self.dmp.n_dof} joints, {self.dmp.duration:.1f} s; "
                               f"controller {self.client._action_name}; gate: {self.limits.describe()}")

    # ------------------------------------------------------------------------------------------------ state
    def on_state(self, msg):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.add(stamp if stamp > 0 else now_s(self), msg.name, msg.position, msg.velocity, msg.effort)

    def measured(self):
        """``(q, why)``: the newest joint positions and why a goal cannot start from them ('' if it can)."""
        q, _, why = self.states.start_state(now_s(self), self.params.state_timeout, self.params.rest_velocity,
                                            self.params.joint_states)
        return q, why

    # ------------------------------------------------------------------------------------------------- plans
    def plan(self, msg):
        """The :class:`~dmp_learning.runtime.play.Plan` of a request message; raises PlanError."""
        if not msg.points:
            if self.last_plan is None:
                raise play.PlanError("points: empty (run the last plan), but nothing was planned yet")
            return self.last_plan
        points = [(pt.positions, pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec) for pt in msg.points]
        goal, start, tau = play.request_from_points(msg.joint_names, points, self.joints)
        q_now, _ = self.measured()
        base = q_now if start is None and q_now is not None else self.dmp.y0
        return play.plan(self.dmp, self.limits, start=play.with_values(base, start or {}, self.joints),
                         goal=play.with_values(self.dmp.goal, goal, self.joints), tau=tau)

    def on_plan_request(self, msg):
        try:
            p = self.plan(msg)
        except play.PlanError as exc:
            self.status_pub.publish(String(data=f"refused: {exc}"))
            self.get_logger().error(f"plan refused: {exc}")
            return
        self.last_plan = p
        self.plan_pub.publish(self.trajectory(p.t, p.q, p.qd, p.qdd))
        status = (f"planned: {p.duration:.3f} s, {p.t.size} points, goal "
                  f"({', '.join(f'{v:.4f}' for v in p.goal)}) rad")
        self.status_pub.publish(String(data=status))
        self.get_logger().info(status)

    def trajectory(self, t, q, qd, qdd):
        msg = JointTrajectory(joint_names=self.joints)
        msg.points = [JointTrajectoryPoint(positions=a.tolist(), velocities=b.tolist(), accelerations=c.tolist(),
                                           time_from_start=duration_msg(s)) for s, a, b, c in zip(t, q, qd, qdd)]
        return msg

    def goal_points(self, p, q_now):
        """One checked trajectory: the measured state held for :data:`LEAD` s, the approach to the plan's start
        (when the arm is not there), the plan, and its settle segment to rest."""
        dt = self.dmp.dt
        parts = [Reference(np.array([LEAD]), q_now[None], np.zeros((1, q_now.size)), np.zeros((1, q_now.size)))]
        if np.max(np.abs(q_now - p.q[0])) > 1e-4:
            n = max(int(round(self.params.approach_time / dt)), 2)
            s = np.arange(1, n + 1) * dt
            q, qd, qdd = minimum_jerk(q_now, p.q[0], np.concatenate([[0.0], s]))
            parts.append(Reference(LEAD + s, q[1:], qd[1:], qdd[1:]))
        start = parts[-1].t[-1]
        cmd = jtc.at_rest(p.t, p.q, p.qd, p.qdd, self.params.settle_segment)
        parts.append(Reference(start + cmd.t[1:], cmd.q[1:], cmd.qd[1:], cmd.qdd[1:]))
        t, q, qd, qdd = (np.concatenate([getattr(r, k) for r in parts]) for k in ("t", "q", "qd", "qdd"))
        try:
            safety.check(np.concatenate([[0.0], t]), np.vstack([q_now, q]), np.vstack([0 * q_now, qd]),
                         np.vstack([0 * q_now, qdd]), self.limits)
        except safety.Refused as exc:
            raise play.PlanError(f"the safety gate refuses the goal's approach or settle segment: {exc}") from None
        return t, q, qd, qdd

    # ------------------------------------------------------------------------------------------------ execute
    def on_goal(self, goal_request):
        if self.running is not None:
            self.get_logger().warning("a goal arrived while one runs: rejected (one goal at a time)")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, handle):
        """Plan the request, send it to the controller, relay the controller's result."""
        result = self.action_type.Result()
        self.running = handle
        try:
            ok, code, text = await self.run(handle.request.trajectory, lambda: handle.is_cancel_requested)
        finally:
            self.running = None
        result.error_code, result.error_string = code, text
        if ok:
            handle.succeed()
        elif handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
        return result

    async def run(self, request, cancelled=lambda: False):
        """``(ok, error_code, error_string)`` of planning ``request`` and executing it on the controller."""
        deadline = now_s(self) + STATE_WAIT
        q_now, why = self.measured()
        while why and now_s(self) < deadline and not cancelled():
            await self._sleep(0.05)
            q_now, why = self.measured()
        if why:
            return False, jtc.INVALID_GOAL, f"not started: {why}"
        try:
            p = self.plan(request)
            t, q, qd, qdd = self.goal_points(p, q_now)
        except play.PlanError as exc:
            self.get_logger().error(f"execute refused: {exc}")
            return False, jtc.INVALID_GOAL, f"refused: {exc}"
        self.last_plan = p
        if not self.client.wait_for_server(timeout_sec=2.0):
            return False, jtc.INVALID_GOAL, f"no action server {self.client._action_name}"
        goal = set_tolerances(self.action_type.Goal(trajectory=self.trajectory(t, q, qd, qdd)), self.joints,
                              goal_position=self.params.goal_tolerance, goal_time=self.params.goal_time_tolerance)
        self.get_logger().info(f"executing: {t[-1]:.2f} s ({p.duration:.2f} s plan) to goal "
                               f"({', '.join(f'{v:.3f}' for v in p.goal)}) rad")
        sent = await self.client.send_goal_async(goal)
        if not sent.accepted:
            return False, jtc.INVALID_GOAL, f"goal rejected by {self.client._action_name} (its log says why)"
        self.controller_goal = sent
        future = sent.get_result_async()
        while not future.done():
            if cancelled():
                await sent.cancel_goal_async()
                break
            await self._sleep(0.02)
        res = await future
        self.controller_goal = None
        ok, detail = jtc.result_outcome(res.status, res.result.error_code, res.result.error_string)
        return ok, res.result.error_code, detail or res.result.error_string

    async def _sleep(self, seconds):
        from rclpy.task import Future
        done = Future()
        timer = self.create_timer(seconds, lambda: done.set_result(True) if not done.done() else None)
        await done
        self.destroy_timer(timer)

    def close(self):
        """Stopping the node cancels the controller's goal under way: the arm holds where it is."""
        goal = getattr(self, "controller_goal", None)
        if goal is not None:
            self.get_logger().info("stopping: cancelling the controller's goal (the arm holds)")
            goal.cancel_goal_async()


def main(args=None):
    return node_main(Player, args)


if __name__ == "__main__":
    sys.exit(main())
