"""``generator``: a rollout worker. It turns DMP weight sets into safety-gated joint references, executes them
on one robot or simulator, and answers the learner with what was commanded and what was executed.

Learner side: it announces itself on ``rollout/workers``, takes requests addressed to it on ``rollout/request``
and answers on ``rollout/result`` (relative names, shared by the learner and every generator), as
:mod:`dmp_learning.runtime.worker` describes.

Robot side, by ``interface`` (one backend each, :mod:`dmp_learning.runtime.backends`):

``batch``   the simulator ``sim`` in batch mode, faster than real time: ``<controller>/batch/request`` and
            ``<controller>/batch/result`` (``controller`` is the sim's namespace); requests that arrive together
            go to the sim as one batch (:mod:`~dmp_learning.runtime.backends.batch`).
``action``  a ros2_control joint_trajectory_controller (or ``sim`` in realtime mode): the whole reference as a
            ``control_msgs/action/FollowJointTrajectory`` goal to ``<controller>/follow_joint_trajectory``
            (:mod:`~dmp_learning.runtime.backends.action`).
``topic``   the same controller through ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory),
            execution confirmed from its ``<controller>/controller_state``
            (:mod:`~dmp_learning.runtime.backends.topic`).

On a robot (action or topic) each rollout is approached, checked, executed and rebuilt from the joint states as
:mod:`dmp_learning.runtime.backends.robot` describes; the worker pauses while the controller is not active.

Robot: ``robot`` (``wam7``, an example-robot-data name, a ``.urdf`` or ``.xacro`` file), or else the URDF on
``robot_description`` (reliable + transient-local; batch: ``<controller>/robot_description``, which the sim
publishes), waited for up to ``description_timeout`` s.  The model is put in the robot's joint order
(``Dmp.reordered``), the URDF's other joints (a gripper's) locked; the learner does the same.  Safety gate
(:mod:`dmp_learning.runtime.safety`): the URDF's limits, a ros2_control ``joint_limits_file``,
``acceleration_limit`` and ``jerk_limit``, torques by inverse dynamics and an optional workspace box; a joint
without a limit stops the node at start with the reason.
"""
from __future__ import annotations

import uuid

import scipy.signal  # noqa: F401  the DMP's rollout needs it; loaded later, the first request would stall the
# executor (and the announcements the learner keeps workers by) for the second it takes
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from ..core.dmp import Dmp
from ..robot.model import load_robot_for_model
from ..runtime import safety
from ..runtime.backends.action import ActionBackend
from ..runtime.backends.batch import BATCH_QUIET, BatchBackend
from ..runtime.backends.robot import ROBOT_TICK
from ..runtime.backends.topic import TopicBackend
from ..runtime.reference import ReferenceGenerator
from ..runtime.worker import Answers, Worker
from .common import (DESCRIPTION_TIMEOUT, IN_PARAMS, Param, ParameterError, PublisherWatch, declare_all,
                     margin_fraction, node_main, non_negative, now_s, one_of, positive, robot_argument,
                     subscribe_joint_states)
from .controller import TrajectoryMessages, action_type, controller_state_type, list_controllers
from .topics import (ANNOUNCE_QOS, BATCH_REQUEST, BATCH_RESULT, CONTROLLER_STATE, CONTROLLER_STATE_READER_QOS,
                     DEFAULT_CONTROLLER, DEFAULT_CONTROLLER_MANAGER, DESCRIPTION_TOPIC, FOLLOW_JOINT_TRAJECTORY,
                     JOINT_STATES, JOINT_TRAJECTORY, REQUEST_QOS, RESULT_QOS, ROLLOUT_REQUEST,
                     ROLLOUT_RESULT, ROLLOUT_WORKERS, SIM_QOS, TRAJECTORY_QOS, under)

ANNOUNCE_PERIOD = 0.5          # s between announcements on rollout/workers


class Generator(Node):
    NODE_NAME = "generator"
    PARAMETERS = (
        Param("model", "", "DMP model file (.yaml/.npz) from dmp-learning fit (required)"),
        Param("robot", "", "robot whose limits gate the references: wam7, an example-robot-data name, a .urdf or "
              ".xacro file; '': the URDF on robot_description (batch: <controller>/robot_description)"),
        Param("description_timeout", DESCRIPTION_TIMEOUT, "s to wait for robot_description when robot is ''",
              check=positive),
        Param("joints", [""], "joints the robot drives, the others locked at their neutral value (a URDF's "
              "gripper); ['']: the model's joints (all of them must be the robot's); the model is put in the "
              "robot's joint order"),
        Param("margin", safety.MARGIN, "fraction kept inside every limit of the gate",
              check=margin_fraction, apply=lambda node, v: node.set_limits(margin=v)),
        Param("acceleration_limit", safety.ACCELERATION_LIMIT, "rad/s^2 for each joint that joint_limits_file "
              "gives none (URDFs have none); 0: each joint needs its own", check=non_negative,
              apply=lambda node, v: node.set_limits(acceleration_limit=v)),
        Param("jerk_limit", safety.JERK_LIMIT, "rad/s^3 likewise, also bounding the acceleration steps at a "
              "reference's start and end; 0: each joint needs its own", check=non_negative,
              apply=lambda node, v: node.set_limits(jerk_limit=v)),
        Param("joint_limits_file", "", "YAML of ros2_control joint_limits (joint_limits: {<joint>: "
              "{has_velocity_limits: true, max_velocity: ..., max_acceleration, max_jerk, max_effort ...}}): per-joint "
              "limits, the tighter of it and the URDF used"),
        Param("workspace_frame", "", "frame whose position must stay in the workspace box ('': no box)"),
        Param("workspace_min", [0.0, 0.0, 0.0], "workspace box: lowest x, y, z (m, URDF base frame)"),
        Param("workspace_max", [0.0, 0.0, 0.0], "workspace box: highest x, y, z (m, URDF base frame)"),
        Param("interface", "batch", "batch (sim in batch mode) | action (FollowJointTrajectory) | topic "
              "(JointTrajectory)", check=one_of("batch", "action", "topic")),
        Param("controller", "", "batch: the sim's namespace ('': this node's); action/topic: the controller's "
              "name ('': joint_trajectory_controller)"),
        Param("joint_states", JOINT_STATES, "action/topic: the robot's sensor_msgs/JointState topic"),
        Param("approach_time", 2.0, "action/topic: s of the minimum-jerk move to each rollout's start",
              check=positive, apply=IN_PARAMS),
        Param("start_delay", 0.2, "action/topic: s between sending a rollout and its stamped start (the "
              "controller moves from its measured state to the first point in that time, which is gated)",
              check=positive, apply=IN_PARAMS),
        Param("settle_time", 0.1, "topic: s after a trajectory's end before it counts as done",
              check=non_negative, apply=IN_PARAMS),
        Param("settle_segment", 0.2, "action/topic: s of the segment that brings a rollout not ending at rest to "
              "rest (executed and gated, not scored)", check=positive,
              apply=IN_PARAMS),
        Param("path_tolerance", 0.0, "action: rad off the path that aborts a rollout, set in every goal (0: the "
              "controller's own)", check=non_negative, apply=IN_PARAMS),
        Param("goal_tolerance", 0.05, "action/topic: rad from the last point the arm must end within, set in every "
              "goal (0: the controller's own)", check=non_negative,
              apply=IN_PARAMS),
        Param("goal_time_tolerance", 1.0, "action: s after the last point's time to get within goal_tolerance, set "
              "in every goal (0: the controller's own)", check=non_negative,
              apply=IN_PARAMS),
        Param("state_timeout", 0.1, "action/topic: joint states older than this (s) are stale: no goal is sent on "
              "them", check=positive, apply=IN_PARAMS),
        Param("start_tolerance", 0.01, "action/topic: rad the arm may be from a rollout's first point when it "
              "starts", check=positive, apply=IN_PARAMS),
        Param("rest_velocity", 0.01, "action/topic: rad/s below which every joint must be before a goal is sent "
              "(the arm at rest)", check=positive, apply=IN_PARAMS),
        Param("controller_manager", DEFAULT_CONTROLLER_MANAGER, "action/topic: the controller_manager whose "
              "list_controllers says whether the controller is active ('': not checked)"),
        Param("busy_timeout", 10.0, "action: s to wait while another client's goal runs on the controller before "
              "failing the rollout (it is never preempted)", check=positive,
              apply=IN_PARAMS),
    )
    INTERFACES = (
        "rollout/request (sub), rollout/result, rollout/workers (std_msgs/Float64MultiArray): the learner",
        "batch:  <controller>/batch/request, <controller>/batch/result: the sim in batch mode",
        "action: <controller>/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory)",
        "topic:  <controller>/joint_trajectory (trajectory_msgs/JointTrajectory)",
        "action/topic: <joint_states> (sensor_msgs/JointState, best-effort: hears any publisher)",
        "robot '': robot_description (std_msgs/String, transient-local; batch: <controller>/robot_description)",
        "action: <controller>/follow_joint_trajectory/_action/status (goals of other clients)",
        "topic:  <controller>/controller_state (control_msgs/msg/JointTrajectoryControllerState)",
        "action/topic: <controller_manager>/list_controllers (controller_manager_msgs/srv/ListControllers)",
    )

    def __init__(self):
        super().__init__("generator")
        p = declare_all(self)
        self.interface = p.interface
        dmp = self._make_generator(p)
        self.joints = list(self.robot.joint_names)
        self.id = uuid.uuid4().hex[:12]                    # this process's worker id
        self.results = self.create_publisher(Float64MultiArray, ROLLOUT_RESULT, RESULT_QOS)
        self.announcer = self.create_publisher(Float64MultiArray, ROLLOUT_WORKERS, ANNOUNCE_QOS)
        self.answers = Answers(self.id, self.joints, self.results, self.get_logger())
        self.backend = self._connect_sim(p) if self.interface == "batch" else self._connect_controller(p)
        self.worker = Worker(self.gen, self.answers, self.backend, self.get_logger())
        self.create_subscription(Float64MultiArray, ROLLOUT_REQUEST, self.worker.on_request, REQUEST_QOS, raw=True)
        self.create_timer(ANNOUNCE_PERIOD, self.announce)
        self.done, self.exit_code = False, 0
        note = f"; {self.gen.start_note}" if getattr(self.gen, "start_note", None) else ""
        self.get_logger().info(f"worker {self.id} for {self.robot_label}: {dmp.n_dof} joints x {dmp.n_basis} "
                               f"kernels, {dmp.duration:.1f} s, margin {p.margin:g}, {self.interface} -> "
                               f"{self.backend.target}{note}")
        self.get_logger().info(f"safety gate: {self.gen.limits.describe()}")

    # ------------------------------------------------------------------------------------------- start-up
    def _make_generator(self, p):
        """The robot and the safety-gated reference generator of the model (put in the robot's joint order);
        returns the reordered model."""
        if not p.model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        topic = under(p.controller, DESCRIPTION_TOPIC) if p.interface == "batch" else DESCRIPTION_TOPIC
        robot, self.robot_label = robot_argument(self, p.robot, topic, p.description_timeout)
        try:
            dmp = Dmp.load(p.model)
            self.robot = load_robot_for_model(robot, dmp.joint_names, joints=[j for j in p.joints if j])
            dmp = dmp.reordered(self.robot.joint_names)           # the robot's order, whatever the model file's
        except ValueError as exc:
            raise ParameterError(f"model/robot/joints: {exc}") from exc
        try:
            self.joint_limits = (safety.load_joint_limits(p.joint_limits_file, self.robot.joint_names)
                                 if p.joint_limits_file else None)
            self.gen = ReferenceGenerator(dmp, self.limits())
        except ValueError as exc:
            raise ParameterError(f"safety gate: {exc}") from exc
        return dmp

    def limits(self, **changed):
        """The gate's limits from the parameters, with ``changed`` values (a run-time change) in place."""
        p = {**vars(self.params), **changed}
        box = (safety.Workspace.of(p["workspace_frame"], p["workspace_min"], p["workspace_max"])
               if p["workspace_frame"] else None)
        return safety.Limits.from_robot(self.robot, p["acceleration_limit"], p["margin"], p["jerk_limit"],
                                        self.joint_limits, box)

    def set_limits(self, **changed):
        self.gen.limits = self.limits(**changed)

    def _connect_sim(self, p):
        """interface batch: the sim's batch/request and batch/result in the namespace ``controller``."""
        target = under(p.controller, BATCH_REQUEST)
        self.to_sim = self.create_publisher(Float64MultiArray, target, SIM_QOS)
        backend = BatchBackend(self.joints, self.answers, self.to_sim, lambda: self.from_sim.get_publisher_count(),
                               target, self.get_logger(),
                               lambda callback: self.create_timer(BATCH_QUIET, callback, autostart=False))
        self.from_sim = self.create_subscription(Float64MultiArray, under(p.controller, BATCH_RESULT),
                                                 backend.on_result, SIM_QOS, raw=True)
        return backend

    def _connect_controller(self, p):
        """interface action or topic: the controller named ``controller``, the robot's joint states and the
        controller_manager that says whether the controller is active."""
        name = p.controller.rstrip("/") or DEFAULT_CONTROLLER
        controller = name.rsplit("/", 1)[-1]
        manager = list_controllers(self, p.controller_manager, controller)
        if self.interface == "action":
            FollowJointTrajectory = action_type()
            from action_msgs.msg import GoalStatusArray
            from rclpy.action import ActionClient
            from rclpy.qos import qos_profile_action_status_default
            target = f"{name}/{FOLLOW_JOINT_TRAJECTORY}"
            msgs = TrajectoryMessages(self, self.joints, FollowJointTrajectory.Goal, lambda: (
                self.params.path_tolerance, self.params.goal_tolerance, self.params.goal_time_tolerance))
            client = ActionClient(self, FollowJointTrajectory, target)
            backend = ActionBackend(*self._robot(p, controller, msgs), client=client, target=target, **manager)
            self.create_subscription(GoalStatusArray, f"{target}/_action/status", backend.on_goal_status,
                                     qos_profile_action_status_default)
        else:
            JointTrajectoryControllerState = controller_state_type()
            target, state_topic = f"{name}/{JOINT_TRAJECTORY}", f"{name}/{CONTROLLER_STATE}"
            publisher = self.create_publisher(JointTrajectory, target, TRAJECTORY_QOS)
            backend = TopicBackend(*self._robot(p, controller, TrajectoryMessages(self, self.joints)),
                                   publisher=publisher, target=target, state_topic=state_topic,
                                   state_publishers=lambda: self.state_sub.get_publisher_count(), **manager)
            self.state_sub = self.create_subscription(JointTrajectoryControllerState, state_topic,
                                                      backend.on_controller_state, CONTROLLER_STATE_READER_QOS)
        subscribe_joint_states(self, p.joint_states, backend.on_state)
        self.create_timer(ROBOT_TICK, backend.tick)
        return backend

    def _robot(self, p, controller, msgs):
        """What both robot backends are built on (runtime/backends/robot.py)."""
        return (self.gen, self.joints, self.answers, self.params, self.now, self.get_logger(), msgs, p.joint_states,
                PublisherWatch(self, p.joint_states), controller)

    def now(self):
        return now_s(self)

    # --------------------------------------------------------------------------------------------- callbacks
    def announce(self):
        self.announcer.publish(self.worker.announcement(self.get_fully_qualified_name()))
        self.answers.flush()

    def close(self):
        backend = getattr(self, "backend", None)
        stopping = backend.stop() if backend is not None else None
        if stopping is not None:
            rid, future = stopping
            if future is not None and self.executor is not None:
                self.executor.spin_until_future_complete(future, timeout_sec=2.0)
            self.get_logger().warning(f"stopping with rollout {rid} under way: {backend.stopped(future)}")
        self.get_logger().info(f"generator stopping; {self.gen.refused} reference(s) refused")


def main(args=None):
    return node_main(Generator, args)
