"""The parameter mechanism of nodes/common.py on a node in a DDS domain: start values validated and returned, bad
ones named with their form, run-time changes checked, applied or refused (the rest: unit/test_node_common.py)."""
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter                                    # noqa: E402

from dmp_learning.nodes.common import ParameterError   # noqa: E402
from samples import probe_node_class  # noqa: E402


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
    node = probe_node_class()(context("-p", "kp:=400.0", "-p", "mode:=realtime", "-p", "joints:=[a, b]"))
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
        probe_node_class()(context("-p", override))
    assert str(err.value) == message


def test_run_time_changes_are_checked_applied_or_refused(context):
    node = probe_node_class()(context())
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


def test_nodes_keep_freed_memory_so_trajectory_sized_buffers_do_not_fault_again():
    """A node asks the allocator to keep freed memory (node_main): a trajectory-sized buffer allocated, filled
    and freed again and again is served from memory already mapped, not faulted in page by page."""
    import subprocess
    import sys

    script = """
import resource, numpy as np
from dmp_learning.runtime.process_env import keep_freed_memory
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
