"""What every dmp_learning node shares: start-up, ``--help``, parameters, the clock, a clean stop on SIGINT/SIGTERM.

Parameters: a node lists them once, as ``PARAMETERS = (Param(...), ...)`` on its class, and calls
:func:`declare_all` first thing in ``__init__``.  That declares every one with its description (read-only
unless it has an ``apply`` hook), validates the start values, and validates every later ``ros2 param set``
with the same check: a valid value is applied through the hook, anything else is refused with the reason, so
``ros2 param get`` always shows the value the node is using.  :func:`node_main` answers ``-h``/``--help``
from the same table without starting ROS.

Time: nodes take time from the node's clock (:func:`now_s`), so ``use_sim_time:=true`` works.

Discovery is limited to this machine unless the user says otherwise: ``ROS_AUTOMATIC_DISCOVERY_RANGE``
defaults to ``LOCALHOST`` for our processes, with the Fast DDS profile ``config/fastdds_localhost.xml``
(large shared-memory segment, UDP on loopback only).  To reach a robot on the network, export
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (or set ``ROS_STATIC_PEERS``) before starting the nodes; the
profile is then not used (nor when ``FASTRTPS_DEFAULT_PROFILES_FILE`` is set).
"""
from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Callable, Optional, Union

from ..core import validation
from ..runtime import threads
from ..runtime.process_env import configure_dds, keep_freed_memory
from .topics import DESCRIPTION_TOPIC, JOINT_STATE_DEPTH, description_qos, joint_state_qos

SHUTDOWN_GRACE = 0.3   # s a node that finished stays alive (not spinning), so a service reply sent last arrives


class ParameterError(ValueError):
    """An invalid node parameter; the message names it and the expected form."""


def node_main(node_class, args=None):
    """Run ``node_class()`` until it finishes or the process gets SIGINT/SIGTERM; return the exit code.

    The node may set ``self.done = True`` (and ``self.exit_code``) to stop; ``node.close()`` runs in every case
    before the context is shut down, so files are always closed.  ``-h``/``--help`` among the arguments before
    ``--ros-args`` prints :func:`help_text` and returns 0 before rclpy is initialised or the node is built.
    """
    argv = list(args if args is not None else sys.argv)
    if wants_help(argv):
        print(help_text(node_class))
        return 0
    configure_dds()
    keep_freed_memory()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # Our own SIGINT/SIGTERM handlers only ask the loop to stop, so close() runs while the context is still
    # valid (files are closed, the last log lines still reach /rosout) and the exit code is 0.
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = node_class()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, "done", False) and not stop:
            executor.spin_once(timeout_sec=0.1)
        code = getattr(node, "exit_code", 0)
        if not stop:                   # a node that finished by itself: DDS delivers its last replies meanwhile
            time.sleep(SHUTDOWN_GRACE)
    except ParameterError as exc:
        print(f"[{node_class.__name__}] invalid parameter: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, "exit_code", 0) if node is not None else 0
    finally:
        if node is not None:
            try:
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return code


def named_check(validate, form):
    """A parameter check from a validator of :mod:`dmp_learning.core.validation`, ``validate(value, name)``: its
    ValueError names the parameter itself (``kp must be a positive number, got -5.0``).  ``form`` is what
    ``--help`` and ``ros2 param describe`` show."""
    def check(value, name="value"):
        return validate(value, name)
    check.form = form
    check.named = True
    return check


positive = named_check(validation.positive, "> 0")
non_negative = named_check(validation.non_negative, ">= 0")
positive_int = named_check(lambda value, name: validation.count(value, name, low=1), "integer > 0")
non_negative_int = named_check(lambda value, name: validation.count(value, name, low=0), "integer >= 0")


def margin_fraction(value):
    """The safety gate's margin: a fraction of each limit kept clear, in [0, 0.5)."""
    if not 0 <= float(value) < 0.5:
        raise ValueError(f"expected a fraction in [0, 0.5), got {value!r}")
    return float(value)


margin_fraction.form = "in [0, 0.5)"


def one_of(*options):
    return named_check(lambda value, name: validation.choice(value, name, options), " | ".join(options))


# ---------------------------------------------------------------------------------------------------------------
# Parameters declared from one table

#: ``Param(..., apply=SETS_ATTRIBUTE)``: a value set at run time is stored in the node's attribute of the
#: parameter's name, which the node reads where it uses it.
SETS_ATTRIBUTE = object()
#: ``Param(..., apply=IN_PARAMS)``: a value set at run time is only stored in ``node.params``, which the node (or an
#: object it handed ``node.params``) reads where it uses it.
IN_PARAMS = object()


@dataclass(frozen=True)
class Param:
    """One node parameter.

    ``check(value)`` returns the value to use (possibly converted, e.g. to int) or raises ValueError/TypeError
    with a one-line message saying what was expected; the parameter's name is put in front of it.  A check
    made by :func:`named_check` (:func:`positive`, :func:`one_of`, ...) is called as ``check(value, name)``
    and names the parameter itself.  ``apply`` names the node method (or is a callable
    ``f(node, value)``, :data:`SETS_ATTRIBUTE` for the node's attribute of the parameter's name, or
    :data:`IN_PARAMS` for ``node.params`` only) that puts a value set at run time into use; without it the parameter
    is read-only.
    """
    name: str
    default: Any
    description: str
    check: Optional[Callable[[Any], Any]] = None
    apply: Union[str, Callable, None] = None

    @property
    def dynamic(self):
        return self.apply is not None

    def validate(self, value):
        """The checked value; ParameterError naming the parameter and the expected form otherwise."""
        if self.check is None:
            return value
        named = getattr(self.check, "named", False)
        try:
            return self.check(value, self.name) if named else self.check(value)
        except (TypeError, ValueError) as exc:
            raise ParameterError(str(exc) if named else f"{self.name}: {exc}") from exc


def declare_all(node, table=None):
    """Declare every parameter of ``table`` (default: ``type(node).PARAMETERS``) and return their validated
    values as a namespace (``values.kp``); the same namespace stays at ``node.params`` and follows run-time
    changes.

    All parameters are declared before the first bad value raises ParameterError, so the node's parameter
    list is complete whatever happens next.  Afterwards a set-parameters callback validates run-time
    changes with the same checks and applies them through each parameter's ``apply`` hook; a read-only
    parameter, a failed check or a failing hook refuses the change with the reason.
    """
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException

    table = tuple(type(node).PARAMETERS if table is None else table)
    by_name = {p.name: p for p in table}
    if len(by_name) != len(table):
        raise ValueError(f"{type(node).__name__}.PARAMETERS names a parameter twice")
    raw, type_errors = {}, []
    for p in table:
        descriptor = ParameterDescriptor(description=p.description, read_only=not p.dynamic,
                                         additional_constraints=form_of(p.check))
        try:
            raw[p.name] = node.declare_parameter(p.name, p.default, descriptor).value
        except InvalidParameterTypeException:
            given = getattr(node, "_parameter_overrides", {}).get(p.name)     # rclpy has no public getter
            given = f", got {given.value!r}" if given is not None else ""
            type_errors.append(f"{p.name}: expected {type_name(p.default)}{given}")
            node.declare_parameter(p.name, p.default, descriptor, ignore_override=True)
    if type_errors:
        raise ParameterError(type_errors[0])
    values = SimpleNamespace(**{p.name: p.validate(raw[p.name]) for p in table})
    node.params = values

    def on_set(parameters):
        from rcl_interfaces.msg import SetParametersResult

        todo = []
        for param in parameters:
            p = by_name.get(param.name)
            if p is None:                       # rclpy's own (use_sim_time) or undeclared: not ours to judge
                continue
            if not p.dynamic:
                return SetParametersResult(successful=False,
                                           reason=f"{p.name} is read-only: it is used at start only")
            try:
                todo.append((p, p.validate(param.value)))
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        for p, value in todo:
            if p.apply is SETS_ATTRIBUTE:
                hook = lambda v, n=p.name: setattr(node, n, v)
            elif p.apply is IN_PARAMS:
                hook = lambda v: None
            elif isinstance(p.apply, str):
                hook = getattr(node, p.apply)
            else:
                hook = lambda v, f=p.apply: f(node, v)
            try:
                hook(value)
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=f"{p.name}: {exc}")
            setattr(values, p.name, value)
            node.get_logger().info(f"parameter {p.name} set to {value!r}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def type_name(default):
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int):
        return "an integer"
    if isinstance(default, float):
        return "a number with a decimal point (e.g. 1.0)"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, (list, tuple)) and default:
        return f"a list of {type_name(default[0]).removeprefix('a ').removeprefix('an ')}s"
    return type(default).__name__


def form_of(check):
    """The expected form a check accepts, for ``ros2 param describe`` and ``--help`` ('' if unknown)."""
    return getattr(check, "form", "") if check is not None else ""


def wants_help(argv):
    """True if ``-h`` or ``--help`` is among the node's own arguments (those before ``--ros-args``)."""
    own = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    return any(a in ("-h", "--help") for a in own)


def help_text(node_class):
    """What ``<node> --help`` prints: the node's purpose, parameters (default, dynamic or not), interfaces."""
    import inspect

    module = sys.modules.get(node_class.__module__)
    name = getattr(node_class, "NODE_NAME", node_class.__name__.lower())
    summary = (inspect.getdoc(module) or "").strip().split("\n\n")[0] if module else ""
    lines = [f"usage: ros2 run dmp_learning {name} [-h] [--ros-args -p NAME:=VALUE ... --params-file FILE "
             f"-r FROM:=TO]", ""]
    if summary:
        lines += [summary, ""]
    table = getattr(node_class, "PARAMETERS", None)
    if table is None:
        lines.append("parameters: not listed by this node (see its module documentation)")
    else:
        lines.append("parameters (* = can be changed while running with `ros2 param set`):")
        width = max((len(p.name) for p in table), default=0)
        for p in table:
            form = form_of(p.check)
            extra = f"; {form}" if form else ""
            lines.append(f"  {'*' if p.dynamic else ' '} {p.name:<{width}}  {p.description} "
                         f"(default: {p.default!r}{extra})")
    interfaces = getattr(node_class, "INTERFACES", ())
    if interfaces:
        lines += ["", "topics and services (remap with --ros-args -r NAME:=NEW_NAME):"]
        lines += [f"  {line}" for line in interfaces]
    lines += ["", "environment:",
              f"  {threads.VARIABLE}  BLAS/OpenMP threads of this process (default: {threads.DEFAULT}, unless "
              f"OPENBLAS_NUM_THREADS, OMP_NUM_THREADS, ... are set; 0: the libraries' own, one per core)"]
    lines += ["", f"example: ros2 run dmp_learning {name} --ros-args -p name:=value -p use_sim_time:=true",
              f"         ros2 param list /{name}; ros2 param set /{name} NAME VALUE"]
    return "\n".join(lines)


def now_s(node):
    """Seconds on the node's clock (ROS time: simulation time under ``use_sim_time:=true``)."""
    return node.get_clock().now().nanoseconds * 1e-9


def stamp_msg(node, seconds):
    """A ``builtin_interfaces/Time`` for ``seconds`` on the node's clock (the inverse of :func:`now_s`)."""
    from rclpy.time import Time

    return Time(nanoseconds=int(round(seconds * 1e9)), clock_type=node.get_clock().clock_type).to_msg()


def duration_msg(seconds):
    """A ``builtin_interfaces/Duration`` of ``seconds`` (rounded to the nanosecond)."""
    from builtin_interfaces.msg import Duration

    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


def set_tolerances(goal, joints, path=0.0, goal_position=0.0, goal_time=0.0):
    """Set a FollowJointTrajectory goal's position tolerances (rad, the same for every joint) on its path and at
    its end, and its goal time tolerance (s), each where > 0 (0 leaves the controller's own); returns the goal."""
    if path > 0 or goal_position > 0:
        from control_msgs.msg import JointTolerance
        if path > 0:
            goal.path_tolerance = [JointTolerance(name=j, position=path) for j in joints]
        if goal_position > 0:
            goal.goal_tolerance = [JointTolerance(name=j, position=goal_position) for j in joints]
    if goal_time > 0:
        goal.goal_time_tolerance = duration_msg(goal_time)
    return goal


# ---------------------------------------------------------------------------------------------------------------
# Joint states from any publisher (QoS: topics.joint_state_qos)

def subscribe_joint_states(node, topic, callback, depth=JOINT_STATE_DEPTH, raw=False):
    """A sensor_msgs/JointState subscription with :func:`joint_state_qos`."""
    from sensor_msgs.msg import JointState

    return node.create_subscription(JointState, topic, callback, joint_state_qos(depth), raw=raw)


class PublisherWatch:
    """Logs the publishers of a topic as they come and go, with their reliability, and whether a subscription
    with ``qos`` can hear them (call :meth:`poll` from a timer).  ``publishers`` holds the current ones as
    ``{"/ns/node": "reliable" | "best_effort"}``."""

    def __init__(self, node, topic, qos=None):
        self.node, self.topic, self.qos, self.publishers = node, topic, qos, {}

    def poll(self):
        from rclpy.qos import QoSCompatibility, qos_check_compatible

        now, refused = {}, {}
        for info in self.node.get_publishers_info_by_topic(self.topic):
            if info.node_name == "_NODE_NAME_UNKNOWN_":      # discovered before its node's name: next time
                continue
            who = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
            now[who] = info.qos_profile.reliability.name.lower()
            if self.qos is not None:
                compatible, why = qos_check_compatible(info.qos_profile, self.qos)
                if compatible == QoSCompatibility.ERROR:
                    refused[who] = why
        for who in sorted(set(now) - set(self.publishers)):
            if who in refused:
                self.node.get_logger().warning(f"publisher {who} on {self.topic} ({now[who]}) cannot be heard: "
                                               f"{refused[who]}")
            else:
                self.node.get_logger().info(f"matched publisher {who} on {self.topic} ({now[who]})")
        for who in sorted(set(self.publishers) - set(now)):
            self.node.get_logger().info(f"publisher {who} left {self.topic}")
        self.publishers = now
        return now


class JointStateSource:
    """A JointState subscription whose reliability follows the topic's publishers, as rosbag2's recorder does.

    It subscribes when the first publisher is discovered: reliable while every publisher is reliable (a
    best-effort subscription would lose what a reliable publisher sends while the match is completing, and
    gets no resends), best-effort as soon as one publisher is best-effort (sensor-data QoS, which a reliable
    subscription cannot hear at all).  A best-effort publisher joining later makes it re-subscribe best-effort,
    with a warning; it never switches back.  Publishers are logged by :class:`PublisherWatch`.  The graph is
    polled on a steady clock, so this works under ``use_sim_time`` before ``/clock`` runs.
    """

    def __init__(self, node, topic, callback, depth=JOINT_STATE_DEPTH, raw=False, period=0.2):
        from rclpy.clock import Clock, ClockType

        self.node, self.callback, self.depth, self.raw = node, callback, depth, raw
        self.topic_name = node.resolve_topic_name(topic)
        self.sub, self.reliability = None, None
        self.watch = PublisherWatch(node, self.topic_name)
        self.timer = node.create_timer(period, self.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def poll(self):
        from rclpy.qos import ReliabilityPolicy
        from sensor_msgs.msg import JointState

        publishers = self.watch.poll()
        if not publishers:
            return
        want = ("reliable" if all(r == "reliable" for r in publishers.values()) else "best_effort")
        if self.sub is not None and (self.reliability == want or self.reliability == "best_effort"):
            return
        qos = joint_state_qos(self.depth)
        if want == "reliable":
            qos.reliability = ReliabilityPolicy.RELIABLE
        if self.sub is not None:
            self.node.get_logger().warning(f"a best-effort publisher joined {self.topic_name}: subscribing "
                                           f"best-effort from now on (messages in the switch may be lost)")
            self.node.destroy_subscription(self.sub)
        self.sub = self.node.create_subscription(JointState, self.topic_name, self.callback, qos, raw=self.raw)
        self.reliability = want
        self.node.get_logger().info(f"subscribed to {self.topic_name} {want.replace('_', '-')} "
                                    f"(publishers: {', '.join(f'{w} {r}' for w, r in sorted(publishers.items()))})")


# ---------------------------------------------------------------------------------------------------------------
# The robot's own description (robot_state_publisher's robot_description topic)

DESCRIPTION_TIMEOUT = 30.0     # s a node without robot:= waits for the description before it refuses to start


def robot_argument(node, robot, topic=DESCRIPTION_TOPIC, timeout=DESCRIPTION_TIMEOUT):
    """``(robot, label)``: the ``robot`` parameter if given, else the URDF text published on ``topic``.

    ``robot`` is what :func:`~dmp_learning.robot.model.load_robot` takes; ``label`` names it in logs.  Without
    ``robot`` this waits up to ``timeout`` s (wall time, so also under ``use_sim_time``) for one
    std_msgs/String on ``topic``, spinning ``node``; none: ParameterError saying what to start or set.
    """
    if robot:
        return robot, robot
    text, name = wait_for_description(node, topic, timeout)
    if not text.lstrip().startswith("<"):
        raise ParameterError(f"robot: {name} holds no URDF (it starts with {text[:40]!r}); give robot:=...")
    from ..robot.model import urdf_robot_name
    return text, f"{urdf_robot_name(text)} (URDF from {name})"


def wait_for_description(node, topic=DESCRIPTION_TOPIC, timeout=DESCRIPTION_TIMEOUT):
    """``(text, resolved topic)`` of the first std_msgs/String on ``topic`` within ``timeout`` s."""
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    name = node.resolve_topic_name(topic)
    got = []
    qos = description_qos()
    sub = node.create_subscription(String, name, lambda msg: got.append(msg.data), qos)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        hint = "" if got else _publisher_hint(node, name, qos)
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_subscription(sub)
    if not got:
        raise ParameterError(f"robot: none given, and no robot description on {name} within {timeout:g} s"
                             f"{hint}; start robot_state_publisher (it publishes the URDF there, reliable and "
                             f"transient-local), or give robot:= wam7, an example-robot-data name, or a .urdf or "
                             f".xacro file")
    return got[0], name


def _publisher_hint(node, name, qos):
    """Why the publishers of ``name`` were not heard, if any are there (e.g. a volatile one)."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    reasons = []
    for info in node.get_publishers_info_by_topic(name):
        compatible, why = qos_check_compatible(info.qos_profile, qos)
        if compatible == QoSCompatibility.ERROR:
            reasons.append(f"{info.node_namespace.rstrip('/')}/{info.node_name}: {why}")
    return f" (publishers there that cannot be heard: {'; '.join(reasons)})" if reasons else ""
