"""``generator``: a rollout worker. It turns DMP weight sets into safety-gated joint references, executes them
on one robot or simulator, and answers the learner with what was commanded and what was executed.

Learner side (relative names, shared by the learner and every generator):

``rollout/workers``  each generator announces itself twice a second (kind=worker, id = a fresh id per start
                     of the process, its node name, whether its robot is ready); the learner uses the workers
                     it hears and addresses each request to one id.
``rollout/request``  kind=rollout_request addressed to this generator's id: the DMP weights (``theta[,
                     theta_e]``).  A request id is executed at most once; one addressed to another id (for
                     example to this generator's previous process) is ignored.
``rollout/result``   kind=rollout_result with the request's id: ``status=accepted`` at once, then ``ok`` with
                     the executed ``t, q, qd, qdd, effort`` and the commanded ``q_cmd, qd_cmd, qdd_cmd``, or
                     ``refused`` (safety gate) / ``failed`` / ``lost`` with the reason.

Robot side, by ``interface``:

``batch``   the simulator ``sim`` in batch mode, faster than real time: ``<controller>/batch/request`` and
            ``<controller>/batch/result`` (``controller`` is the sim's namespace).  The references of
            requests that arrive together (sent once ``BATCH_QUIET`` s pass without a new request) go to the
            sim as one request, which it simulates as one batch; the learner's ``max_in_flight`` sets how
            many a worker holds.
``action``  a ros2_control joint_trajectory_controller (or ``sim`` in realtime mode): the whole reference as a
            ``control_msgs/action/FollowJointTrajectory`` goal to ``<controller>/follow_joint_trajectory``.
``topic``   the same controller through ``<controller>/joint_trajectory`` (trajectory_msgs/JointTrajectory),
            for machines without control_msgs.
On a robot (action or topic) each rollout is preceded by a minimum-jerk move from where the arm is to the
reference's start over ``approach_time``, checked by the same safety gate and sent the same way.  The
rollout itself is stamped to start ``start_delay`` s ahead, and the executed trajectory is rebuilt from the
``joint_states`` stamped within it (matched by joint name, other joints ignored; best-effort QoS, which
hears reliable and best-effort publishers alike).  A rejected or aborted goal, a tolerance violation or no
joint states fail the rollout with that reason.  A robot always starts from rest.

Joints: the robot keeps exactly the model's joints (``joints: ['']``; the URDF's other joints, e.g. a
gripper's, are locked) or those of the ``joints`` parameter, in the URDF's order; the model is reordered to it
(``Dmp.reordered``), so a model file may list its joints in any order.  The learner does the same, so the
weights it sends are laid out in the robot's order too.
"""
from __future__ import annotations

import time
import uuid
from collections import deque
from dataclasses import dataclass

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
from .common import (Param, ParameterError, PublisherWatch, declare_all, duration_msg, node_main, non_negative,
                     now_s, one_of, positive, stamp_msg, subscribe_joint_states)

ANNOUNCE_PERIOD = 0.5          # s between announcements on rollout/workers
BATCH_QUIET = 0.003            # s without a new request after which the waiting references go to the sim together
RESULT_MARGIN = 10.0           # s past a trajectory's end before an unanswered goal counts as lost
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


def _fraction(value):
    if not 0 <= float(value) < 0.5:
        raise ValueError(f"expected a fraction in [0, 0.5), got {value!r}")
    return float(value)


_fraction.form = "in [0, 0.5)"


@dataclass
class RobotRollout:
    """A rollout on a robot: the approach to its start, then the reference itself, each sent as one
    trajectory (``phase`` says which is under way)."""

    id: str
    ref: object
    phase: str = "approach"                 # approach | rollout
    t0: float = 0.0                         # node-clock time the current trajectory starts at
    duration: float = 0.0                   # its length (s)
    deadline: float = 0.0                   # after this the controller's answer counts as lost
    goal: object = None                     # action: the future of the goal handle
    handle: object = None                   # action: the accepted goal's handle
    result: object = None                   # action: the future of its result
    ended: object = None                    # node-clock time the controller said the rollout was over


class Generator(Node):
    NODE_NAME = "generator"
    PARAMETERS = (
        Param("model", "", "DMP model file (.yaml/.npz) from dmp-learning fit (required)"),
        Param("robot", "wam7", "robot whose limits gate the references"),
        Param("joints", [""], "joints the robot drives, the others locked at their neutral value (a URDF's "
              "gripper); ['']: the model's joints (all of them must be the robot's); the model is put in the "
              "robot's joint order"),
        Param("margin", safety.MARGIN, "fraction kept inside every position, velocity and acceleration limit",
              check=_fraction, apply="set_margin"),
        Param("acceleration_limit", safety.ACCELERATION_LIMIT, "rad/s^2 for every joint (URDFs have none)",
              check=positive, apply="set_acceleration_limit"),
        Param("interface", "batch", "batch (sim in batch mode) | action (FollowJointTrajectory) | topic "
              "(JointTrajectory)", check=one_of("batch", "action", "topic")),
        Param("controller", "", "batch: the sim's namespace ('': this node's); action/topic: the controller's "
              "name ('': joint_trajectory_controller)"),
        Param("joint_states", "joint_states", "action/topic: the robot's sensor_msgs/JointState topic"),
        Param("approach_time", 2.0, "action/topic: s of the minimum-jerk move to each rollout's start",
              check=positive, apply=lambda node, v: setattr(node, "approach_time", v)),
        Param("start_delay", 0.2, "action/topic: s between sending a rollout and its stamped start",
              check=non_negative, apply=lambda node, v: setattr(node, "start_delay", v)),
        Param("settle_time", 0.1, "topic: s after a trajectory's end before it counts as done",
              check=non_negative, apply=lambda node, v: setattr(node, "settle_time", v)),
        Param("path_tolerance", 0.0, "action: rad off the path that aborts a rollout (0: the controller's own)",
              check=non_negative, apply=lambda node, v: setattr(node, "path_tolerance", v)),
    )
    INTERFACES = (
        "rollout/request (sub), rollout/result, rollout/workers (std_msgs/Float64MultiArray): the learner",
        "batch:  <controller>/batch/request, <controller>/batch/result: the sim in batch mode",
        "action: <controller>/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory)",
        "topic:  <controller>/joint_trajectory (trajectory_msgs/JointTrajectory)",
        "action/topic: <joint_states> (sensor_msgs/JointState, best-effort: hears any publisher)",
    )

    def __init__(self):
        super().__init__("generator")
        p = declare_all(self)
        self.interface = p.interface
        self.approach_time, self.start_delay, self.settle_time = p.approach_time, p.start_delay, p.settle_time
        self.path_tolerance = p.path_tolerance
        dmp = self._make_generator(p)
        self.joints = list(self.robot.joint_names)
        self._connect_learner()
        if self.interface == "batch":
            self._connect_sim(p.controller)
        else:
            self._connect_controller(p.controller, p.joint_states)
        self.create_timer(ANNOUNCE_PERIOD, self.announce)
        self.done, self.exit_code = False, 0
        note = f"; {self.gen.start_note}" if getattr(self.gen, "start_note", None) else ""
        self.get_logger().info(f"worker {self.id} for {p.robot}: {dmp.n_dof} joints x {dmp.n_basis} kernels, "
                               f"{dmp.duration:.1f} s, margin {p.margin:g}, {self.interface} -> {self.target}{note}")

    # ------------------------------------------------------------------------------------------- start-up
    def _make_generator(self, p):
        """The robot and the safety-gated reference generator of the model (put in the robot's joint order);
        returns the reordered model."""
        if not p.model:
            raise ParameterError("model: a DMP model file is required (make one with dmp-learning fit)")
        try:
            dmp = Dmp.load(p.model)
            robot = load_robot_for_model(p.robot, dmp.joint_names, joints=[j for j in p.joints if j])
            dmp = dmp.reordered(robot.joint_names)           # the robot's order, whatever the model file's
            self.gen = ReferenceGenerator(dmp, safety.Limits.from_robot(robot, p.acceleration_limit, p.margin))
        except ValueError as exc:
            raise ParameterError(f"model/robot/joints: {exc}") from exc
        self.robot = robot
        return dmp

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
        self.to_batch, self.last_request = [], 0.0     # ids not yet sent; monotonic time of the newest
        # one shot, restarted by every request: fires once BATCH_QUIET s pass without a new one
        self.batch_timer = self.create_timer(BATCH_QUIET, self.send_batch, autostart=False)

    def _connect_controller(self, controller, states_topic):
        """interface action or topic: the controller named ``controller`` and the robot's joint states."""
        name = controller.rstrip("/") or "joint_trajectory_controller"
        self.states = StateBuffer(self.joints)
        self.states_topic = states_topic
        subscribe_joint_states(self, states_topic, self.on_state)
        self.state_watch = PublisherWatch(self, states_topic)
        self.queue, self.current = deque(), None
        if self.interface == "action":
            try:
                from control_msgs.action import FollowJointTrajectory
            except ImportError as exc:
                raise ParameterError("interface: action needs control_msgs (apt: ros-jazzy-control-msgs); "
                                     "use interface:=topic without it") from exc
            from rclpy.action import ActionClient
            self.action_type = FollowJointTrajectory
            self.target = f"{name}/follow_joint_trajectory"
            self.client = ActionClient(self, FollowJointTrajectory, self.target)
        else:
            self.target = f"{name}/joint_trajectory"
            self.traj_pub = self.create_publisher(JointTrajectory, self.target, QoSProfile(depth=10))
        self.create_timer(0.01, self.on_robot_tick)

    def now(self):
        return now_s(self)

    def set_margin(self, value):
        self.gen.limits = safety.Limits.from_robot(self.robot, self.params.acceleration_limit, value)

    def set_acceleration_limit(self, value):
        self.gen.limits = safety.Limits.from_robot(self.robot, value, self.params.margin)

    def stamp(self, seconds):
        return stamp_msg(self, seconds)

    # --------------------------------------------------------------------------------------- learner side
    def ready(self):
        """Whether the robot or simulator can take a rollout now."""
        if self.interface == "batch":
            return self.to_sim.get_subscription_count() > 0 and self.from_sim.get_publisher_count() > 0
        latest = self.states.latest
        fresh = latest is not None and self.now() - latest[0] < 1.0
        if self.interface == "action":
            return fresh and self.client.server_is_ready()
        return fresh and self.traj_pub.get_subscription_count() > 0

    def announce(self):
        if self.interface != "batch":
            self.state_watch.poll()
        self.announcer.publish(wire.encode(wire.pack("worker", self.id, {}, self.joints,
                                                     name=self.get_fully_qualified_name(),
                                                     ready=int(self.ready()), interface=self.interface)))
        if self.interface == "batch" and self.in_sim and self.to_sim.get_subscription_count() == 0:
            for rid in list(self.in_sim):                   # the sim went away with these
                del self.in_sim[rid]
                self.answer(rid, "lost", f"simulator {self.target} went away")
        self.flush()

    def answer(self, rid, status, detail="", groups=None, **meta):
        packet = wire.pack("rollout_result", rid, groups or {}, self.joints, status=status, worker=self.id,
                           **({"detail": detail} if detail else {}), **meta)
        self.outbox.append(wire.encode(packet))
        if status not in ("ok", "accepted"):
            self.get_logger().warning(f"rollout {rid} {status}: {detail}")
        self.flush()

    def flush(self):
        while self.outbox and self.results.get_subscription_count() > 0:
            self.results.publish(self.outbox.popleft())

    def on_request(self, msg):
        try:
            pkt = wire.decode(msg)
            if pkt.kind != "rollout_request":
                raise ValueError(f"expected kind=rollout_request, got {pkt.kind}")
        except ValueError as exc:
            self.get_logger().error(f"ignored a malformed rollout request: {exc}")
            return
        if pkt.meta.get("worker") != self.id:
            return                                          # for another worker, or for this one's previous life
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
            self.batch_timer.reset()
        else:
            self.queue.append(RobotRollout(pkt.id, ref))

    def send_executed(self, rid, ref, q, qd, qdd, effort, **meta):
        groups = {"t": ref.t, "q": q, "qd": qd, "qdd": qdd, "effort": effort, "q_cmd": ref.q, "qd_cmd": ref.qd,
                  "qdd_cmd": ref.qdd}
        self.answer(rid, "ok", groups=groups, **meta)

    # ------------------------------------------------------------------------------------------ batch sim
    def send_batch(self):
        """Send the waiting references once no request has come for ``BATCH_QUIET`` s: those of one time grid
        as one request (one batch in the sim)."""
        if self.to_batch and time.monotonic() - self.last_request < BATCH_QUIET:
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

    def on_sim_result(self, msg):
        try:
            pkt = wire.decode(msg)
        except ValueError as exc:
            self.get_logger().error(f"malformed result from {self.target}: {exc}")
            return
        ref = self.in_sim.pop(pkt.id, None)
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
        meta = {k: pkt.meta[k] for k in ("compute_ms", "saturated", "limit_hits", "batch") if k in pkt.meta}
        self.send_executed(pkt.id, ref, *executed, **meta)

    # -------------------------------------------------------------------------------------- robot (JTC)
    def on_state(self, msg):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.add(stamp if stamp > 0 else self.now(), msg.name, msg.position, msg.velocity, msg.effort)

    def on_robot_tick(self):
        now = self.now()
        if self.current is None and self.queue:
            self.current = self.queue.popleft()
            self._begin(self.current, now)
        cur = self.current
        if cur is None:
            return
        finished = self._finished(cur, now)
        if finished is None:
            return
        code, detail = finished
        if code != jtc.SUCCESSFUL:
            self._fail(f"{cur.phase}: {jtc.CODE_NAMES.get(code, code)}{': ' + detail if detail else ''}")
        elif cur.phase == "approach":
            self._send(cur, cur.ref, now + self.start_delay, "rollout")
        else:
            cur.ended = now if cur.ended is None else cur.ended
            latest = self.states.latest
            if (latest is None or latest[0] < cur.t0 + float(cur.ref.t[-1])) and now - cur.ended < STATE_MARGIN:
                return                                      # the states up to the end are still on their way
            self._collect(cur)

    def _begin(self, cur, now):
        latest = self.states.latest
        if latest is None or now - latest[0] > 1.0:
            self._fail(f"no joint_states on {self.states_topic} (matched by the names {self.joints})", status="lost")
            return
        if np.max(np.abs(latest[1] - cur.ref.q[0])) < 1e-3:
            self._send(cur, cur.ref, now + self.start_delay, "rollout")
            return
        try:
            approach = self.gen.approach(latest[1], cur.ref.q[0], self.approach_time)
        except safety.Refused as exc:
            self._fail(f"approach: the move to the start is unsafe ({exc})", status="refused")
            return
        self._send(cur, approach, 0.0, "approach")

    def _trajectory(self, ref, start):
        msg = JointTrajectory()
        msg.header.stamp = self.stamp(start) if start > 0 else msg.header.stamp
        msg.joint_names = self.joints
        msg.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=qd.tolist(), accelerations=qdd.tolist(),
                                           time_from_start=duration_msg(t - ref.t[0]))
                      for t, q, qd, qdd in zip(ref.t, ref.q, ref.qd, ref.qdd)]
        return msg

    def _send(self, cur, ref, start, phase):
        now = self.now()
        cur.phase, cur.t0 = phase, start if start > 0 else now
        cur.duration = float(ref.t[-1] - ref.t[0])
        cur.deadline = cur.t0 + cur.duration + RESULT_MARGIN
        traj = self._trajectory(ref, start)
        if self.interface == "topic":
            if self.traj_pub.get_subscription_count() == 0:
                self._fail(f"no controller listens on {self.target}", status="lost")
                return
            self.traj_pub.publish(traj)
            return
        if not self.client.server_is_ready():
            self._fail(f"no action server {self.target}", status="lost")
            return
        goal = self.action_type.Goal(trajectory=traj)
        if self.path_tolerance > 0:
            from control_msgs.msg import JointTolerance
            goal.path_tolerance = [JointTolerance(name=j, position=self.path_tolerance) for j in self.joints]
        cur.goal, cur.result = self.client.send_goal_async(goal), None

    def _finished(self, cur, now):
        """``(code, detail)`` once the current trajectory has ended, else None."""
        if self.interface == "topic":
            if now < cur.t0 + cur.duration + self.settle_time:
                return None
            return jtc.SUCCESSFUL, ""
        if cur.result is None:
            if not cur.goal.done():
                return (jtc.INVALID_GOAL, "no answer to the goal") if now > cur.deadline else None
            handle = cur.goal.result()
            if not handle.accepted:
                return jtc.INVALID_GOAL, f"goal rejected by {self.target} (its log says why)"
            cur.handle, cur.result = handle, handle.get_result_async()
        if not cur.result.done():
            if now > cur.deadline:
                cur.handle.cancel_goal_async()
                return jtc.INVALID_GOAL, f"no result from {self.target} {RESULT_MARGIN:g} s after the end"
            return None
        res = cur.result.result().result
        return res.error_code, res.error_string

    def _collect(self, cur):
        ref = cur.ref
        t, q, qd, eff = self.states.window(cur.t0, cur.t0 + float(ref.t[-1]))
        self.current = None
        try:
            q, qd, qdd, eff = executed_on_reference_grid(t, q, qd, eff, ref.t - ref.t[0])
        except ValueError as exc:
            self.answer(cur.id, "failed", f"joint_states on {self.states_topic}: {exc}")
            return
        self.send_executed(cur.id, ref, q, qd, qdd, eff)

    def _fail(self, detail, status="failed"):
        cur, self.current = self.current, None
        self.answer(cur.id, status, detail)

    def close(self):
        self.get_logger().info(f"generator stopping; {self.gen.refused} reference(s) refused")


def main(args=None):
    return node_main(Generator, args)
