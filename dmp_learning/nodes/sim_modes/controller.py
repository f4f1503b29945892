"""The ``sim`` node's realtime mode: the ROS interfaces of a joint_trajectory_controller over
:class:`dmp_learning.runtime.twin.ControllerTwin` (the action server, the trajectory topic, controller_state, the
controller_manager's list/switch services), turning messages into the twin's calls and its ticks into messages."""
from __future__ import annotations

from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ...runtime import jtc
from ...runtime.twin import BROADCASTER, ControllerTwin, Execution
from ..common import stamp_msg
from ..topics import (CONTROLLER_STATE, CONTROLLER_STATE_QOS, FOLLOW_JOINT_TRAJECTORY, JOINT_TRAJECTORY,
                      LIST_CONTROLLERS, TRAJECTORY_QOS)


def _control_msgs():
    """control_msgs' FollowJointTrajectory, or None where control_msgs is not installed."""
    try:
        from control_msgs.action import FollowJointTrajectory
    except ImportError:
        return None
    return FollowJointTrajectory


def _seconds(duration):
    return duration.sec + 1e-9 * duration.nanosec


class ControllerMode:
    """The simulated controller ``<name>`` of ``node`` (the :class:`~dmp_learning.nodes.sim.Sim`), from its
    parameters ``p``; ``offered`` says what it serves, for the node's start-up line."""

    def __init__(self, node, p):
        self.node = node
        name = p.controller_name
        self.twin = ControllerTwin(
            node.sim, node.joints, node.q, node.qd, jtc.Tolerances.uniform(
                node.robot.nv, p.path_tolerance, p.goal_tolerance, p.goal_time, p.stopped_velocity_tolerance),
            name=name.rstrip("/").rsplit("/", 1)[-1], log=node.get_logger(), active=p.active,
            speed_scaling=p.speed_scaling, allow_nonzero_end_velocity=p.allow_nonzero_velocity_at_trajectory_end,
            allow_partial=p.allow_partial_joints_goal)
        self._goals = {}
        node.create_subscription(JointTrajectory, f"{name}/{JOINT_TRAJECTORY}", self.on_trajectory_topic,
                                 TRAJECTORY_QOS)
        self.action_type = _control_msgs()
        offered = f"; joint_trajectory_controller {name!r}: topic {name}/joint_trajectory"
        try:
            from control_msgs.msg import JointTrajectoryControllerState
        except ImportError:                               # the 3-type control_msgs of a PyPI venv lacks it
            self.state_type, self.controller_state = None, None
        else:
            self.state_type = JointTrajectoryControllerState
            self.controller_state = node.create_publisher(JointTrajectoryControllerState, f"{name}/{CONTROLLER_STATE}",
                                                          CONTROLLER_STATE_QOS)
            offered += f", {name}/controller_state"
        if self.action_type is not None:
            from rclpy.action import ActionServer, CancelResponse, GoalResponse
            self._goal_response = GoalResponse
            self.action_server = ActionServer(
                node, self.action_type, f"{name}/{FOLLOW_JOINT_TRAJECTORY}", execute_callback=self.execute_goal,
                goal_callback=self.on_goal, handle_accepted_callback=self.on_accepted,
                cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
            offered += f", action {name}/follow_joint_trajectory"
        else:
            offered += " (no action: control_msgs is not installed)"
        self.offered = offered + self._offer_manager(p.controller_manager.rstrip("/"))
        node.create_timer(1.0 / node.publish_rate, self.on_control_tick)

    def _offer_manager(self, manager):
        """``<manager>/list_controllers`` and ``<manager>/switch_controller`` as the controller_manager answers
        them, for this controller and the joint_state_broadcaster (where controller_manager_msgs is installed)."""
        if not manager:
            return ""
        try:
            from controller_manager_msgs.msg import ControllerState
            from controller_manager_msgs.srv import ListControllers, SwitchController
        except ImportError:
            return ""
        states = self.twin.states

        def listed(request, response):
            types = {self.twin.name: "joint_trajectory_controller/JointTrajectoryController",
                     BROADCASTER: "joint_state_broadcaster/JointStateBroadcaster"}
            response.controller = [ControllerState(name=n, state=state, type=types[n]) for n, state in states.items()]
            return response

        def switch(request, response):
            names = list(request.activate_controllers) + list(request.deactivate_controllers)
            response.ok = all(n in states for n in names)
            if response.ok:
                for n in request.deactivate_controllers:
                    self.twin.switch(n, False)
                for n in request.activate_controllers:
                    self.twin.switch(n, True)
            return response

        self.node.create_service(ListControllers, f"{manager}/{LIST_CONTROLLERS}", listed)
        self.node.create_service(SwitchController, f"{manager}/switch_controller", switch)
        return f", {manager}/list_controllers and switch_controller"

    # ------------------------------------------------------------------------------------- trajectories in
    def _execution(self, traj, tolerances, goal_handle=None):
        """A JointTrajectory checked as the controller does: an :class:`Execution` or :class:`jtc.GoalError`."""
        pts = traj.points
        return self.twin.plan(traj.joint_names, [_seconds(p.time_from_start) for p in pts],
                              [p.positions for p in pts], [p.velocities for p in pts], [p.accelerations for p in pts],
                              _seconds(traj.header.stamp), self.node.now(), tolerances, goal_handle)

    def _goal_tolerances(self, goal):
        entries = lambda tols: [(t.name, t.position, t.velocity, t.acceleration) for t in tols]
        return self.twin.tolerances.overridden(self.twin.joints, entries(goal.path_tolerance),
                                               entries(goal.goal_tolerance), _seconds(goal.goal_time_tolerance))

    def on_trajectory_topic(self, msg):
        if not self.twin.running:
            return                                         # the controller ignores its topic while inactive
        try:
            execution = self._execution(msg, self.twin.tolerances)
        except jtc.GoalError as exc:
            self.node.get_logger().error(f"ignored a trajectory on the topic ({jtc.CODE_NAMES[exc.code]}): {exc}")
            return
        self.twin.follow_topic(execution)

    def on_goal(self, goal):
        if not self.twin.running:
            self.node.get_logger().error("Can't accept new action goals. Controller is not running.")
            return self._goal_response.REJECT
        try:
            self._execution(goal.trajectory, self._goal_tolerances(goal))
        except jtc.GoalError as exc:
            self.node.get_logger().error(f"rejected a goal ({jtc.CODE_NAMES[exc.code]}): {exc}")
            return self._goal_response.REJECT
        return self._goal_response.ACCEPT

    def on_accepted(self, goal_handle):
        from rclpy.task import Future
        goal = goal_handle.request
        try:
            execution = self._execution(goal.trajectory, self._goal_tolerances(goal), goal_handle)
        except jtc.GoalError as exc:                       # the goal ended in the past meanwhile
            execution = Execution(None, self.node.now(), self.twin.tolerances, goal_handle)
            execution.verdict = jtc.Verdict(exc.code, str(exc))
        execution.done = Future()
        self._goals[id(goal_handle)] = execution
        if execution.verdict is None:
            self.twin.replace(execution)
        else:
            execution.done.set_result(execution.verdict)
        goal_handle.execute()

    async def execute_goal(self, goal_handle):
        execution = self._goals.pop(id(goal_handle))
        verdict = await execution.done
        if verdict.canceled or goal_handle.is_cancel_requested:
            if not goal_handle.is_cancel_requested:       # canceled by the server itself: EXECUTING -> CANCELING
                from rclpy.action.server import GoalEvent
                goal_handle._update_state(GoalEvent.CANCEL_GOAL)   # rclpy has no public call for it
            goal_handle.canceled()
        elif verdict.code == jtc.SUCCESSFUL:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        text = "Goal successfully reached!" if verdict.code == jtc.SUCCESSFUL and not verdict.canceled \
            else verdict.message
        return self.action_type.Result(error_code=verdict.code, error_string=text)

    # ------------------------------------------------------------------------------------------ control tick
    def on_control_tick(self):
        """Advance the arm to the node's clock and publish its state every publish period of that interval (all
        of them after a stall of the timer), the controller's state, and the goal's end or feedback."""
        node, twin = self.node, self.twin
        now = node.now()
        tick = twin.advance(now)
        if tick is None:
            return
        res = tick.res
        node.q, node.qd, node.q_meas = twin.q, twin.qd, twin.q_meas
        if twin.broadcasting:
            for i in tick.published(twin.sim.rate, node.publish_rate):
                node.publish_state(res.q[i], res.qd[i], res.effort[i], stamp_s=tick.times[i])
        if self.controller_state is not None and twin.running:
            self._publish_controller_state(tick.times[-1], tick.q_ref[-1], tick.qd_ref[-1], tick.qdd_ref[-1], res)
        desired = twin.judge(tick, now)
        if desired is not None:
            self._feedback(tick.execution, desired, res, tick.times[-1])

    def _publish_controller_state(self, stamp, q_ref, qd_ref, qdd_ref, res):
        """``<controller>/controller_state`` as the controller publishes it every update: the reference it
        follows, the measured state, their difference."""
        msg = self.state_type()
        msg.header.stamp = stamp_msg(self.node, stamp)
        msg.joint_names = self.twin.joints
        msg.reference = JointTrajectoryPoint(positions=q_ref.tolist(), velocities=qd_ref.tolist(),
                                             accelerations=qdd_ref.tolist())
        msg.feedback = JointTrajectoryPoint(positions=res.q[-1].tolist(), velocities=res.qd[-1].tolist())
        msg.error = JointTrajectoryPoint(positions=(q_ref - res.q[-1]).tolist(),
                                         velocities=(qd_ref - res.qd[-1]).tolist())
        msg.output = JointTrajectoryPoint(effort=res.effort[-1].tolist())
        self.controller_state.publish(msg)

    def _feedback(self, ex, desired, res, stamp):
        """The feedback of the last control step, stamped with its time (as the controller stamps it with its
        update's time), however late it is published."""
        fb = self.action_type.Feedback()
        fb.header.stamp = stamp_msg(self.node, stamp)
        fb.joint_names = self.twin.joints
        fb.desired = JointTrajectoryPoint(positions=desired[0][-1].tolist(), velocities=desired[1][-1].tolist())
        fb.actual = JointTrajectoryPoint(positions=res.q[-1].tolist(), velocities=res.qd[-1].tolist())
        fb.error = JointTrajectoryPoint(positions=(desired[0][-1] - res.q[-1]).tolist(),
                                        velocities=(desired[1][-1] - res.qd[-1]).tolist())
        ex.goal.publish_feedback(fb)
