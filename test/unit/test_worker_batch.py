"""A batch worker simulates the rollouts it holds as one batch: the generator sends the references of requests
that arrive together as one sim request, the sim runs them in one call and answers each id.  The nodes are
built in-process and their callbacks called directly, so what is batched does not depend on timing.  Runs over
DDS with several rollouts per worker (test_ros_learning, test_launch) check that every rollout executes."""
import numpy as np
import pytest

from dmp_learning.runtime import wire


def test_pack_blocks_is_pack_of_the_same_groups():
    rng = np.random.default_rng(4)
    joints = ["a", "b"]
    t, q, qd = np.arange(5.0), rng.standard_normal((5, 2)), rng.standard_normal((5, 2))
    extra = rng.standard_normal((5, 3))
    plain = wire.pack("k", "i", {"t": t, "q": q, "qd": qd, "x": extra}, joints, status="ok")
    blocks = wire.pack_blocks("k", "i", [(["t", "q"], [1, 2], np.column_stack([t, q])),
                                         (["qd", "x"], [2, 3], np.hstack([qd, extra]))], joints, status="ok")
    assert wire.encode(blocks) == wire.encode(plain)
    with pytest.raises(ValueError, match="do not match an array of 4 columns"):
        wire.pack_blocks("k", "i", [(["q", "qd"], [2, 3], np.hstack([q, qd]))], joints)


def test_batch_packets_round_trip_and_bad_ones_say_why():
    t = np.linspace(0, 1, 5)
    arrays = [{"q": np.full((5, 2), k), "qd": np.zeros((5, 2)), "qdd": np.ones((5, 2))} for k in range(3)]
    pkt = wire.decode(wire.encode(wire.pack_batch("trajectory_request", [(f"a{k}", t, a) for k, a in
                                                                          enumerate(arrays)], ["j1", "j2"])))
    tt, q, qd, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
    assert np.array_equal(tt, t) and q.shape == (3, 5, 2) and np.array_equal(q[2], arrays[2]["q"])
    one = wire.decode(wire.encode(wire.pack_batch("trajectory_request", [("b", t, arrays[0])], ["j1", "j2"])))
    assert wire.batch_ids(one) == ["b"] and wire.split_batch(one, ("q",))[1].shape == (1, 5, 2)
    short = wire.decode(wire.encode(wire.pack("trajectory_request", "c", {"t": t, "q": arrays[0]["q"]}, ["j1", "j2"],
                                              ids="c,d")))
    with pytest.raises(ValueError, match="a batch of 2 references .* multiple of 2 rows, got 5"):
        wire.split_batch(short, ("q",))
    for ids in ("", "a,,b", "a,a"):
        bad = wire.decode(wire.encode(wire.pack("trajectory_request", "x", {"t": t}, ["j1", "j2"], ids=ids)))
        with pytest.raises(ValueError, match="ids must be distinct, non-empty request ids"):
            wire.batch_ids(bad)
    with pytest.raises(ValueError, match="must not contain a comma"):
        wire.pack_batch("trajectory_request", [("a,b", t, arrays[0]), ("c", t, arrays[1])], ["j1", "j2"])
