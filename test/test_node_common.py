"""The nodes' parameter mechanism (nodes/common.py) in-process: declaration from one table, the same checks at
start and at run time, read-only refusal, apply hooks, and --help without starting ROS."""
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter                                    # noqa: E402

from dmp_learning.nodes import common                                    # noqa: E402
from dmp_learning.nodes.common import Param, ParameterError, declare_all, one_of, positive   # noqa: E402


def make_class():
    from rclpy.node import Node

    class Probe(Node):
        NODE_NAME = "probe"
        INTERFACES = ("joint_states (subscribed, sensor_msgs/JointState)",)
        PARAMETERS = (
            Param("kp", 900.0, "proportional gain (1/s^2)", check=positive, apply="set_kp"),
            Param("mode", "batch", "batch | realtime", check=one_of("batch", "realtime")),
            Param("joints", [""], "joints of interest"),
            Param("depth", 10, "queue depth", check=common.positive_int),
        )

        def __init__(self, context):
            super().__init__("probe", context=context)
            self.applied = []
            self.values = declare_all(self)
            self.kp = self.values.kp

        def set_kp(self, value):
            if value > 5000:
                raise ValueError("a gain above 5000 would make the controller unstable")
            self.applied.append(value)
            self.kp = value

    return Probe


@pytest.fixture
def context():
    ctxs = []

    def make(*ros_args):
        ctx = rclpy.Context()
        rclpy.init(args=["probe", "--ros-args", *ros_args] if ros_args else None, context=ctx, domain_id=99)
        ctxs.append(ctx)
        return ctx

    yield make
    for ctx in ctxs:
        rclpy.try_shutdown(context=ctx)


def test_start_values_are_validated_and_returned(context):
    node = make_class()(context("-p", "kp:=400.0", "-p", "mode:=realtime", "-p", "joints:=[a, b]"))
    try:
        assert (node.values.kp, node.values.mode, node.values.joints, node.values.depth) == \
               (400.0, "realtime", ["a", "b"], 10)
        assert node.params is node.values
        names = set(node.list_parameters([], 0).names)
        assert {"kp", "mode", "joints", "depth"} <= names
        kp, mode = node.describe_parameters(["kp", "mode"])
        assert kp.description == "proportional gain (1/s^2)" and not kp.read_only and kp.additional_constraints
        assert mode.read_only and "realtime" in mode.additional_constraints
    finally:
        node.destroy_node()


@pytest.mark.parametrize("override, message", [
    ("kp:=-5.0", "kp must be a positive number, got -5.0"),
    ("mode:=bogus", "mode must be one of 'batch', 'realtime'; got 'bogus'"),
    ("kp:=abc", "kp: expected a number with a decimal point (e.g. 1.0), got 'abc'"),
    ("depth:=0", "depth must be an integer >= 1, got 0"),
])
def test_bad_start_value_names_the_parameter_and_form(context, override, message):
    with pytest.raises(ParameterError) as err:
        make_class()(context("-p", override))
    assert str(err.value) == message


def test_run_time_changes_are_checked_applied_or_refused(context):
    node = make_class()(context())
    try:
        bad, = node.set_parameters([Parameter("kp", value=-5.0)])
        assert not bad.successful and bad.reason == "kp must be a positive number, got -5.0"
        unstable, = node.set_parameters([Parameter("kp", value=9000.0)])
        assert not unstable.successful and "unstable" in unstable.reason
        assert node.get_parameter("kp").value == 900.0 == node.kp and node.applied == []

        ok, = node.set_parameters([Parameter("kp", value=250.0)])
        assert ok.successful
        assert node.get_parameter("kp").value == 250.0 == node.kp == node.values.kp and node.applied == [250.0]

        read_only, = node.set_parameters([Parameter("mode", value="realtime")])
        assert not read_only.successful and "read-only" in read_only.reason
        assert node.get_parameter("mode").value == "batch" == node.values.mode
        # an atomic set with one refused parameter applies none of them
        both = node.set_parameters_atomically([Parameter("kp", value=100.0), Parameter("depth", value=3)])
        assert not both.successful and node.kp == 250.0 and node.get_parameter("kp").value == 250.0
    finally:
        node.destroy_node()


def test_help_exits_before_ros_starts(capsys):
    built = []

    class Never:
        NODE_NAME = "never"
        PARAMETERS = make_class().PARAMETERS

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


def test_nodes_keep_freed_memory_so_trajectory_sized_buffers_do_not_fault_again():
    """A node asks the allocator to keep freed memory (node_main): a trajectory-sized buffer allocated, filled
    and freed again and again is served from memory already mapped, not faulted in page by page."""
    import subprocess
    import sys

    script = """
import resource, numpy as np
from dmp_learning.nodes.common import keep_freed_memory
assert keep_freed_memory()
def cycle():
    a = np.empty(2**20); a.fill(1.0)          # 8 MB, every page touched, then a copy of it as bytes
    b = bytes(memoryview(a)); del a, b
cycle()
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20): cycle()
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0) / 20)
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) < 100, out.stdout        # without it: thousands of faults per 16 MB cycle
