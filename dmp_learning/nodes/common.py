"""What every dmp_learning node shares: start-up, parameters, a clean stop on SIGINT/SIGTERM.

Discovery is limited to this machine unless the user says otherwise: ``ROS_AUTOMATIC_DISCOVERY_RANGE``
defaults to ``LOCALHOST`` for our processes, with the Fast DDS profile ``config/fastdds_localhost.xml``
(large shared-memory segment, UDP on loopback only).  To reach a robot on the network, export
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (or set ``ROS_STATIC_PEERS``) before starting the nodes; the
profile is then not used (nor when ``FASTRTPS_DEFAULT_PROFILES_FILE`` is set).
"""
from __future__ import annotations

import os
import signal
import sys

DISCOVERY_DEFAULT = "LOCALHOST"


def configure_dds(environ=os.environ):
    """Discovery on this machine only unless the user chose otherwise, and, in that case, a Fast DDS profile
    whose shared-memory segment holds a whole trajectory (``config/fastdds_localhost.xml``)."""
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DISCOVERY_DEFAULT)
    if environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "FASTRTPS_DEFAULT_PROFILES_FILE" not in environ:
        from ..resources import config_file
        profile = config_file("fastdds_localhost.xml")
        if profile.is_file():
            environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return environ


def bulk_qos(depth=5):
    """QoS of the request/result topics: reliable, and transient-local so that a message published just before
    DDS matched a new subscriber (a worker or learner that started a moment ago) still arrives.

    ``depth`` is what a burst may hold before older unacknowledged samples are overwritten: 5 for whole
    trajectories (a worker has at most two in flight), :data:`REQUEST_DEPTH` for the small weight requests and
    refusals, which the learner sends for all its workers at once.
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


REQUEST_DEPTH = 200


class ParameterError(ValueError):
    """An invalid node parameter; the message names it and the expected form."""


def node_main(node_class, args=None):
    """Run ``node_class()`` until it finishes or the process gets SIGINT/SIGTERM; return the exit code.

    The node may set ``self.done = True`` (and ``self.exit_code``) to stop; ``node.close()`` runs in every case
    before the context is shut down, so files are always closed.
    """
    configure_dds()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    # Our own SIGINT/SIGTERM handlers only ask the loop to stop, so close() runs while the context is still
    # valid (files are closed, the last log lines still reach /rosout) and the exit code is 0.
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    rclpy.init(args=args if args is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = node_class()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, "done", False) and not stop:
            executor.spin_once(timeout_sec=0.1)
        code = getattr(node, "exit_code", 0)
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


def declare(node, name, default, description="", check=None):
    """Declare a parameter and return its value, validated by ``check(value)`` -> value or ParameterError."""
    from rcl_interfaces.msg import ParameterDescriptor

    value = node.declare_parameter(name, default, ParameterDescriptor(description=description)).value
    if check is not None:
        try:
            value = check(value)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{name}: {exc}") from exc
    return value


def positive(value):
    if not float(value) > 0:
        raise ValueError(f"expected a positive number, got {value!r}")
    return float(value)


def non_negative(value):
    if not float(value) >= 0:
        raise ValueError(f"expected a number >= 0, got {value!r}")
    return float(value)


def one_of(*options):
    def check(value):
        if value not in options:
            raise ValueError(f"expected one of {', '.join(options)}, got {value!r}")
        return value
    return check
