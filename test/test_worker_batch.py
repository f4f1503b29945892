"""A batch worker simulates the rollouts it holds as one batch: the generator sends the references of requests
that arrive together as one sim request, the sim runs them in one call and answers each id.  The nodes are
built in-process and their callbacks called directly, so what is batched does not depend on timing.  Runs over
DDS with several rollouts per worker (test_ros_learning, test_launch) check that every rollout executes."""
import numpy as np
import pytest

from dmp_learning.runtime import wire


def requests(dmp, worker, n):
    """``n`` rollout requests of slightly different weights, as the learner sends them (serialized)."""
    rng = np.random.default_rng(0)
    thetas = [dmp.theta + 2.0 * rng.standard_normal(dmp.theta.shape) for _ in range(n)]
    msgs = [wire.encode(wire.pack("rollout_request", f"r{i}", {"theta": theta.reshape(1, -1)},
                                  list(dmp.joint_names), worker=worker)) for i, theta in enumerate(thetas)]
    return thetas, msgs


def test_generator_sends_the_references_of_requests_that_came_together_as_one_sim_request(ros, short_model,
                                                                                           monkeypatch):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import Generator

    gen = ros(Generator, f"model:={short_model}", "controller:=/w")
    sent = []
    monkeypatch.setattr(gen.to_sim, "publish", sent.append)
    monkeypatch.setattr(gen.to_sim, "get_subscription_count", lambda: 1)
    dmp = Dmp.load(short_model)
    thetas, msgs = requests(dmp, gen.id, 3)
    for msg in msgs:
        gen.on_request(msg)
    gen.send_batch()
    assert sent == []                                  # the last request is too recent: more may be coming
    gen.last_request -= 1.0
    gen.send_batch()
    assert len(sent) == 1
    pkt = wire.decode(sent[0])
    assert pkt.kind == "trajectory_request" and wire.batch_ids(pkt) == ["r0", "r1", "r2"]
    t, q, qd, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
    for k, theta in enumerate(thetas):
        ref = gen.gen.reference(theta)
        assert np.array_equal(t, ref.t) and np.array_equal(q[k], ref.q) and np.array_equal(qdd[k], ref.qdd)
    gen.last_request -= 1.0
    gen.send_batch()
    assert len(sent) == 1                              # nothing waits any more
    # a single request is an ordinary packet, as before batching; one given up while it waited (its sim went
    # away: announce() answers it lost and forgets it) is not sent
    _, more = requests(dmp, gen.id, 5)
    gen.on_request(more[3])
    gen.on_request(more[4])
    del gen.in_sim["r4"]
    gen.last_request -= 1.0
    gen.send_batch()
    assert len(sent) == 2
    single = wire.decode(sent[1])
    assert single.id == "r3" and "ids" not in single.meta and single.group("q").shape == q[0].shape


def test_sim_simulates_a_batch_request_in_one_call_and_answers_every_id(ros, short_model, monkeypatch):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.sim import Sim
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.safety import Limits

    sim = ros(Sim, "mode:=batch")
    calls = []
    original = sim.sim.run
    monkeypatch.setattr(sim.sim, "run", lambda *a, **k: calls.append(np.shape(a[1])) or original(*a, **k))
    dmp = Dmp.load(short_model)
    robot = load_robot("wam7")
    gen = ReferenceGenerator(dmp, Limits.from_robot(robot))
    thetas, _ = requests(dmp, "w", 3)
    refs = [gen.reference(theta) for theta in thetas]
    items = [(f"r{k}", ref.t, {"q": ref.q, "qd": ref.qd, "qdd": ref.qdd}) for k, ref in enumerate(refs)]
    sim.on_batch(wire.encode(wire.pack_batch("trajectory_request", items, list(robot.joint_names))))
    assert calls == [(3, dmp.n_steps, 7)]              # one simulator call for the three
    results = [wire.decode(m) for m in sim.outbox]
    assert [r.id for r in results] == ["r0", "r1", "r2"]
    alone = ComputedTorqueSim(robot)                   # the node's defaults: 1 kHz, no noise
    for r, ref in zip(results, refs):
        assert r.meta["status"] == "ok" and r.meta["batch"] == "3"
        single = alone.run(ref.t, ref.q, ref.qd, ref.qdd)
        assert np.array_equal(r.group("q"), single.q) and np.array_equal(r.group("effort"), single.effort)
    # references on different grids cannot share a batch: every id gets the error, none is lost
    sim.outbox.clear()
    bad = items[:2]
    bad[1] = ("r1", refs[1].t * 1.1, bad[1][2])
    sim.on_batch(wire.encode(wire.pack_batch("trajectory_request", bad, list(robot.joint_names))))
    errors = [wire.decode(m) for m in sim.outbox]
    assert [e.id for e in errors] == ["r0", "r1"] and all(e.meta["status"] == "error" for e in errors)
    assert "share one time grid" in errors[0].meta["detail"]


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
