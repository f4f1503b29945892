"""The nodes' parameter mechanism (nodes/common.py) in-process: declaration from one table, the same checks at
start and at run time, read-only refusal, apply hooks, and --help without starting ROS."""
import pytest

rclpy = pytest.importorskip("rclpy")


from dmp_learning.nodes import common                                    # noqa: E402
from samples import probe_node_class  # noqa: E402


def test_help_exits_before_ros_starts(capsys):
    built = []

    class Never:
        NODE_NAME = "never"
        PARAMETERS = probe_node_class().PARAMETERS

        def __init__(self):
            built.append(self)

    assert common.node_main(Never, ["never", "--help"]) == 0
    out = capsys.readouterr().out
    assert built == [] and not rclpy.ok()
    assert "ros2 run dmp_learning never" in out and "--ros-args -p" in out
    for p in Never.PARAMETERS:
        assert p.name in out and p.description in out and repr(p.default) in out
    assert "* kp" in out and "* mode" not in out


def test_help_flag_after_ros_args_is_not_ours():
    assert common.wants_help(["x", "-h"]) and common.wants_help(["x", "--help", "--ros-args", "-p", "a:=1"])
    assert not common.wants_help(["x", "--ros-args", "-p", "name:=--help"])


def test_joint_state_qos_matches_best_effort_publishers():
    from rclpy.qos import ReliabilityPolicy, qos_check_compatible, qos_profile_sensor_data, QoSProfile

    sub = common.joint_state_qos()
    assert sub.reliability == ReliabilityPolicy.BEST_EFFORT
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for pub in (qos_profile_sensor_data, reliable):
        # WARNING only says that liveliness is left at the system default
        compatible, why = qos_check_compatible(pub, sub)
        assert compatible.name != "ERROR", why
    # what the recorder subscribed with before: refused by a sensor-data publisher
    assert qos_check_compatible(qos_profile_sensor_data, reliable)[0].name == "ERROR"
