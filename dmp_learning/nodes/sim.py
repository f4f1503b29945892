"""``sim``: a simulated robot (Pinocchio dynamics, computed-torque control) behind standard ROS interfaces.

Modes (parameter ``mode``):

``batch``     Faster than real time, for learning in simulation: subscribes to ``batch/request``
              (std_msgs/Float64MultiArray, a whole reference in the layout of :mod:`dmp_learning.runtime.wire`),
              simulates it in simulated time and publishes the executed trajectory on ``batch/result`` with the
              request's id.  The generator (``interface: batch``) is its only client.
``realtime``  A twin of a ros2_control arm with a joint_trajectory_controller named ``controller_name``
              (Jazzy's, ros2_controllers 4.20, :mod:`dmp_learning.runtime.jtc`): the action server
              ``<controller_name>/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory, where
              control_msgs is installed), the topic ``<controller_name>/joint_trajectory``
              (trajectory_msgs/JointTrajectory) and ``<controller_name>/controller_state`` (where control_msgs
              has the type).  As the controller: goals are rejected for their joints, points or a moving last
              point; a goal stamped ahead is reached from the state measured when it arrives; path and goal
              tolerances (positions, velocities, the goal's own entries) abort with the controller's codes; a new
              goal cancels the running one, a topic message replaces the trajectory and keeps the goal, an empty
              one is ignored.  ``active: false`` (or, where controller_manager_msgs is installed,
              ``<controller_manager>/switch_controller``) deactivates the controller: the running goal is
              canceled, new ones are rejected, the topic ignored, the arm holds; ``list_controllers`` reports
              it, with ``joint_state_broadcaster``, whose deactivation stops ``joint_states``.
              ``speed_scaling`` below 1 plays trajectories slower than their times, as a speed-scaled
              controller does (a robot's speed slider).  The arm is simulated against the node's clock and
              publishes ``joint_states`` at ``publish_rate``.
``teach``     Plays the built-in kinesthetic demonstration (``teach: circle | coaching``) on ``joint_states``
              in real time, then holds the last pose for ``teach_tail`` s and exits.  The circle is the WAM's
              (:mod:`dmp_learning.robot.teach`), or for any other arm of at least 6 DoF a circle of its tool
              about the tool position of its default posture (or another SRDF posture, or the middle of its
              joint ranges, moved inside the safety gate's limits); coaching exists for the WAM only.

The arm starts at ``initial_position``, by default the robot's default posture (``RobotModel.q_default``: the
WAM's q_c, else the SRDF posture, else the middle of the joint ranges).  ``joints`` keeps only the joints
listed (e.g. a URDF's arm without its gripper); the others are locked.

Robot: ``robot`` names it (``wam7``, an example-robot-data name, a ``.urdf`` or ``.xacro`` file), and the sim
then publishes its URDF on ``robot_description`` (reliable + transient-local) as robot_state_publisher does
on a real arm, so nodes started without ``robot:=`` beside it use the same robot.  ``robot: ''`` takes the URDF
from that topic instead (waiting up to ``description_timeout`` s), like ros2_control's ``ros2_control_node``.

All names are relative, so ``--ros-args -r __ns:=/worker1`` runs a namespaced worker.  Gains, rates and the
model mismatch are parameters (``config/sim.yaml``).
"""
from __future__ import annotations

import time
from collections import deque

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..robot.model import load_robot
from ..robot.simulator import ComputedTorqueSim
from ..runtime import jtc, wire
from .common import (DESCRIPTION_TIMEOUT, Param, ParameterError, declare_all, named_check, node_main, non_negative,
                     now_s, one_of, positive, robot_argument, stamp_msg)
from .topics import (BATCH_REQUEST, BATCH_RESULT, CONTROLLER_STATE, CONTROLLER_STATE_QOS, DEFAULT_CONTROLLER,
                     DEFAULT_CONTROLLER_MANAGER, DESCRIPTION_TOPIC, FOLLOW_JOINT_TRAJECTORY, JOINT_STATES,
                     JOINT_TRAJECTORY, LIST_CONTROLLERS, SIM_QOS, SIM_STATE_QOS, TRAJECTORY_QOS, description_qos)

FEEDBACK_PERIOD = 0.05          # s between action feedback messages (the controller's action_monitor_rate, 20 Hz)
BROADCASTER = "joint_state_broadcaster"


def _up_to_1(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
        raise ValueError(f"{name} must be a number in (0, 1], got {value!r}")
    return float(value)


_fraction_up_to_1 = named_check(_up_to_1, "in (0, 1]")
MAX_CATCH_UP = 1.0              # s of simulated time one control tick may catch up after a stall


def _control_msgs():
    """control_msgs' FollowJointTrajectory, or None where control_msgs is not installed."""
    try:
        from control_msgs.action import FollowJointTrajectory
    except ImportError:
        return None
    return FollowJointTrajectory


class Execution:
    """The trajectory the simulated controller is following: its spline, start time and tolerances, and the
    action goal it answers (None for a trajectory from the topic)."""

    def __init__(self, spline, t0, tol, goal_handle=None):
        self.spline, self.t0, self.tol, self.goal_handle = spline, t0, tol, goal_handle
        self.tau = None                          # trajectory time (s from t0) simulated so far; slower when scaled
        self.verdict = None
        self.done = None                         # a Future the action's execute callback awaits
        self.last_feedback = -np.inf


class Sim(Node):
    NODE_NAME = "sim"
    PARAMETERS = (
        Param("robot", "wam7", "wam7, an example-robot-data name, a .urdf or .xacro file (published on "
              "robot_description); '': the URDF on robot_description"),
        Param("description_timeout", DESCRIPTION_TIMEOUT, "s to wait for robot_description when robot is ''",
              check=positive),
        Param("joints", [""], "joints to simulate, e.g. a URDF's arm joints without its gripper (the others are "
              "locked at their neutral value); ['']: all of the robot's (panda: its fingers locked)"),
        Param("mode", "batch", "batch (faster than real time) | realtime (a joint_trajectory_controller) | teach",
              check=one_of("batch", "realtime", "teach")),
        Param("rate", 1000.0, "control rate (Hz)", check=positive),
        Param("kp", 900.0, "proportional gain of the error dynamics (1/s^2)", check=positive, apply="set_kp"),
        Param("kd", 60.0, "derivative gain of the error dynamics (1/s)", check=positive, apply="set_kd"),
        Param("payload", 0.0, "model mismatch: payload mass at the end effector (kg)", check=non_negative),
        Param("viscous_friction", 0.0, "model mismatch: viscous friction (N m s/rad)", check=non_negative),
        Param("noise_std", 0.0, "measurement noise on q (rad) and qd (rad/s)", check=non_negative),
        Param("seed", 0, "seed of the measurement noise"),
        Param("publish_rate", 500.0, "joint_states rate in realtime and teach modes (Hz)", check=positive),
        Param("initial_position", [0.0], "initial joint positions; [0.0]: the robot's default posture (WAM: q_c; "
              "else its SRDF posture, else the middle of the joint ranges)"),
        Param("controller_name", DEFAULT_CONTROLLER,
              "realtime mode: name of the simulated joint_trajectory_controller"),
        Param("path_tolerance", 0.0, "realtime mode: rad off the path that aborts a goal (0: not checked)",
              check=non_negative, apply="set_path_tolerance"),
        Param("goal_tolerance", 0.0, "realtime mode: rad from the last point at the end (0: not checked)",
              check=non_negative, apply="set_goal_tolerance"),
        Param("goal_time", 0.0, "realtime mode: s after the end to reach the goal tolerance", check=non_negative,
              apply="set_goal_time"),
        Param("stopped_velocity_tolerance", jtc.STOPPED_VELOCITY, "realtime mode: rad/s every joint must be below "
              "at the goal (0: not checked)", check=non_negative, apply="set_stopped_velocity"),
        Param("allow_nonzero_velocity_at_trajectory_end", False, "realtime mode: accept a last point that moves"),
        Param("allow_partial_joints_goal", False, "realtime mode: accept goals for some of the joints (the others "
              "hold)"),
        Param("speed_scaling", 1.0, "realtime mode: fraction of their times' speed trajectories are played at "
              "(a speed-scaled controller; 1: as timed)", check=_fraction_up_to_1, apply="set_speed_scaling"),
        Param("active", True, "realtime mode: whether the controller is active", apply="set_active"),
        Param("controller_manager", DEFAULT_CONTROLLER_MANAGER, "realtime mode: name of the list_controllers and "
              "switch_controller services offered where controller_manager_msgs is installed ('': none)"),
        Param("teach", "circle", "teach mode: circle (any arm of >= 6 DoF) | coaching (WAM only: moves J3 too, "
              "Sec. III-C)",
              check=one_of("circle", "coaching")),
        Param("teach_duration", 20.0, "teach mode: duration of the taught loop (s)", check=positive),
        Param("teach_tail", 2.0, "teach mode: s to hold the last pose before exiting", check=non_negative),
        Param("teach_seed", 0, "teach mode: seed of the demonstration's imperfections"),
    )
    INTERFACES = (
        "batch:    batch/request -> batch/result (std_msgs/Float64MultiArray, dmp_learning.runtime.wire layout)",
        "realtime: <controller_name>/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory),",
        "          <controller_name>/joint_trajectory (trajectory_msgs/JointTrajectory),",
        "          <controller_name>/controller_state (control_msgs/msg/JointTrajectoryControllerState),",
        "          <controller_manager>/list_controllers, switch_controller (controller_manager_msgs)",
        "all:      joint_states (sensor_msgs/JointState); robot_description (std_msgs/String, transient-local:",
        "          published when robot is given, read when it is '')",
    )

    def __init__(self):
        super().__init__("sim")
        p = declare_all(self)
        self.mode, self.publish_rate = p.mode, p.publish_rate
        self.teach, self.teach_duration, self.teach_tail, self.teach_seed = (p.teach, p.teach_duration,
                                                                             p.teach_tail, p.teach_seed)
        self._make_simulator(p)
        start = self._set_initial_state(p)
        self.done, self.exit_code = False, 0
        self.state_pub = self.create_publisher(JointState, JOINT_STATES, SIM_STATE_QOS)
        offered = self._start_mode(p)
        self.get_logger().info(f"{self.robot_label} simulator in {self.mode} mode, {p.rate:g} Hz control{offered}; "
                               f"starts at {start}")
        if self.robot.locked:
            self.get_logger().info(f"joints locked: {', '.join(f'{j} = {v}' for j, v in self.robot.locked.items())}")

    # ------------------------------------------------------------------------------------------- start-up
    def _make_simulator(self, p):
        """The robot (only the joints of ``joints``) and its computed-torque simulator with the model mismatch."""
        robot, self.robot_label = robot_argument(self, p.robot, timeout=p.description_timeout)
        try:
            self.robot = load_robot(robot, joints=[j for j in p.joints if j] or None)
            self.sim = ComputedTorqueSim(self.robot, kp=p.kp, kd=p.kd, rate=p.rate, payload=p.payload,
                                         viscous_friction=p.viscous_friction, noise_std=p.noise_std, seed=p.seed)
        except ValueError as exc:
            raise ParameterError(f"robot/joints/sim: {exc}") from exc
        if p.robot:                                  # the robot's own description, as a bringup publishes it
            from std_msgs.msg import String
            self.description_pub = self.create_publisher(String, DESCRIPTION_TOPIC, description_qos())
            self.description_pub.publish(String(data=self.robot.urdf_text))

    def _set_initial_state(self, p):
        """The arm at rest at ``initial_position`` (or the robot's default posture); returns where that is from."""
        q0 = p.initial_position
        start = self.robot.q_default_source if list(q0) == [0.0] else "initial_position"
        q0 = list(self.robot.q_default) if list(q0) == [0.0] else list(q0)
        if len(q0) != self.robot.nv:
            raise ParameterError(f"initial_position: expected {self.robot.nv} values for {self.robot.name} "
                                 f"({', '.join(self.robot.joint_names)}), got {len(q0)}")
        self.joints = list(self.robot.joint_names)
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.robot.nv)
        self.q_meas = self.q.copy()
        return start

    def _start_mode(self, p):
        """The interfaces and timers of ``mode``; returns what it offers, for the start-up line."""
        if self.mode == "batch":
            # reliable, volatile (a restarted sim gets no old request) and keep-all: a batch answers all its ids at
            # once, each result several MB, and none may be overwritten before its reader has it
            reliable = SIM_QOS
            self.result_pub = self.create_publisher(Float64MultiArray, BATCH_RESULT, reliable)
            self.create_subscription(Float64MultiArray, BATCH_REQUEST, self.on_batch, reliable, raw=True)
            self.outbox = deque()                           # results waiting for their reader to be matched
            # runs only while results wait: an idle executor wake-up costs about a millisecond of processor
            self.flush_timer = self.create_timer(0.05, self.flush, autostart=False)
            self.create_timer(1.0, self.publish_state)
            return ""
        if self.mode == "realtime":
            self.allow_end_velocity, self.allow_partial = (p.allow_nonzero_velocity_at_trajectory_end,
                                                           p.allow_partial_joints_goal)
            self.speed_scaling = p.speed_scaling
            return self._start_controller(p.controller_name, jtc.Tolerances.uniform(
                self.robot.nv, p.path_tolerance, p.goal_tolerance, p.goal_time, p.stopped_velocity_tolerance),
                p.active, p.controller_manager)
        try:
            self._start_teach()
        except ValueError as exc:
            raise ParameterError(f"teach/teach_duration/robot: {exc}") from exc
        return f"; {self.teach_note}"

    def now(self):
        return now_s(self)

    # run-time parameter changes (validated by declare_all first)
    def set_kp(self, value):
        self.sim.kp = np.full(self.robot.nv, value)

    def set_kd(self, value):
        self.sim.kd = np.full(self.robot.nv, value)

    def _tolerance(self, **change):
        if self.mode == "realtime":
            t = self.tolerances
            self.tolerances = jtc.Tolerances(change.get("path", t.path), change.get("goal", t.goal),
                                             change.get("goal_time", t.goal_time), t.path_velocity,
                                             change.get("goal_velocity", t.goal_velocity))

    def set_stopped_velocity(self, value):
        self._tolerance(goal_velocity=np.full(self.robot.nv, value))

    def set_speed_scaling(self, value):
        self.speed_scaling = value

    def set_active(self, value):
        if self.mode == "realtime":
            self._switch(self.controller_name, bool(value))

    def set_path_tolerance(self, value):
        self._tolerance(path=np.full(self.robot.nv, value))

    def set_goal_tolerance(self, value):
        self._tolerance(goal=np.full(self.robot.nv, value))

    def set_goal_time(self, value):
        self._tolerance(goal_time=value)

    # ----------------------------------------------------------------------------------------------- batch
    def on_batch(self, msg):
        """A trajectory request: one reference, or K of them stacked row-wise with their request ids in ``ids``
        (:func:`dmp_learning.runtime.wire.split_batch`), simulated as one batch; one result per request id."""
        ids = ["unknown"]
        try:
            pkt = wire.decode(msg)
            ids = [pkt.id]                                # answered with the error if its ids list is bad
            ids = wire.batch_ids(pkt)
            if pkt.kind != "trajectory_request":
                raise ValueError(f"expected kind=trajectory_request, got {pkt.kind}")
            if pkt.joints and pkt.joints != self.joints:
                raise ValueError(f"joints {pkt.joints} are not this robot's {self.joints}")
            t, q, qd, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
            start, cpu = time.perf_counter(), time.process_time()  # the simulation itself, not node timing
            res = self.sim.run(t, q, qd, qdd)
            compute_ms = 1e3 * (time.perf_counter() - start)
            compute_cpu_ms = 1e3 * (time.process_time() - cpu)
        except (ValueError, KeyError) as exc:
            self.get_logger().error(f"rejected batch request {','.join(ids)}: {exc}")
            for rid in ids:
                self.outbox.append(wire.encode(wire.pack("trajectory_result", rid, {}, self.joints, status="error",
                                                         detail=str(exc))))
            self.flush()
            return
        self.q, self.qd = res.q_true[-1, -1].copy(), res.qd_true[-1, -1].copy()
        for k, rid in enumerate(ids):
            groups = {"t": res.t, "q": res.q[k], "qd": res.qd[k], "qdd": res.qdd[k], "effort": res.effort[k]}
            self.outbox.append(wire.encode(wire.pack(
                "trajectory_result", rid, groups, self.joints, status="ok", saturated=int(res.saturated[k]),
                limit_hits=int(res.limit_hits[k]), compute_ms=f"{compute_ms / len(ids):.3f}",
                compute_cpu_ms=f"{compute_cpu_ms / len(ids):.3f}", batch=len(ids))))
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

    # ------------------------------------------------------------------------------ realtime: the controller
    def _start_controller(self, name, tolerances, active, manager):
        self.tolerances = tolerances
        self.execution = None
        self._goals = {}
        self._unanswered = []                             # goals a deactivation left without an answer
        self.hold = self.q.copy()                         # where the arm is held between trajectories
        self.controller_name = name.rstrip("/").rsplit("/", 1)[-1]
        self.states = {self.controller_name: "active" if active else "inactive", BROADCASTER: "active"}
        self.create_subscription(JointTrajectory, f"{name}/{JOINT_TRAJECTORY}", self.on_trajectory_topic,
                                 TRAJECTORY_QOS)
        self.action_type = _control_msgs()
        offered = f"; joint_trajectory_controller {name!r}: topic {name}/joint_trajectory"
        try:
            from control_msgs.msg import JointTrajectoryControllerState
        except ImportError:                               # the 3-type control_msgs of a PyPI venv lacks it
            self.state_type, self.controller_state = None, None
        else:
            self.state_type = JointTrajectoryControllerState
            self.controller_state = self.create_publisher(JointTrajectoryControllerState, f"{name}/{CONTROLLER_STATE}",
                                                          CONTROLLER_STATE_QOS)
            offered += f", {name}/controller_state"
        if self.action_type is not None:
            from rclpy.action import ActionServer, CancelResponse, GoalResponse
            self._goal_response = GoalResponse
            self.action_server = ActionServer(
                self, self.action_type, f"{name}/{FOLLOW_JOINT_TRAJECTORY}", execute_callback=self.execute_goal,
                goal_callback=self.on_goal, handle_accepted_callback=self.on_accepted,
                cancel_callback=lambda goal_handle: CancelResponse.ACCEPT)
            offered += f", action {name}/follow_joint_trajectory"
        else:
            offered += " (no action: control_msgs is not installed)"
        offered += self._offer_manager(manager.rstrip("/"))
        self._sim_last = None
        self.create_timer(1.0 / self.publish_rate, self.on_control_tick)
        return offered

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

        def listed(request, response):
            types = {self.controller_name: "joint_trajectory_controller/JointTrajectoryController",
                     BROADCASTER: "joint_state_broadcaster/JointStateBroadcaster"}
            response.controller = [ControllerState(name=n, state=state, type=types[n])
                                   for n, state in self.states.items()]
            return response

        def switch(request, response):
            names = list(request.activate_controllers) + list(request.deactivate_controllers)
            response.ok = all(n in self.states for n in names)
            if response.ok:
                for n in request.deactivate_controllers:
                    self._switch(n, False)
                for n in request.activate_controllers:
                    self._switch(n, True)
            return response

        self.create_service(ListControllers, f"{manager}/{LIST_CONTROLLERS}", listed)
        self.create_service(SwitchController, f"{manager}/switch_controller", switch)
        return f", {manager}/list_controllers and switch_controller"

    def _switch(self, name, active):
        """Activate or deactivate a controller; deactivating the trajectory controller cancels its goal and holds
        the arm where it is, as the controller's on_deactivate does."""
        was = self.states.get(name) == "active"
        self.states[name] = "active" if active else "inactive"
        if name == self.controller_name and was and not active:
            # The controller means to cancel the goal (INVALID_GOAL, "Current goal cancelled during deactivate
            # transition."), but in this release its goal handle refuses the transition from EXECUTING: the
            # goal stays unanswered until the next accepted goal drops it (then CANCELED, empty result).
            self._finish(jtc.Verdict(jtc.INVALID_GOAL, "Current goal cancelled during deactivate transition.",
                                     canceled=True), answer=False)
        if name == self.controller_name and active and not was:
            self.hold = self.q_meas.copy()                # activation holds the state it finds
        if was != active:
            self.get_logger().info(f"{'activated' if active else 'deactivated'} {name}")

    @property
    def running(self):
        return self.states[self.controller_name] == "active"

    def _execution(self, traj, tolerances, goal_handle=None):
        """Check a JointTrajectory as the controller does; an :class:`Execution` (reached from the state now) or
        :class:`jtc.GoalError`."""
        pts = traj.points
        points = jtc.validate(self.joints, traj.joint_names, [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                                                              for p in pts],
                              [p.positions for p in pts], [p.velocities for p in pts], [p.accelerations for p in pts],
                              self.hold, allow_nonzero_end_velocity=self.allow_end_velocity,
                              allow_partial=self.allow_partial)
        stamp = traj.header.stamp.sec + 1e-9 * traj.header.stamp.nanosec
        now = self.now()
        t0 = stamp if stamp > 0 else now
        if t0 + points.t[-1] < now:
            raise jtc.GoalError(jtc.OLD_HEADER_TIMESTAMP, f"the trajectory ended {now - t0 - points.t[-1]:.3f} s "
                                "ago (header.stamp in the past)")
        return Execution(jtc.Spline(points, self.q_meas, self.qd, t_before=now - t0), t0, tolerances, goal_handle)

    def _goal_tolerances(self, goal):
        entries = lambda tols: [(t.name, t.position, t.velocity, t.acceleration) for t in tols]
        gt = goal.goal_time_tolerance.sec + 1e-9 * goal.goal_time_tolerance.nanosec
        return self.tolerances.overridden(self.joints, entries(goal.path_tolerance), entries(goal.goal_tolerance), gt)

    def on_trajectory_topic(self, msg):
        if not self.running:
            return                                         # the controller ignores its topic while inactive
        try:
            execution = self._execution(msg, self.tolerances)
        except jtc.GoalError as exc:
            self.get_logger().error(f"ignored a trajectory on the topic ({jtc.CODE_NAMES[exc.code]}): {exc}")
            return
        current = self.execution
        if current is not None and current.goal_handle is not None:
            # the controller replaces the trajectory and keeps the goal, its tolerances and its result
            execution.goal_handle, execution.done, execution.tol = current.goal_handle, current.done, current.tol
            self.execution = execution
            return
        self._replace(execution)

    def on_goal(self, goal):
        if not self.running:
            self.get_logger().error("Can't accept new action goals. Controller is not running.")
            return self._goal_response.REJECT
        try:
            self._execution(goal.trajectory, self._goal_tolerances(goal))
        except jtc.GoalError as exc:
            self.get_logger().error(f"rejected a goal ({jtc.CODE_NAMES[exc.code]}): {exc}")
            return self._goal_response.REJECT
        return self._goal_response.ACCEPT

    def on_accepted(self, goal_handle):
        from rclpy.task import Future
        goal = goal_handle.request
        try:
            execution = self._execution(goal.trajectory, self._goal_tolerances(goal), goal_handle)
        except jtc.GoalError as exc:                       # the goal ended in the past meanwhile
            execution = Execution(None, self.now(), self.tolerances, goal_handle)
            execution.verdict = jtc.Verdict(exc.code, str(exc))
        execution.done = Future()
        self._goals[id(goal_handle)] = execution
        if execution.verdict is None:
            self._replace(execution)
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

    def _replace(self, execution):
        """A new goal replaces the running one.  The controller means to answer the old goal CANCELED with
        INVALID_GOAL ("Current goal cancelled due to new incoming action."), but drops its handle first, which
        cancels it with an empty result: that is what its client gets, here too."""
        if self.execution is not None and self.execution.goal_handle is not None:
            self._finish(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
        for dropped in self._unanswered:                  # goals a deactivation left unanswered are dropped now
            if not dropped.done():
                dropped.set_result(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
        self._unanswered = []
        self.execution = execution

    def _finish(self, verdict, reached_end=False, answer=True):
        """End the current trajectory with ``verdict``: the arm holds the last point when the trajectory reached
        its end (as the controller keeps commanding it), where it is otherwise (aborted, canceled, stopped).
        ``answer=False`` leaves its goal unanswered until the next goal is accepted."""
        execution, self.execution = self.execution, None
        at_end = reached_end and execution is not None and execution.spline is not None
        self.hold = execution.spline.q_end.copy() if at_end else self.q_meas.copy()
        if execution is None:
            return
        if verdict.code != jtc.SUCCESSFUL:
            self.get_logger().warning(f"trajectory ended: {jtc.CODE_NAMES[verdict.code]}: {verdict.message}")
        if execution.done is not None and not execution.done.done():
            if answer:
                execution.done.set_result(verdict)
            else:
                self._unanswered.append(execution.done)

    def on_control_tick(self):
        """Advance the arm to the node's clock in control periods, following the current trajectory (at
        ``speed_scaling`` of its times), and publish its state every publish period of that interval (all of them
        after a stall of the timer)."""
        now = self.now()
        if self._sim_last is None or now < self._sim_last:
            self._sim_last = now                 # the first tick, or a simulated clock that started or was reset
            return
        if now - self._sim_last > MAX_CATCH_UP:
            self.get_logger().warning(f"the simulation fell {now - self._sim_last:.2f} s behind the clock; "
                                      f"skipping all but {MAX_CATCH_UP:g} s", throttle_duration_sec=5.0)
            self._sim_last = now - MAX_CATCH_UP
        steps = int((now - self._sim_last) * self.sim.rate + 1e-9)
        if steps < 1:
            return
        grid = np.arange(steps + 1) / self.sim.rate       # relative: absolute clock times lose the last digits
        times = self._sim_last + grid
        self._sim_last = times[-1]
        ex = self.execution
        if ex is not None and ex.goal_handle is not None and ex.goal_handle.is_cancel_requested:
            self._finish(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
            ex = None
        if ex is None:
            q_ref = np.repeat(self.hold[None], steps + 1, axis=0)
            qd_ref = qdd_ref = np.zeros_like(q_ref)
        else:
            if ex.tau is None:                            # from the simulated time it starts at (it may lag the clock)
                ex.tau = float(times[0] - ex.t0)
            tau = ex.tau + grid * self.speed_scaling     # the trajectory's own time, slower when speed-scaled
            ex.tau = float(tau[-1])
            q_ref, qd_ref, qdd_ref = ex.spline.sample(tau)
            qd_ref, qdd_ref = qd_ref * self.speed_scaling, qdd_ref * self.speed_scaling ** 2
        try:
            res = self.sim.run(grid, q_ref, qd_ref, qdd_ref, q0=self.q, qd0=self.qd)
        except ValueError as exc:                          # e.g. friction the integrator cannot hold here
            self.get_logger().error(f"simulation step failed, the arm holds: {exc}", throttle_duration_sec=5.0)
            if ex is not None:
                self._finish(jtc.Verdict(jtc.PATH_TOLERANCE_VIOLATED, f"the simulation failed: {exc}"))
            return
        self.q, self.qd = res.q_true[-1].copy(), res.qd_true[-1].copy()
        self.q_meas = res.q[-1].copy()
        if self.states[BROADCASTER] == "active":
            every = max(int(round(self.sim.rate / self.publish_rate)), 1)
            for i in range(steps - every * ((steps - 1) // every), steps + 1, every):
                self.publish_state(res.q[i], res.qd[i], res.effort[i], stamp_s=times[i])
        if self.controller_state is not None and self.running:
            self._publish_controller_state(times[-1], q_ref[-1], qd_ref[-1], qdd_ref[-1], res)
        if ex is None:
            return
        # the measured velocities against the trajectory's, in its own time
        verdict = jtc.judge(ex.spline, ex.tol, self.joints, tau[1:], res.q[1:], res.qd[1:] / self.speed_scaling)
        if verdict.code is not None:
            self._finish(verdict, reached_end=verdict.code == jtc.SUCCESSFUL)
        elif ex.goal_handle is not None and now - ex.last_feedback >= FEEDBACK_PERIOD:
            ex.last_feedback = now
            self._feedback(ex, verdict.desired, res, times[-1])

    def _publish_controller_state(self, stamp, q_ref, qd_ref, qdd_ref, res):
        """``<controller>/controller_state`` as the controller publishes it every update: the reference it
        follows, the measured state, their difference."""
        from trajectory_msgs.msg import JointTrajectoryPoint
        msg = self.state_type()
        msg.header.stamp = stamp_msg(self, stamp)
        msg.joint_names = self.joints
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
        from trajectory_msgs.msg import JointTrajectoryPoint
        fb = self.action_type.Feedback()
        fb.header.stamp = stamp_msg(self, stamp)
        fb.joint_names = self.joints
        fb.desired = JointTrajectoryPoint(positions=desired[0][-1].tolist(), velocities=desired[1][-1].tolist())
        fb.actual = JointTrajectoryPoint(positions=res.q[-1].tolist(), velocities=res.qd[-1].tolist())
        fb.error = JointTrajectoryPoint(positions=(desired[0][-1] - res.q[-1]).tolist(),
                                        velocities=(desired[1][-1] - res.qd[-1]).tolist())
        ex.goal_handle.publish_feedback(fb)

    # ----------------------------------------------------------------------------------------------- teach
    def _start_teach(self):
        from ..core.dmp import differentiate
        from ..robot import teach
        from ..robot.model import inverse_dynamics

        kw = dict(duration=self.teach_duration, rate=self.publish_rate, seed=self.teach_seed)
        if self.teach == "circle":
            t, q, circle = teach.circle_demonstration(self.robot, return_circle=True, **kw)
        else:
            t, q = teach.coaching_demonstration(self.robot, **kw)
            circle = teach.circle_reference(self.robot)
        self.teach_note = (f"teaching a {self.teach} of radius {circle.radius:.3g} m with {self.robot.ee_frame} "
                           f"about {np.round(circle.centre, 3).tolist()}")
        qd, qdd = differentiate(q, t[1] - t[0])
        self.demo = (t, q, qd, inverse_dynamics(self.robot, q, qd, qdd))
        self._teach_t0 = None
        self.create_timer(1.0 / self.publish_rate, self.on_teach_tick)

    def on_teach_tick(self):
        t, q, qd, eff = self.demo
        if self._teach_t0 is None:
            if self.state_pub.get_subscription_count() == 0:
                self.publish_state(q[0], np.zeros_like(q[0]), eff[0])   # hold the first pose until someone listens
                return
            self._teach_t0 = self.now()
        elapsed = self.now() - self._teach_t0
        i = int(np.searchsorted(t, elapsed, side="right")) - 1
        if i >= len(t) - 1 and elapsed > t[-1] + self.teach_tail:
            self.get_logger().info("demonstration played")
            self.done = True
            return
        i = min(i, len(t) - 1)
        moving = i < len(t) - 1
        self.publish_state(q[i], qd[i] if moving else np.zeros_like(qd[i]), eff[i])

    # -------------------------------------------------------------------------------------------------------
    def publish_state(self, q=None, qd=None, effort=None, stamp_s=None):
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg() if stamp_s is None else stamp_msg(self, stamp_s)
        msg.name = self.joints
        msg.position = (self.q if q is None else q).tolist()
        msg.velocity = (self.qd if qd is None else qd).tolist()
        msg.effort = [] if effort is None else np.asarray(effort).tolist()
        self.state_pub.publish(msg)

    def close(self):
        pass


def main(args=None):
    return node_main(Sim, args)
