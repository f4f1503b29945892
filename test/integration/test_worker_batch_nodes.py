"""Batch workers with nodes built in-process (their callbacks called directly): the generator batches requests
that arrive together, the sim answers each id, results wait for their reader
(the packets: unit/test_worker_batch.py)."""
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

    gen = ros(Generator, f"model:={short_model}", "controller:=/w", "robot:=wam7")
    sent = []
    monkeypatch.setattr(gen.to_sim, "publish", sent.append)
    monkeypatch.setattr(gen.to_sim, "get_subscription_count", lambda: 1)
    dmp = Dmp.load(short_model)
    thetas, msgs = requests(dmp, gen.id, 3)
    for msg in msgs:
        gen.worker.on_request(msg)
    gen.backend.send_batch()
    assert sent == []                                  # the last request is too recent: more may be coming
    gen.backend.last_request -= 1.0
    gen.backend.send_batch()
    assert len(sent) == 1
    pkt = wire.decode(sent[0])
    assert pkt.kind == "trajectory_request" and wire.batch_ids(pkt) == ["r0", "r1", "r2"]
    t, q, qd, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
    for k, theta in enumerate(thetas):
        ref = gen.gen.reference(theta)
        assert np.array_equal(t, ref.t) and np.array_equal(q[k], ref.q) and np.array_equal(qdd[k], ref.qdd)
    gen.backend.last_request -= 1.0
    gen.backend.send_batch()
    assert len(sent) == 1                              # nothing waits any more
    # a single request is an ordinary packet, as before batching; one given up while it waited (its sim went
    # away: announce() answers it lost and forgets it) is not sent
    _, more = requests(dmp, gen.id, 5)
    gen.worker.on_request(more[3])
    gen.worker.on_request(more[4])
    del gen.backend.in_sim["r4"]
    gen.backend.last_request -= 1.0
    gen.backend.send_batch()
    assert len(sent) == 2
    single = wire.decode(sent[1])
    assert single.id == "r3" and "ids" not in single.meta and single.group("q").shape == q[0].shape


def test_a_request_marked_last_sends_what_the_generator_holds_at_once(ros, short_model, monkeypatch):
    """The learner marks a worker's last request of a burst (last=1): the generator sends the batch then,
    without waiting for the quiet time that tells it nothing more is coming."""
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import Generator

    gen = ros(Generator, f"model:={short_model}", "controller:=/w", "robot:=wam7")
    sent = []
    monkeypatch.setattr(gen.to_sim, "publish", sent.append)
    monkeypatch.setattr(gen.to_sim, "get_subscription_count", lambda: 1)
    dmp = Dmp.load(short_model)
    _, msgs = requests(dmp, gen.id, 2)
    gen.worker.on_request(msgs[0])
    assert sent == []
    rng = np.random.default_rng(1)
    last = wire.encode(wire.pack("rollout_request", "r9", {"theta": (dmp.theta + rng.standard_normal(
        dmp.theta.shape)).reshape(1, -1)}, list(dmp.joint_names), worker=gen.id, last=1))
    gen.worker.on_request(msgs[1])
    gen.worker.on_request(last)
    assert len(sent) == 1 and wire.batch_ids(wire.decode(sent[0])) == ["r0", "r1", "r9"]
    gen.backend.last_request -= 1.0
    gen.backend.send_batch()
    assert len(sent) == 1 and gen.backend.to_batch == []       # nothing was left waiting for the timer
    # the sim goes away with them: each is answered lost, and nothing is kept for it
    assert sorted(gen.backend.commanded) == ["r0", "r1", "r9"]
    monkeypatch.setattr(gen.to_sim, "get_subscription_count", lambda: 0)
    gen.announce()
    assert gen.backend.in_sim == {} and gen.backend.commanded == {}
    lost = sorted(wire.decode(m).id for m in gen.answers.outbox if wire.decode(m).meta["status"] == "lost")
    assert lost == ["r0", "r1", "r9"]


@pytest.mark.parametrize("sim_columns", [("t", "q", "qd", "qdd", "effort"), ("t", "q", "effort", "qd", "qdd")])
def test_the_answer_relays_the_sims_rows_and_the_commanded_reference(ros, short_model, monkeypatch, sim_columns):
    """What the generator answers for a simulated rollout is the executed t, q, qd, qdd, effort as the sim sent
    them and the commanded q, qd, qdd, column group by column group, whatever order the sim's columns come in."""
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import Generator

    gen = ros(Generator, f"model:={short_model}", "controller:=/w", "robot:=wam7")
    to_sim, answers = [], []
    monkeypatch.setattr(gen.to_sim, "publish", to_sim.append)
    monkeypatch.setattr(gen.to_sim, "get_subscription_count", lambda: 1)
    monkeypatch.setattr(gen.results, "publish", answers.append)
    monkeypatch.setattr(gen.results, "get_subscription_count", lambda: 1)
    dmp = Dmp.load(short_model)
    theta = dmp.theta + np.random.default_rng(2).standard_normal(dmp.theta.shape)
    gen.worker.on_request(wire.encode(wire.pack("rollout_request", "r0", {"theta": theta.reshape(1, -1)},
                                         list(dmp.joint_names), worker=gen.id, last=1)))
    t, q_ref, qd_ref, qdd_ref = wire.split_batch(wire.decode(to_sim[0]), ("q", "qd", "qdd"))
    rng = np.random.default_rng(3)
    executed = {"t": t, **{name: rng.standard_normal(q_ref.shape[1:]) for name in ("q", "qd", "qdd", "effort")}}
    gen.backend.on_result(wire.encode(wire.pack("trajectory_result", "r0", {c: executed[c] for c in sim_columns},
                                            gen.joints, status="ok", compute_ms="12.5", batch=1)))
    pkt = wire.decode(answers[-1])
    assert pkt.kind == "rollout_result" and pkt.id == "r0" and pkt.meta["status"] == "ok"
    assert pkt.meta["compute_ms"] == "12.5" and pkt.meta["worker"] == gen.id
    for name in ("t", "q", "qd", "qdd", "effort"):
        assert np.array_equal(pkt.group(name), executed[name]), name
    for name, ref in (("q_cmd", q_ref[0]), ("qd_cmd", qd_ref[0]), ("qdd_cmd", qdd_ref[0])):
        assert np.array_equal(pkt.group(name), ref), name
    assert pkt.columns == ["t", "q", "qd", "qdd", "effort", "q_cmd", "qd_cmd", "qdd_cmd"]
    assert gen.backend.in_sim == {} and gen.backend.commanded == {}


def test_the_learner_marks_each_workers_last_request_of_a_tick(ros, short_model, tmp_path, monkeypatch):
    from dmp_learning.nodes.learner import LearnerNode

    node = ros(LearnerNode, f"model:={short_model}", f"output:={tmp_path / 'out'}", "robot:=wam7")
    try:
        sent = []
        monkeypatch.setattr(node.remote, "request", lambda jid, worker, last=True: sent.append((jid, worker, last)))
        monkeypatch.setattr(node.dispatcher, "assign", lambda now: [("a", "w1"), ("b", "w2"), ("c", "w1")])
        monkeypatch.setattr(node.dispatcher, "unacknowledged", lambda now, timeout: [("d", "w2")])
        node.remote.dispatch(0.0)
        assert sent == [("a", "w1", False), ("b", "w2", False), ("c", "w1", True), ("d", "w2", True)]
    finally:
        node.close()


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
    sim.batch.on_batch(wire.encode(wire.pack_batch("trajectory_request", items, list(robot.joint_names))))
    assert calls == [(3, dmp.n_steps, 7)]              # one simulator call for the three
    results = [wire.decode(m) for m in sim.batch.outbox]
    assert [r.id for r in results] == ["r0", "r1", "r2"]
    alone = ComputedTorqueSim(robot)                   # the node's defaults: 1 kHz, no noise
    for r, ref in zip(results, refs):
        assert r.meta["status"] == "ok" and r.meta["batch"] == "3"
        single = alone.run(ref.t, ref.q, ref.qd, ref.qdd)
        assert np.array_equal(r.group("q"), single.q) and np.array_equal(r.group("effort"), single.effort)
    # references on different grids cannot share a batch: every id gets the error, none is lost
    sim.batch.outbox.clear()
    bad = items[:2]
    bad[1] = ("r1", refs[1].t * 1.1, bad[1][2])
    sim.batch.on_batch(wire.encode(wire.pack_batch("trajectory_request", bad, list(robot.joint_names))))
    errors = [wire.decode(m) for m in sim.batch.outbox]
    assert [e.id for e in errors] == ["r0", "r1"] and all(e.meta["status"] == "error" for e in errors)
    assert "share one time grid" in errors[0].meta["detail"]


def test_the_sim_wakes_to_flush_only_while_results_wait_for_their_reader(ros, monkeypatch):
    from dmp_learning.nodes.sim import Sim

    sim = ros(Sim, "mode:=batch")
    assert sim.batch.flush_timer.is_canceled()               # idle: nothing to flush, no wake-ups
    readers, published = [0], []
    monkeypatch.setattr(sim.batch.result_pub, "get_subscription_count", lambda: readers[0])
    monkeypatch.setattr(sim.batch.result_pub, "publish", published.append)
    sim.batch.on_batch(b"not a request")                     # answered with an error, which must wait for a reader
    assert len(sim.batch.outbox) == 1 and not sim.batch.flush_timer.is_canceled()
    sim.batch.flush()
    assert published == [] and not sim.batch.flush_timer.is_canceled()
    readers[0] = 1
    sim.batch.flush()
    assert len(published) == 1 and not sim.batch.outbox and sim.batch.flush_timer.is_canceled()
