"""``generator``: a rollout worker. It turns DMP weight sets into safety-gated joint references, executes them
on one robot or simulator, and answers the learner with what was commanded and what was executed.

Learner side (relative names, shared by the learner and every generator):

``rollout/workers``  each generator announces itself twice a second (kind=worker, id = a fresh id per start
                     of the process, its node name, whether its robot is ready); the learner uses the workers
                     it hears and addresses each request to one id.
``rollout/request``  kind=rollout_request addressed to this generator's id: the DMP weights (``theta[,
                     theta_e]``).  A request id is executed at most once; one addressed to another id (for
                     example to this generator's previous process) is ignored.  ``last=1`` says that no other
                     request follows it for now (the learner marks each worker's last one of a burst).
``rollout/result``   kind=rollout_result with the request's id: ``status=accepted`` at once, then ``ok`` with
                     the executed ``t, q, qd, qdd, effort`` and the commanded ``q_cmd, qd_cmd, qdd_cmd``, or
                     ``refused`` (safety gate) / ``failed`` / ``lost`` with the reason, or ``paused``: not
                     executed because the robot's controller is not active (the learner sends it again later,
                     at no cost to the rollout's tries).
``rollout/request``  also kind=rollout_cancel with a request's id: the learner stopped; its goal is canceled.

Robot side, by ``interface``:

``batch``   the simulator ``sim`` in batch mode, faster than real time: ``<controller>/batch/request`` and
            ``<controller>/batch/result`` (``controller`` is the sim's namespace).  The references of
            requests that arrive together (sent at once after a request marked ``last=1``, else once
            ``BATCH_QUIET`` s pass without a new request) go to the sim as one request, which it simulates as
            one batch; the learner's ``max_in_flight`` sets how many a worker holds.
``action``  a ros2_control joint_trajectory_controller (or ``sim`` in realtime mode): the whole reference as a
            ``control_msgs/action/FollowJointTrajectory`` goal to ``<controller>/follow_joint_trajectory``.
``topic``   the same controller through ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory);
            the controller answers nothing there (it drops an invalid message, and ignores the topic while
            inactive), so execution is confirmed from its ``<controller>/controller_state``.

On a robot (action or topic), as ros2_control's controller means its interface:

* Goals a default-configured controller accepts: the last point at rest (a rollout that does not end at rest
  gets a settle segment of ``settle_segment`` s bringing it to rest: executed and gated, not scored; see
  :func:`dmp_learning.runtime.jtc.at_rest`); ``path_tolerance``, ``goal_tolerance`` and
  ``goal_time_tolerance`` set in every goal.
* Before each rollout a minimum-jerk move from where the arm is to the reference's start over
  ``approach_time``, gated like the rollout.  Before the approach and before the rollout the measured state is
  checked: joint states newer than ``state_timeout``, every joint slower than ``rest_velocity``, and before the
  rollout within ``start_tolerance`` of its first point.  The rollout is stamped to start ``start_delay`` s
  ahead; what the controller plays before it (from its measured state to the first point) is gated too: for
  half that time before the goal is sent, and for the time left until the stamped start once it is accepted
  (a goal accepted too late for that is canceled).
* A result counts as success only if the goal SUCCEEDED with error code 0; a rejected, canceled or aborted goal
  fails the rollout with the controller's status, code and text.  The action feedback (``desired`` at the
  controller's stamps) must show the trajectory played on its own times; a speed-scaled execution fails the
  rollout with that reason rather than being paired with the wrong reference times.
* The executed trajectory is rebuilt from the ``joint_states`` stamped within the reference (matched by joint
  name, other joints ignored; best-effort QoS, which hears reliable and best-effort publishers alike).
* ``controller_manager``'s ``list_controllers`` is polled: while the controller is not active (an e-stop, a
  deactivation) the worker pauses with a log line, takes no rollout (those it holds go back to the learner as
  ``paused``) and resumes when it is active again.  A goal of another client running on the controller is never
  preempted: the worker waits up to ``busy_timeout`` s, then fails the rollout with the reason.
* SIGINT/SIGTERM cancel the goal under way (the controller then holds the arm where it is).

Robot: ``robot`` names it (``wam7``, an example-robot-data name, a ``.urdf`` or ``.xacro`` file); left empty,
the URDF comes from ``robot_description`` (std_msgs/String, reliable + transient-local, as robot_state_publisher
publishes it; interface batch: ``<controller>/robot_description``, which the sim publishes), waited for up to
``description_timeout`` s.

Safety gate (:mod:`dmp_learning.runtime.safety`): position, velocity and effort limits from the URDF, per-joint
limits from a ros2_control ``joint_limits`` file (``joint_limits_file``), ``acceleration_limit`` and
``jerk_limit`` for joints the file gives none, torques by inverse dynamics, and an optional workspace box for
one frame (``workspace_frame``, ``workspace_min``, ``workspace_max``).  A joint without a limit stops the node at
start with the reason.

Joints: the robot keeps exactly the model's joints (``joints: ['']``; the URDF's other joints, e.g. a
gripper's, are locked) or those of the ``joints`` parameter, in the URDF's order; the model is reordered to it
(``Dmp.reordered``), so a model file may list its joints in any order.  The learner does the same, so the
weights it sends are laid out in the robot's order too.
"""
from __future__ import annotations

import time
import uuid
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..core.dmp import Dmp
from ..robot.model import load_robot_for_model
from ..runtime import jtc, safety, wire
from ..runtime.reference import ReferenceGenerator
from ..runtime.streaming import StateBuffer, executed_on_reference_grid
from .common import (DESCRIPTION_TIMEOUT, DESCRIPTION_TOPIC, SETS_ATTRIBUTE, Param, ParameterError, PublisherWatch,
                     declare_all, duration_msg, margin_fraction, node_main, non_negative, now_s, one_of, positive,
                     robot_argument, set_tolerances, stamp_msg, subscribe_joint_states)

ANNOUNCE_PERIOD = 0.5          # s between announcements on rollout/workers
SIM_COLUMNS = ["t", "q", "qd", "qdd", "effort"]   # a batch sim's result, the first columns of the answer
BATCH_QUIET = 0.003            # s without a new request after which the waiting references go to the sim together
RESULT_MARGIN = 10.0           # s past a trajectory's end before an unanswered goal counts as lost
ROBOT_TICK = 0.02              # s between steps of a robot rollout (light on the executor, which also takes the states)
LEAD_IN_MARGIN = 0.02          # s: an update period or two from a goal's acceptance to the controller's first sample
STATE_WAIT = 3.0               # s a rollout waits for fresh joint states, the arm at rest or at its start
VERDICT_WAIT = 2.0             # s a failed goal waits for the controller's state (paused or failed?)
# s a finished rollout waits for the joint states up to its end: they come on another DDS reader than the
# controller's answer, and on a loaded machine the last ones arrive after it
STATE_MARGIN = 5.0
# reliable and volatile (never replayed to a restarted node), and keep-all: a burst of answers (every rollout of
# an update accepted and refused at once) is held until the reader has it, never overwritten
REQUEST_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
RESULT_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
ANNOUNCE_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# the sim's batch topics: reliable, volatile and keep-all (a batch's results arrive together, several MB each)
SIM_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)


@dataclass
class RobotRollout:
    """A rollout on a robot: the approach to its start, then the reference itself, each sent as one
    trajectory (``phase`` says which is under way)."""

    id: str
    ref: object                             # the reference (what the task scores)
    cmd: object = None                      # jtc.Commanded: the reference brought to rest (what is sent)
    phase: str = "start"                    # start | approach | ready | rollout | verdict
    since: float = 0.0                      # node-clock time the phase began
    t0: float = 0.0                         # node-clock time the current trajectory starts at
    duration: float = 0.0                   # its length (s)
    sent: float = 0.0                       # node-clock time it was sent
    deadline: float = 0.0                   # after this the controller's answer counts as lost
    spline: object = None                   # what the controller plays from t0 (rollout phase)
    feedback: list = field(default_factory=list)   # (controller stamp, desired q) of the action feedback
    goal: object = None                     # action: the future of the goal handle
    handle: object = None                   # action: the accepted goal's handle
    result: object = None                   # action: the future of its result
    pending: str = ""                       # verdict phase: the failure, until the controller's state is known
    poll: int = 0                           # verdict phase: controller_manager answers seen before it
    waiting: str = ""                       # why it waits (logged once)
    lead_from: tuple = None                 # rollout: (q, qd) measured when it was sent
    ended: object = None                    # node-clock time the controller said the rollout was over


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
        Param("joint_states", "joint_states", "action/topic: the robot's sensor_msgs/JointState topic"),
        Param("approach_time", 2.0, "action/topic: s of the minimum-jerk move to each rollout's start",
              check=positive, apply=SETS_ATTRIBUTE),
        Param("start_delay", 0.2, "action/topic: s between sending a rollout and its stamped start (the "
              "controller moves from its measured state to the first point in that time, which is gated)",
              check=positive, apply=SETS_ATTRIBUTE),
        Param("settle_time", 0.1, "topic: s after a trajectory's end before it counts as done",
              check=non_negative, apply=SETS_ATTRIBUTE),
        Param("settle_segment", 0.2, "action/topic: s of the segment that brings a rollout not ending at rest to "
              "rest (executed and gated, not scored)", check=positive,
              apply=SETS_ATTRIBUTE),
        Param("path_tolerance", 0.0, "action: rad off the path that aborts a rollout, set in every goal (0: the "
              "controller's own)", check=non_negative, apply=SETS_ATTRIBUTE),
        Param("goal_tolerance", 0.05, "action/topic: rad from the last point the arm must end within, set in every "
              "goal (0: the controller's own)", check=non_negative,
              apply=SETS_ATTRIBUTE),
        Param("goal_time_tolerance", 1.0, "action: s after the last point's time to get within goal_tolerance, set "
              "in every goal (0: the controller's own)", check=non_negative,
              apply=SETS_ATTRIBUTE),
        Param("state_timeout", 0.1, "action/topic: joint states older than this (s) are stale: no goal is sent on "
              "them", check=positive, apply=SETS_ATTRIBUTE),
        Param("start_tolerance", 0.01, "action/topic: rad the arm may be from a rollout's first point when it "
              "starts", check=positive, apply=SETS_ATTRIBUTE),
        Param("rest_velocity", 0.01, "action/topic: rad/s below which every joint must be before a goal is sent "
              "(the arm at rest)", check=positive, apply=SETS_ATTRIBUTE),
        Param("controller_manager", "controller_manager", "action/topic: the controller_manager whose "
              "list_controllers says whether the controller is active ('': not checked)"),
        Param("busy_timeout", 10.0, "action: s to wait while another client's goal runs on the controller before "
              "failing the rollout (it is never preempted)", check=positive,
              apply=SETS_ATTRIBUTE),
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
        self.approach_time, self.start_delay, self.settle_time = p.approach_time, p.start_delay, p.settle_time
        self.settle_segment, self.path_tolerance = p.settle_segment, p.path_tolerance
        self.goal_tolerance, self.goal_time_tolerance = p.goal_tolerance, p.goal_time_tolerance
        self.state_timeout, self.start_tolerance = p.state_timeout, p.start_tolerance
        self.rest_velocity = p.rest_velocity
        self.busy_timeout = p.busy_timeout
        dmp = self._make_generator(p)
        self.joints = list(self.robot.joint_names)
        self._connect_learner()
        if self.interface == "batch":
            self._connect_sim(p.controller)
        else:
            self._connect_controller(p.controller, p.joint_states, p.controller_manager)
        self.create_timer(ANNOUNCE_PERIOD, self.announce)
        self.done, self.exit_code = False, 0
        note = f"; {self.gen.start_note}" if getattr(self.gen, "start_note", None) else ""
        self.get_logger().info(f"worker {self.id} for {self.robot_label}: {dmp.n_dof} joints x {dmp.n_basis} "
                               f"kernels, {dmp.duration:.1f} s, margin {p.margin:g}, {self.interface} -> "
                               f"{self.target}{note}")
        self.get_logger().info(f"safety gate: {self.gen.limits.describe()}")

    # ------------------------------------------------------------------------------------------- start-up
    def _make_generator(self, p):
        """The robot and the safety-gated reference generator of the model (put in the robot's joint order);
        returns the reordered model."""
        if not p.model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        prefix = p.controller.rstrip("/") if p.interface == "batch" else ""
        robot, self.robot_label = robot_argument(self, p.robot, f"{prefix}/{DESCRIPTION_TOPIC}" if prefix
                                                 else DESCRIPTION_TOPIC, p.description_timeout)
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

    def _connect_learner(self):
        """This process's worker id and the learner's topics (rollout/request, rollout/result, rollout/workers)."""
        self.id = uuid.uuid4().hex[:12]
        self.seen = set()                                  # request ids this process has taken
        self.outbox = deque()                              # results waiting for the learner's subscription
        self.results = self.create_publisher(Float64MultiArray, "rollout/result", RESULT_QOS)
        self.announcer = self.create_publisher(Float64MultiArray, "rollout/workers", ANNOUNCE_QOS)
        self.create_subscription(Float64MultiArray, "rollout/request", self.on_request, REQUEST_QOS, raw=True)

    def _connect_sim(self, controller):
        """interface batch: the sim's batch/request and batch/result in the namespace ``controller``."""
        prefix = controller.rstrip("/")
        self.target = f"{prefix}/batch/request" if prefix else "batch/request"
        self.to_sim = self.create_publisher(Float64MultiArray, self.target, SIM_QOS)
        self.from_sim = self.create_subscription(Float64MultiArray, f"{prefix}/batch/result" if prefix
                                                 else "batch/result", self.on_sim_result, SIM_QOS, raw=True)
        self.in_sim = {}                               # request id -> reference sent to the sim (or about to be)
        self.commanded = {}                            # request id -> its q, qd, qdd side by side (N, 3 d), for
        #                                                the answer: stacked while the sim runs, not after
        self.to_batch, self.last_request = [], 0.0     # ids not yet sent; monotonic time of the newest
        # one shot, restarted by every request: fires once BATCH_QUIET s pass without a new one
        self.batch_timer = self.create_timer(BATCH_QUIET, self.send_batch, autostart=False)

    def _connect_controller(self, controller, states_topic, manager):
        """interface action or topic: the controller named ``controller``, the robot's joint states and the
        controller_manager that says whether the controller is active."""
        name = controller.rstrip("/") or "joint_trajectory_controller"
        self.controller_name = name.rsplit("/", 1)[-1]
        self.states = StateBuffer(self.joints)
        self.states_topic = states_topic
        subscribe_joint_states(self, states_topic, self.on_state)
        self.state_watch = PublisherWatch(self, states_topic)
        self.queue, self.current = deque(), None
        self.paused = None                                 # why the worker is paused, or None
        self.not_ready = ""                                # why the robot cannot take a rollout (logged once)
        if self.interface == "action":
            try:
                from control_msgs.action import FollowJointTrajectory
            except ImportError as exc:
                raise ParameterError("interface: action needs control_msgs (apt: ros-jazzy-control-msgs); "
                                     "use interface:=topic without it") from exc
            from action_msgs.msg import GoalStatusArray
            from rclpy.action import ActionClient
            from rclpy.qos import qos_profile_action_status_default
            self.action_type = FollowJointTrajectory
            self.target = f"{name}/follow_joint_trajectory"
            self.client = ActionClient(self, FollowJointTrajectory, self.target)
            self.own_goals = set()                         # uuids of the goals this node sent
            self.running_goals = {}                        # uuid -> status of the controller's goals not ended
            self.create_subscription(GoalStatusArray, f"{self.target}/_action/status", self.on_goal_status,
                                     qos_profile_action_status_default)
        else:
            try:
                from control_msgs.msg import JointTrajectoryControllerState
            except ImportError as exc:
                raise ParameterError("interface: topic confirms execution from the controller's controller_state "
                                     "(control_msgs/msg/JointTrajectoryControllerState), which this machine's "
                                     "control_msgs lacks: install the full control_msgs, or use interface:=action"
                                     ) from exc
            self.target = f"{name}/joint_trajectory"
            self.traj_pub = self.create_publisher(JointTrajectory, self.target, QoSProfile(depth=10))
            self.controller_state = StateBuffer(self.joints)     # the controller's reference, by its stamps
            self.state_topic = f"{name}/controller_state"
            self.state_sub = self.create_subscription(JointTrajectoryControllerState, self.state_topic,
                                                      self.on_controller_state, QoSProfile(depth=100))
        self._connect_manager(manager)
        self.create_timer(ROBOT_TICK, self.on_robot_tick)

    def _connect_manager(self, manager):
        """The controller_manager's list_controllers, polled every announcement (not checked without
        controller_manager_msgs or with ``controller_manager: ''``)."""
        self.manager, self.cm_client, self.cm_call, self.cm_answers = manager.rstrip("/"), None, None, 0
        self.cm_note = ""
        if not self.manager:
            self.cm_note = "controller_manager '': the controller's state is not checked"
            return
        try:
            from controller_manager_msgs.srv import ListControllers
        except ImportError:
            self.cm_note = (f"controller_manager_msgs is not installed: whether {self.controller_name} is active "
                            f"is not checked (goals it rejects fail their rollouts)")
            return
        self.list_type = ListControllers
        self.cm_client = self.create_client(ListControllers, f"{self.manager}/list_controllers")

    def now(self):
        return now_s(self)

    def stamp(self, seconds):
        return stamp_msg(self, seconds)

    # --------------------------------------------------------------------------------------- learner side
    def ready(self):
        """Whether the robot or simulator can take a rollout now."""
        if self.interface == "batch":
            return self.to_sim.get_subscription_count() > 0 and self.from_sim.get_publisher_count() > 0
        return not self.paused and not self._why_not_ready()

    def _why_not_ready(self):
        latest = self.states.latest
        if latest is None or self.now() - latest[0] > 1.0:
            return f"no joint_states on {self.states_topic} (matched by the names {self.joints})"
        if self.interface == "action":
            return "" if self.client.server_is_ready() else f"no action server {self.target}"
        if self.traj_pub.get_subscription_count() == 0:
            return f"no controller listens on {self.target}"
        if self.state_sub.get_publisher_count() == 0:
            return (f"no {self.state_topic} from the controller: its execution of a trajectory could not be "
                    f"confirmed, so the worker takes no rollout")
        return ""

    def announce(self):
        meta = {}
        if self.interface != "batch":
            self.state_watch.poll()
            self._poll_manager()
            why = self._why_not_ready()
            if why and why != self.not_ready:
                self.get_logger().warning(f"not ready: {why}", throttle_duration_sec=10.0)
            self.not_ready = why
            if self.paused:
                meta["paused"] = self.paused
        self.announcer.publish(wire.encode(wire.pack("worker", self.id, {}, self.joints,
                                                     name=self.get_fully_qualified_name(),
                                                     ready=int(self.ready()), interface=self.interface, **meta)))
        if self.interface == "batch" and self.in_sim and self.to_sim.get_subscription_count() == 0:
            for rid in list(self.in_sim):                   # the sim went away with these
                del self.in_sim[rid]
                self.commanded.pop(rid, None)
                self.answer(rid, "lost", f"simulator {self.target} went away")
        self.flush()

    def answer(self, rid, status, detail="", groups=None, **meta):
        packet = wire.pack("rollout_result", rid, groups or {}, self.joints, status=status, worker=self.id,
                           **({"detail": detail} if detail else {}), **meta)
        self.outbox.append(wire.encode(packet))
        if status not in ("ok", "accepted"):
            self.get_logger().warning(f"rollout {rid} {status}: {detail}")
        elif status == "ok":
            self.get_logger().info(f"rollout {rid} ok" + (f": {detail}" if detail else ""))
        self.flush()

    def flush(self):
        while self.outbox and self.results.get_subscription_count() > 0:
            self.results.publish(self.outbox.popleft())

    def on_request(self, msg):
        try:
            pkt = wire.decode(msg)
            if pkt.kind not in ("rollout_request", "rollout_cancel"):
                raise ValueError(f"expected kind=rollout_request or rollout_cancel, got {pkt.kind}")
        except ValueError as exc:
            self.get_logger().error(f"ignored a malformed rollout request: {exc}")
            return
        if pkt.meta.get("worker") != self.id:
            return                                          # for another worker, or for this one's previous life
        if pkt.kind == "rollout_cancel":
            self.cancel(pkt.id, "canceled by the learner")
            return
        if pkt.id in self.seen:
            self.answer(pkt.id, "accepted")                 # a resend: our first answer was lost
            return
        self.seen.add(pkt.id)
        self.answer(pkt.id, "accepted")
        try:
            theta = pkt.group("theta")
            theta_e = pkt.group("theta_e") if "theta_e" in pkt.columns else None
            ref = self.gen.reference(theta, theta_e)
        except (safety.Refused, ValueError) as exc:
            self.answer(pkt.id, "refused", str(exc))
            return
        if self.interface == "batch":
            if self.to_sim.get_subscription_count() == 0:
                self.answer(pkt.id, "lost", f"no simulator on {self.target}")
                return
            self.in_sim[pkt.id] = ref
            self.to_batch.append(pkt.id)
            self.last_request = time.monotonic()
            if pkt.meta.get("last") == "1":               # nothing else is coming: no need to wait and see
                self.send_batch(wait=False)
            else:
                self.batch_timer.reset()
        elif self.paused:
            self.answer(pkt.id, "paused", self.paused)
        else:
            self.queue.append(RobotRollout(pkt.id, ref))

    def send_executed(self, rid, ref, q, qd, qdd, effort, **meta):
        groups = {"t": ref.t, "q": q, "qd": qd, "qdd": qdd, "effort": effort, "q_cmd": ref.q, "qd_cmd": ref.qd,
                  "qdd_cmd": ref.qdd}
        self.answer(rid, "ok", groups=groups, **meta)

    # ------------------------------------------------------------------------------------------ batch sim
    def send_batch(self, wait=True):
        """Send the waiting references once no request has come for ``BATCH_QUIET`` s (at once without
        ``wait``): those of one time grid as one request (one batch in the sim)."""
        if wait and self.to_batch and time.monotonic() - self.last_request < BATCH_QUIET:
            return                                         # fired early (the node clock is not wall time)
        self.batch_timer.cancel()
        groups = {}
        for rid in self.to_batch:
            if rid in self.in_sim:                         # not given up meanwhile
                ref = self.in_sim[rid]
                # an id with a comma cannot share the ids list: it goes alone
                key = (ref.t.size, float(ref.t[-1])) if "," not in rid else rid
                groups.setdefault(key, []).append(rid)
        self.to_batch = []
        for ids in groups.values():
            items = [(rid, self.in_sim[rid].t, {"q": self.in_sim[rid].q, "qd": self.in_sim[rid].qd,
                                                "qdd": self.in_sim[rid].qdd}) for rid in ids]
            self.to_sim.publish(wire.encode(wire.pack_batch("trajectory_request", items, self.joints)))
            for rid in ids:
                ref = self.in_sim[rid]
                self.commanded[rid] = np.hstack([ref.q, ref.qd, ref.qdd])

    def on_sim_result(self, msg):
        try:
            pkt = wire.decode(msg)
        except ValueError as exc:
            self.get_logger().error(f"malformed result from {self.target}: {exc}")
            return
        ref = self.in_sim.pop(pkt.id, None)
        commanded = self.commanded.pop(pkt.id, None)
        if ref is None:
            return                                          # not ours, or already given up
        if pkt.meta.get("status") != "ok":
            self.answer(pkt.id, "failed", f"simulator: {pkt.meta.get('detail', 'error')}")
            return
        try:
            executed = [pkt.group(g) for g in ("q", "qd", "qdd", "effort")]
        except ValueError as exc:
            self.answer(pkt.id, "failed", f"unusable simulator result: {exc}")
            return
        meta = {k: pkt.meta[k] for k in ("compute_ms", "compute_cpu_ms", "saturated", "limit_hits", "batch")
                if k in pkt.meta}
        if (pkt.columns == SIM_COLUMNS and commanded is not None and len(pkt.data) == len(commanded)
                and np.array_equal(pkt.group("t"), ref.t)):
            # the sim's rows as they came, then the commanded columns: two block copies, not eight group copies
            d = len(self.joints)
            blocks = [(pkt.columns, pkt.widths, pkt.data), (("q_cmd", "qd_cmd", "qdd_cmd"), (d, d, d), commanded)]
            answer = wire.pack_blocks("rollout_result", pkt.id, blocks, self.joints, status="ok", worker=self.id,
                                      **meta)
            self.outbox.append(wire.encode(answer))
            self.flush()
            return
        self.send_executed(pkt.id, ref, *executed, **meta)

    # -------------------------------------------------------------------------------------- robot (JTC)
    def on_state(self, msg):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.add(stamp if stamp > 0 else self.now(), msg.name, msg.position, msg.velocity, msg.effort)

    def on_controller_state(self, msg):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.controller_state.add(stamp, msg.joint_names, msg.reference.positions)

    def on_goal_status(self, msg):
        self.running_goals = {bytes(s.goal_info.goal_id.uuid): s.status for s in msg.status_list
                              if s.status in jtc.RUNNING}

    def _poll_manager(self):
        """Ask the controller_manager for the controller's state (one call at a time); the answer may pause or
        resume the worker."""
        if self.cm_client is None:
            if self.cm_note:
                self.get_logger().info(self.cm_note)
                self.cm_note = ""
            return
        if self.cm_call is not None or not self.cm_client.service_is_ready():
            return
        self.cm_call = self.cm_client.call_async(self.list_type.Request())
        self.cm_call.add_done_callback(self.on_controllers)

    def on_controllers(self, future):
        self.cm_call = None
        try:
            listed = {c.name: c.state for c in future.result().controller}
        except Exception as exc:                            # the service went away mid-call
            self.get_logger().warning(f"{self.manager}/list_controllers failed: {exc}", throttle_duration_sec=10.0)
            return
        self.cm_answers += 1
        state = listed.get(self.controller_name)
        if state == "active":
            if self.paused:
                self.get_logger().info(f"controller {self.controller_name} is active again: resuming")
            self.paused = None
            return
        why = (f"controller {self.controller_name} is {state}" if state else
               f"controller {self.controller_name} is not loaded") + f" ({self.manager}/list_controllers)"
        if why != self.paused:
            self.get_logger().warning(f"{why}: pausing this worker; no rollout is taken until it is active again")
        self.paused = why
        while self.queue:                                   # not started: back to the learner, at no cost
            self.answer(self.queue.popleft().id, "paused", why)

    def on_robot_tick(self):
        now = self.now()
        if self.current is None and self.queue:
            if self.paused:
                while self.queue:
                    self.answer(self.queue.popleft().id, "paused", self.paused)
                return
            self.current = self.queue.popleft()
            self.current.phase, self.current.since = "start", now
        cur = self.current
        if cur is None:
            return
        if cur.phase in ("start", "ready"):
            if self.paused:                                 # nothing sent yet: back to the learner, unspent
                self._fail(self.paused, status="paused")
                return
            self._prepare(cur, now)
            return
        if cur.phase == "verdict":
            self._verdict(cur, now)
            return
        answered = self.interface == "action" and cur.result is not None and cur.result.done()
        if self.paused and not answered:
            # a deactivated controller may never answer the goal it held (in Jazzy's release its cancel is an
            # invalid transition of the goal's state): give the rollout back now
            self._stop_motion(cur)
            self._fail(f"{self.paused}; the goal under way ({cur.phase}) was abandoned", status="paused")
            return
        finished = self._finished(cur, now)
        if finished is None:
            return
        ok, detail = finished
        if not ok:
            self._goal_failed(cur, f"{cur.phase}: {detail}")
        elif cur.phase == "approach":
            cur.phase, cur.since = "ready", now
        else:
            cur.ended = now if cur.ended is None else cur.ended
            latest = self.states.latest
            if (latest is None or latest[0] < cur.t0 + float(cur.ref.t[-1])) and now - cur.ended < STATE_MARGIN:
                return                                      # the states up to the end are still on their way
            self._collect(cur)

    # ---- before a goal: the controller free, the arm at rest (and at the rollout's start)
    def _wait(self, cur, now, why, limit, status="failed"):
        """Keep ``cur`` waiting for ``why`` to clear; after ``limit`` s fail it with ``why``."""
        if now - cur.since > limit:
            self._fail(why, status=status)
            return
        if why != cur.waiting:
            self.get_logger().info(f"rollout {cur.id} waits: {why}", throttle_duration_sec=5.0)
        cur.waiting = why

    def _foreign_goal(self):
        """A goal of another client running on the controller, as a sentence, or ''."""
        if self.interface != "action":
            return ""
        foreign = [u for u, status in self.running_goals.items() if u not in self.own_goals]
        if not foreign:
            return ""
        status = jtc.STATUS_NAMES[self.running_goals[foreign[0]]]
        return (f"another client's goal ({uuid.UUID(bytes=foreign[0])}, {status}) runs on {self.target}; "
                f"it is not preempted")

    def _measured(self, now):
        """``(q, qd, why)``: the newest joint state and, if it cannot start a goal, why (stale, or moving)."""
        return self.states.start_state(now, self.state_timeout, self.rest_velocity, self.states_topic)

    def _prepare(self, cur, now):
        """Phase start (before the approach) or ready (after it): send the approach or the rollout once the
        controller is free and the measured state allows it."""
        busy = self._foreign_goal()
        if busy:
            self._wait(cur, now, busy, self.busy_timeout)
            return
        q, qd, why = self._measured(now)
        if why:
            self._wait(cur, now, why, STATE_WAIT, status="lost" if "moving" not in why else "failed")
            return
        gap = np.abs(q - cur.ref.q[0])
        j = int(np.argmax(gap))
        if gap[j] > self.start_tolerance:
            if cur.phase == "ready":
                self._wait(cur, now, f"after the approach {self.joints[j]} is {gap[j]:.4g} rad from the rollout's "
                                     f"start (start_tolerance {self.start_tolerance:g} rad)", STATE_WAIT)
                return
            try:
                approach = self.gen.approach(q, cur.ref.q[0], self.approach_time)
            except safety.Refused as exc:
                self._fail(f"approach: the move to the start is unsafe ({exc})", status="refused")
                return
            # on the topic nothing says when the controller starts a trajectory stamped "now": stamp it ahead,
            # so its controller_state can be checked against it
            self._send(cur, approach, now + self.start_delay if self.interface == "topic" else 0.0, "approach")
            return
        ref = cur.ref
        cur.cmd = jtc.at_rest(ref.t, ref.q, ref.qd, ref.qdd, self.settle_segment)
        try:
            safety.check(cur.cmd.t, cur.cmd.q, cur.cmd.qd, cur.cmd.qdd, self.gen.limits)
            for t, lq, lqd, lqdd in jtc.lead_in(q, qd, ref.q[0], self.start_delay / 2, self.gen.dmp.dt):
                safety.check(t, lq, lqd, lqdd, self.gen.limits)
        except safety.Refused as exc:
            self._fail(f"the settle segment or the controller's move to the first point is unsafe ({exc})",
                       status="refused")
            return
        cur.lead_from = (q, qd)
        self._send(cur, cur.cmd, now + self.start_delay, "rollout")

    # ---- goals
    def _trajectory(self, traj, start):
        msg = JointTrajectory()
        msg.header.stamp = self.stamp(start) if start > 0 else msg.header.stamp
        msg.joint_names = self.joints
        msg.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=qd.tolist(), accelerations=qdd.tolist(),
                                           time_from_start=duration_msg(t - traj.t[0]))
                      for t, q, qd, qdd in zip(traj.t, traj.q, traj.qd, traj.qdd)]
        return msg

    def _goal(self, traj):
        """A FollowJointTrajectory goal with this worker's tolerances set (0: the controller's own)."""
        return set_tolerances(self.action_type.Goal(trajectory=traj), self.joints, self.path_tolerance,
                              self.goal_tolerance, self.goal_time_tolerance)

    def _send(self, cur, traj, start, phase):
        now = self.now()
        cur.phase, cur.since, cur.sent, cur.waiting = phase, now, now, ""
        cur.t0 = start if start > 0 else now
        cur.duration = float(traj.t[-1] - traj.t[0])
        cur.deadline = cur.t0 + cur.duration + RESULT_MARGIN
        cur.feedback, cur.goal, cur.handle, cur.result = [], None, None, None
        cur.spline = jtc.Spline(jtc.Points(traj.t - traj.t[0], traj.q, traj.qd, traj.qdd), traj.q[0])
        msg = self._trajectory(traj, start)
        if self.interface == "topic":
            if self.traj_pub.get_subscription_count() == 0:
                self._fail(f"no controller listens on {self.target}", status="lost")
                return
            self.traj_pub.publish(msg)
            return
        if not self.client.server_is_ready():
            self._fail(f"no action server {self.target}", status="lost")
            return
        from unique_identifier_msgs.msg import UUID
        goal_id = uuid.uuid4().bytes
        self.own_goals.add(goal_id)
        cur.goal = self.client.send_goal_async(self._goal(msg),
                                               feedback_callback=lambda fb, c=cur: self.on_feedback(c, fb),
                                               goal_uuid=UUID(uuid=list(goal_id)))

    def on_feedback(self, cur, msg):
        fb = msg.feedback
        idx = [list(fb.joint_names).index(j) for j in self.joints] if set(self.joints) <= set(fb.joint_names) else None
        if idx is None or len(fb.desired.positions) != len(fb.joint_names):
            return
        stamp = fb.header.stamp.sec + 1e-9 * fb.header.stamp.nanosec
        cur.feedback.append((stamp, np.asarray(fb.desired.positions, dtype=float)[idx]))

    def _finished(self, cur, now):
        """``(ok, detail)`` once the current trajectory has ended, else None."""
        if self.interface == "topic":
            if now < cur.t0 + cur.duration + self.settle_time:
                return None
            return self._confirmed(cur)
        if cur.result is None:
            if not cur.goal.done():
                return (False, f"no answer to the goal from {self.target}") if now > cur.sent + RESULT_MARGIN else None
            handle = cur.goal.result()
            if not handle.accepted:
                return False, f"goal rejected by {self.target} (the controller's log says why)"
            cur.handle, cur.result = handle, handle.get_result_async()
            if cur.phase == "rollout":
                why = self._lead_in_refused(cur, now)
                if why:
                    handle.cancel_goal_async()
                    return False, f"{why}; canceled"
        if not cur.result.done():
            # a controller that plays slower than the trajectory's times still reports progress: wait for it
            progressing = cur.feedback and now - self._feedback_age(cur) < 1.0
            if now > cur.deadline and not progressing:
                cur.handle.cancel_goal_async()
                return False, f"no result from {self.target} {RESULT_MARGIN:g} s after the end; canceled"
            return None
        res = cur.result.result()
        return jtc.result_outcome(res.status, res.result.error_code, res.result.error_string)

    def _lead_in_refused(self, cur, now):
        """Once the rollout's goal is accepted: the controller starts its move to the first point at its next
        update and must reach the point at the stamped start, so that move lasts at least until then from now.
        Why it cannot be allowed (it would be faster than the gate allows, or the start has passed), or ''."""
        left = cur.t0 - now - LEAD_IN_MARGIN
        if left <= 0:
            return (f"the goal was accepted {now - cur.sent:.3f} s after it was sent, too close to its stamped "
                    f"start ({self.start_delay:g} s after sending): the controller would jump to the first point")
        try:
            for t, q, qd, qdd in jtc.lead_in(cur.lead_from[0], cur.lead_from[1], cur.ref.q[0], left, self.gen.dmp.dt):
                safety.check(t, q, qd, qdd, self.gen.limits)
        except safety.Refused as exc:
            return (f"the goal was accepted {now - cur.sent:.3f} s after it was sent: the controller's move to the "
                    f"first point in the {left:.3f} s left is unsafe ({exc})")
        return ""

    def _feedback_age(self, cur):
        return cur.feedback[-1][0] if cur.feedback else -np.inf

    def _confirmed(self, cur):
        """topic: ``(ok, detail)`` from the controller's controller_state over the trajectory: it must have
        followed our trajectory, on its times, to the end."""
        t, ref, _, _ = self.controller_state.window(cur.t0, cur.t0 + cur.duration)
        inside = (t >= 0) & (t <= cur.duration) if t.size else t.astype(bool)
        if not inside.any() or t[-1] < cur.duration - 0.05:
            return False, (f"{self.state_topic} did not report the controller following the trajectory to its end "
                           f"(inactive, or it dropped the message as invalid: its log says why)")
        why = jtc.time_base_mismatch(cur.spline, t[inside], ref[inside])
        if why:
            return False, f"the controller did not play what was sent: {why}"
        if self.goal_tolerance > 0 and self.states.latest is not None:
            gap = np.abs(self.states.latest[1] - cur.spline.q_end)
            j = int(np.argmax(gap))
            if gap[j] > self.goal_tolerance:
                return False, (f"{self.joints[j]} ended {gap[j]:.4g} rad from the last point (goal_tolerance "
                               f"{self.goal_tolerance:g} rad)")
        return True, ""

    # ---- after a goal
    def _goal_failed(self, cur, detail):
        """A goal failed: before the rollout is failed, ask whether the controller is still active (if not, the
        worker pauses and the rollout goes back to the learner unspent)."""
        if self.cm_client is None or not self.cm_client.service_is_ready():
            self._fail(detail)
            return
        cur.phase, cur.since, cur.pending, cur.poll = "verdict", self.now(), detail, self.cm_answers
        if self.cm_call is not None:
            cur.poll += 1                                  # the call under way may predate the failure
        self._poll_manager()

    def _verdict(self, cur, now):
        if self.cm_answers <= cur.poll and now - cur.since < VERDICT_WAIT:
            return
        if self.paused:
            self._fail(f"{self.paused}; {cur.pending}", status="paused")
        else:
            self._fail(cur.pending)

    def _collect(self, cur):
        ref = cur.ref
        self.current = None
        if self.interface == "action":
            times = np.array([s for s, _ in cur.feedback]) - cur.t0
            keep = (times >= 0) & (times <= cur.duration)
            why = jtc.time_base_mismatch(cur.spline, times[keep], np.array([d for _, d in cur.feedback])[keep]
                                         if keep.any() else np.zeros((0, len(self.joints))))
            if why:
                self.answer(cur.id, "failed", f"rollout: {why}")
                return
        t, q, qd, eff = self.states.window(cur.t0, cur.t0 + float(ref.t[-1] - ref.t[0]))
        try:
            q, qd, qdd, eff = executed_on_reference_grid(t, q, qd, eff, ref.t - ref.t[0])
        except ValueError as exc:
            self.answer(cur.id, "failed", f"joint_states on {self.states_topic}: {exc}")
            return
        settle = f"settle segment {cur.cmd.settle:.2f} s (not scored)" if cur.cmd.settle > 0 else ""
        self.send_executed(cur.id, ref, q, qd, qdd, eff, detail=settle)

    def _fail(self, detail, status="failed"):
        cur, self.current = self.current, None
        self.answer(cur.id, status, detail)

    def cancel(self, rid, why):
        """Cancel rollout ``rid`` (the goal under way, or one waiting in the queue): the arm holds."""
        if self.interface == "batch":
            return
        for waiting in list(self.queue):
            if waiting.id == rid:
                self.queue.remove(waiting)
                self.answer(rid, "failed", why)
        cur = self.current
        if cur is not None and cur.id == rid:
            self._stop_motion(cur)
            self._fail(why)

    def _stop_motion(self, cur):
        """Cancel the goal under way (action), or command a hold where the arm is (topic); returns the cancel's
        future (action) or None."""
        if self.interface == "action":
            if cur.handle is not None and cur.result is not None and not cur.result.done():
                return cur.handle.cancel_goal_async()
            if cur.goal is not None and not cur.goal.done():           # not answered yet: cancel once accepted
                cur.goal.add_done_callback(lambda f: f.result().cancel_goal_async() if f.result().accepted else None)
            return None
        if cur.phase in ("approach", "rollout") and self.states.latest is not None:
            hold = JointTrajectory(joint_names=self.joints, points=[JointTrajectoryPoint(
                positions=self.states.latest[1].tolist(), time_from_start=duration_msg(0.0))])
            self.traj_pub.publish(hold)
        return None

    def close(self):
        cur = getattr(self, "current", None)
        if cur is not None and cur.phase in ("approach", "rollout", "verdict"):
            future = self._stop_motion(cur)
            if future is not None and self.executor is not None:
                self.executor.spin_until_future_complete(future, timeout_sec=2.0)
            self.get_logger().warning(f"stopping with rollout {cur.id} under way: "
                                      + ("goal canceled, the arm holds" if future is not None and future.done()
                                         else "hold commanded" if self.interface == "topic" else
                                         "cancel requested"))
        self.get_logger().info(f"generator stopping; {self.gen.refused} reference(s) refused")


def main(args=None):
    return node_main(Generator, args)
