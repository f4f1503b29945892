"""The bulk topics' serialized std_msgs/Float64MultiArray (wire.encode / wire.decode) against rclpy's own."""
import numpy as np
import pytest

from dmp_learning.runtime import wire


def packet(n=50, joints=("a", "b", "c")):
    rng = np.random.default_rng(1)
    d = len(joints)
    groups = {"t": np.linspace(0, 1, n), "q": rng.normal(size=(n, d)), "qd": rng.normal(size=(n, d))}
    return wire.pack("trajectory_result", "r1-u0-k3.2", groups, list(joints), status="ok", detail="a b/c")


@pytest.mark.parametrize("label", ["", "x", "xy", "xyz"])       # every alignment of the double array
@pytest.mark.parametrize("n", [0, 1, 7, 50])
def test_encode_gives_what_rclpy_serializes(n, label):
    """Same length, and rclpy reads our bytes back as the message it would have sent (rclpy leaves its padding
    bytes uninitialised, so the bytes themselves are not compared)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray
    p = packet(n) if n else wire.pack("worker", "abc", {}, ["a"], ready=1)
    p["dim0"] = (p["dim0"][0] + label, *p["dim0"][1:])
    ours, theirs = wire.encode(p), serialize_message(wire.to_msg(p))
    assert len(ours) == len(theirs)
    back = deserialize_message(ours, Float64MultiArray)
    assert back == wire.to_msg(p)


def test_decode_reads_what_rclpy_serialized_and_round_trips():
    from rclpy.serialization import serialize_message
    p = packet()
    for raw in (serialize_message(wire.to_msg(p)), wire.encode(p)):
        got = wire.decode(raw)
        want = wire.from_msg(wire.to_msg(p))
        assert (got.kind, got.id, got.columns, got.joints, got.meta) == (want.kind, want.id, want.columns, want.joints,
                                                                         want.meta)
        np.testing.assert_array_equal(got.data, want.data)
        np.testing.assert_array_equal(got.group("qd"), want.group("qd"))


def test_malformed_bytes_are_a_value_error():
    raw = wire.encode(packet())
    for bad in (raw[:30], b"\x01\x01\x00\x00" + raw[4:], raw[:-8]):
        with pytest.raises(ValueError):
            wire.decode(bad)
