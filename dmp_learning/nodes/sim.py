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

Each mode is a class of its own module over ROS-free runtime code: :class:`~.sim_modes.batch.BatchMode`
(:mod:`dmp_learning.runtime.batch`), :class:`~.sim_modes.controller.ControllerMode`
(:class:`dmp_learning.runtime.twin.ControllerTwin`) and :class:`~.sim_modes.teach.TeachMode`
(:class:`dmp_learning.runtime.demonstration.Demonstration`); only the running mode's module is imported.

All names are relative, so ``--ros-args -r __ns:=/worker1`` runs a namespaced worker.  Gains, rates and the
model mismatch are parameters (``config/sim.yaml``).
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..robot.model import load_robot
from ..robot.simulator import ComputedTorqueSim
from ..runtime.jtc import STOPPED_VELOCITY
from .common import (DESCRIPTION_TIMEOUT, Param, ParameterError, declare_all,
                     named_check, node_main, non_negative, now_s, one_of, positive, robot_argument, stamp_msg)
from .topics import (DEFAULT_CONTROLLER, DEFAULT_CONTROLLER_MANAGER, DESCRIPTION_TOPIC, JOINT_STATES, SIM_STATE_QOS,
                     description_qos)


def _up_to_1(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
        raise ValueError(f"{name} must be a number in (0, 1], got {value!r}")
    return float(value)


_fraction_up_to_1 = named_check(_up_to_1, "in (0, 1]")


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
        Param("stopped_velocity_tolerance", STOPPED_VELOCITY, "realtime mode: rad/s every joint must be below "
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
        self._make_simulator(p)
        start = self._set_initial_state(p)
        self.done, self.exit_code = False, 0
        self.state_pub = self.create_publisher(JointState, JOINT_STATES, SIM_STATE_QOS)
        # one of them runs the mode; the modules of the others are not imported
        self.batch = self.controller = self.teacher = None
        if self.mode == "batch":
            from .sim_modes.batch import BatchMode
            self.batch = running = BatchMode(self)
        elif self.mode == "realtime":
            from .sim_modes.controller import ControllerMode
            self.controller = running = ControllerMode(self, p)
        else:
            from .sim_modes.teach import TeachMode
            self.teacher = running = TeachMode(self, p)
        self.get_logger().info(f"{self.robot_label} simulator in {self.mode} mode, {p.rate:g} Hz control"
                               f"{running.offered}; starts at {start}")
        if self.robot.locked:
            self.get_logger().info(f"joints locked: {', '.join(f'{j} = {v}' for j, v in self.robot.locked.items())}")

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

    def now(self):
        return now_s(self)

    # run-time parameter changes (validated by declare_all first); the controller's only in realtime mode
    def set_kp(self, value):
        self.sim.kp = np.full(self.robot.nv, value)

    def set_kd(self, value):
        self.sim.kd = np.full(self.robot.nv, value)

    def _tolerance(self, **change):
        if self.controller is not None:
            self.controller.twin.set_tolerances(**change)

    def set_stopped_velocity(self, value):
        self._tolerance(goal_velocity=np.full(self.robot.nv, value))

    def set_speed_scaling(self, value):
        if self.controller is not None:
            self.controller.twin.speed_scaling = value

    def set_active(self, value):
        if self.controller is not None:
            self.controller.twin.switch(self.controller.twin.name, bool(value))

    def set_path_tolerance(self, value):
        self._tolerance(path=np.full(self.robot.nv, value))

    def set_goal_tolerance(self, value):
        self._tolerance(goal=np.full(self.robot.nv, value))

    def set_goal_time(self, value):
        self._tolerance(goal_time=value)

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
