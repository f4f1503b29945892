"""Faults with real processes: SIGKILL mid-update and resume, a sim or generator killed, a late worker, a burst
of bad requests, a recorder killed (the fuzzed safety gate and bags: unit/test_reliability.py)."""
import signal
from collections import Counter

import numpy as np
import pytest

from rosproc import (Proc, batch_worker, client_node, generator_of, pick_domain_id, ros_env, taught_model, wait_for,
                     wait_for_workers)


@pytest.fixture(scope="module")
def short_model(tmp_path_factory):
    return taught_model(tmp_path_factory.mktemp("model") / "short.yaml", seed=4)


def start_workers(tmp_path, env, model, n_workers=1):
    """``n_workers`` batch workers: [[sim, generator], ...]."""
    return [batch_worker(i, model, env, tmp_path) for i in range(1, n_workers + 1)]


def stop_all(workers):
    return [p.stop() for pair in workers for p in pair]


def learner(tmp_path, env, model, out, name, updates=6, **params):
    extra = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    return Proc(name, ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}",
                       "-p", f"n_updates:={updates}", "-p", "seed:=5", "-p", "variance:=4.0", "-p", "robot:=wam7",
                       *extra], env, tmp_path)


def test_sigkill_mid_update_then_resume_gives_the_uninterrupted_result(tmp_path, short_model):
    """The check: with noise-free simulators a rollout depends only on its weights, so a resumed run must
    reproduce the uninterrupted run's noise-free cost at every update and its learned weights exactly
    (to rounding), and every (update, rollout) must be logged exactly once across the bag segments.  The kill
    comes when the first result of update 3 is on the wire (the others are still to come), not after a time,
    so it falls inside update 3 however fast or loaded the machine is."""
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.bags.reader import Bag
    from dmp_learning.bags.runs import load_run
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import RESULT_QOS
    from dmp_learning.runtime import wire

    env = ros_env(tmp_path, pick_domain_id())
    workers = start_workers(tmp_path, env, short_model)
    try:
        ref = learner(tmp_path, env, short_model, tmp_path / "ref", "ref")
        assert ref.wait(timeout=120) == 0, ref.log()
        ref.stop()
        crash_out = tmp_path / "crash"
        with client_node(env, "spy") as (node, spin):
            results = []
            node.create_subscription(Float64MultiArray, "/rollout/result", lambda m: results.append(
                wire.from_msg(m)), RESULT_QOS)
            assert wait_for(lambda: node.count_publishers("/rollout/result") > 0, 30, spin)
            first = learner(tmp_path, env, short_model, crash_out, "first")
            # job ids are <run>-u<update>-k<rollout>, request ids <job id>.<attempt>
            in_update_3 = lambda: any("-u3-" in r.id and r.meta.get("status") == "ok" for r in results)
            assert wait_for(in_update_3, 90, spin), first.log()
        first.popen.send_signal(signal.SIGKILL)
        first.popen.wait()
        first.stop()
        assert not (crash_out / "rollouts" / "metadata.yaml").exists()   # the bag was never closed
        # what the killed learner had in flight is sent again as new requests, executed at once: none waits
        # for the rollout timeout (set far above any rollout's time, so only a request never executed reaches it)
        second = learner(tmp_path, env, short_model, crash_out, "second", rollout_timeout=120.0)
        assert second.wait(timeout=240) == 0, second.log()
        second.stop()
    finally:
        codes = stop_all(workers)
    assert codes == [0, 0]
    assert "resuming at update" in second.log()
    assert "timed out" not in second.log(), second.log()
    a, b = load_run(tmp_path / "ref"), load_run(crash_out)
    assert list(b.update) == list(a.update) == list(range(7))
    assert np.allclose(b.cost, a.cost, rtol=1e-9, atol=0), (a.cost, b.cost)
    assert np.allclose(Dmp.load(crash_out / "learned.yaml").theta, Dmp.load(tmp_path / "ref" / "learned.yaml").theta,
                       rtol=1e-9, atol=1e-12)
    logged = Counter()
    for seg in sorted(crash_out.glob("rollouts*")):
        for *_, m in Bag(seg).messages(["/rollouts"]):
            logged[int(m.update), int(m.index)] += 1
    assert set(logged.values()) == {1}, [k for k, v in logged.items() if v > 1]
    assert len(logged) == 6 * 11 + 1


def test_worker_killed_mid_run_and_late_worker(tmp_path, short_model):
    """Once both workers have executed rollouts, worker 1 (its sim and its generator) dies with SIGKILL, maybe
    mid-rollout (it falls silent, and the learner sends what it had elsewhere), worker 2 is stopped, and a
    third worker joins late: the run completes on it, every rollout executed.  Stopping worker 2 makes the
    late worker needed, and the kill waits until workers 1 and 2 have each executed a rollout, so the test does
    not depend on how fast the machine is or on which worker the learner heard of first."""
    UPDATES = 8
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.nodes.generator import ANNOUNCE_QOS, RESULT_QOS
    from dmp_learning.runtime import wire

    env = ros_env(tmp_path, pick_domain_id())
    workers = start_workers(tmp_path, env, short_model, n_workers=2)
    wait_for_workers(env, ["/generator_1", "/generator_2"])
    late = None
    out = tmp_path / "faults"
    lrn = None
    try:
        with client_node(env, "spy") as (node, spin):
            ids, done = {}, []
            node.create_subscription(Float64MultiArray, "/rollout/workers", lambda m: ids.setdefault(
                wire.from_msg(m).meta["name"], wire.from_msg(m).id), ANNOUNCE_QOS)
            node.create_subscription(Float64MultiArray, "/rollout/result",
                                     lambda m: done.append(wire.from_msg(m).meta), RESULT_QOS)
            assert wait_for(lambda: {"/generator_1", "/generator_2"} <= set(ids), 20, spin)
            lrn = learner(tmp_path, env, short_model, out, "learner", updates=UPDATES, rollout_timeout=5.0)
            executed = lambda name: any(r.get("status") == "ok" and r.get("worker") == ids[name] for r in done)
            assert wait_for(lambda: executed("/generator_1") and executed("/generator_2"), 60, spin), lrn.log()
        for proc in workers[0]:                             # a worker dies, maybe mid-rollout
            proc.popen.send_signal(signal.SIGKILL)
            proc.popen.wait()
        sim2_code = [p.stop() for p in workers[1]]          # another leaves
        late = batch_worker(3, short_model, env, tmp_path)  # and a worker joins late
        assert lrn.wait(timeout=150) == 0, lrn.log()
    finally:
        codes = [lrn.stop() if lrn else None] + [p.stop() for p in late or []]
        for proc in workers[0] + workers[1]:
            proc.stop()
    assert codes == [0] * 3 and sim2_code == [0, 0], codes
    from dmp_learning.bags.reader import Bag
    used = Counter(m.worker for *_, m in Bag(out / "rollouts").messages(["/rollouts"]))
    assert {"/generator_1", "/generator_2", "/generator_3"} <= set(used), used
    statuses = Counter(m.status for *_, m in Bag(out / "rollouts").messages(["/rollouts"]))
    assert statuses == {"ok": UPDATES * 11 + 1}


def test_generator_killed_and_restarted_executes_no_request_twice(tmp_path, short_model):
    """SIGKILL the only generator mid-run and start it again: the learner notices the silent worker, sends
    what it had there again as new requests to the new process, and no request reaches the sim twice (the
    new process ignores what was addressed to the old one; requests are never replayed to it)."""
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.runtime import wire

    env = ros_env(tmp_path, pick_domain_id())
    (sim, gen), = start_workers(tmp_path, env, short_model)
    out = tmp_path / "restart"
    lrn = learner(tmp_path, env, short_model, out, "learner", updates=4, max_in_flight=2)
    seen = []
    restarted = None
    try:
        with client_node(env, "spy") as (node, spin):
            node.create_subscription(Float64MultiArray, "/sim1/batch/request",
                                     lambda m: seen.extend(wire.batch_ids(wire.from_msg(m))),
                                     QoSProfile(depth=100))
            assert wait_for(lambda: "update 1/4" in lrn.log(), 90, spin), lrn.log()
            gen.popen.send_signal(signal.SIGKILL)
            gen.popen.wait()
            before = len(seen)
            restarted = generator_of(1, short_model, env, tmp_path, log_name="generator1_restarted")
            assert wait_for(lambda: lrn.wait(timeout=0) is not None, 150, spin), lrn.log()
            after = len(seen) - before
    finally:
        codes = [lrn.stop(), sim.stop()] + ([restarted.stop()] if restarted else [])
        gen.stop()
    assert codes == [0, 0, 0], lrn.log()
    twice = [rid for rid, n in Counter(seen).items() if n > 1]
    assert not twice, twice
    assert after > 0, "the restarted generator executed nothing"
    from dmp_learning.bags.reader import Bag
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert Counter(m.status for m in rolls) == {"ok": 4 * 11 + 1}


def test_recorder_sigkill_loses_at_most_the_flush_period(tmp_path):
    """The recorder closes an MCAP chunk every 0.5 s: after SIGKILL the bag reads back up to the last one.

    Loss is judged with stamps against stamps: the test listens to the same joint states, and the newest stamp
    it had received when it killed the recorder is compared with the newest stamp in the bag.  The bound is
    the flush period plus one more for the recorder lagging behind the test's own subscriber (both lag alike
    on a loaded machine, which shifts both stamps, not their difference).  The exact bound in messages is
    checked without DDS by test_killed_writer_keeps_every_message_before_its_last_flush.
    """
    from sensor_msgs.msg import JointState

    env = ros_env(tmp_path, pick_domain_id())
    sim = Proc("sim", ["sim", "--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=500.0"], env, tmp_path)
    bag = tmp_path / "killed"
    rec = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={bag}", "-p", "start_mode:=immediate"],
               env, tmp_path)
    seen = []
    try:
        with client_node(env, "listener") as (node, spin):
            node.create_subscription(JointState, "/joint_states",
                                     lambda m: seen.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
                                     10000)
            assert wait_for(lambda: seen and (bag / "killed.mcap").exists()
                            and (bag / "killed.mcap").stat().st_size > 50_000, 60, spin)
            wait_for(lambda: False, 2.0, spin)                  # keep listening for 2 s more
            rec.popen.send_signal(signal.SIGKILL)
            newest_seen = seen[-1]
            rec.popen.wait()
            rec.stop()
    finally:
        assert sim.stop() == 0
    from dmp_learning.bags.reader import Bag, joint_states
    b = Bag(bag)
    assert any("no metadata.yaml" in w for w in b.warnings)
    t, _, q, _, _ = joint_states(b, absolute=True)
    assert len(t) > 500 and np.all(np.diff(t) > 0)
    # every recorded message is one the sim sent (the listener hears it only from when it matched)
    assert {s for s in t.tolist() if seen[0] <= s <= newest_seen} <= set(seen)
    flush_period_ns = 500_000_000
    assert newest_seen - t[-1] < 2 * flush_period_ns, f"{(newest_seen - t[-1]) * 1e-9:.3f} s of stamps lost"


def test_generator_process_survives_a_burst_of_bad_requests(tmp_path, short_model):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import REQUEST_QOS, RESULT_QOS
    from dmp_learning.runtime import wire
    from test_ros_learning import announced_worker

    env = ros_env(tmp_path, pick_domain_id())
    dmp = Dmp.load(short_model)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}", "-p", "controller:=/w",
                             "-p", "robot:=wam7"],
               env, tmp_path)
    executed, replies = [], []
    try:
        with client_node(env, "fuzzer") as (node, spin):
            node.create_subscription(Float64MultiArray, "/w/batch/request",
                                     lambda m: executed.extend(wire.batch_ids(wire.from_msg(m))), RESULT_QOS)
            node.create_subscription(Float64MultiArray, "/rollout/result", lambda m: replies.append(wire.from_msg(m)),
                                     RESULT_QOS)
            pub = node.create_publisher(Float64MultiArray, "/rollout/request", REQUEST_QOS)
            worker = announced_worker(node, spin).id
            assert wait_for(lambda: pub.get_subscription_count() > 0, 20, spin)
            rng = np.random.default_rng(0)
            from dmp_learning.robot.model import load_robot
            from dmp_learning.runtime.reference import ReferenceGenerator
            from dmp_learning.runtime.safety import Limits, Refused
            same_gate = ReferenceGenerator(dmp, Limits.from_robot(load_robot("wam7")))
            expected_refused = set()
            for i in range(40):
                theta = dmp.theta * rng.choice([1.0, 1e3, np.nan, np.inf]) + rng.normal(size=dmp.theta.shape)
                try:
                    same_gate.reference(theta)
                except Refused:
                    expected_refused.add(f"r{i}")
                pub.publish(wire.to_msg(wire.pack("rollout_request", f"r{i}", {"theta": theta.reshape(1, -1)},
                                                  list(dmp.joint_names), worker=worker)))
            junk = Float64MultiArray()                      # malformed layouts: ignored, not fatal
            junk.layout.dim = [MultiArrayDimension(label="garbage", size=3, stride=3)]
            junk.data = [1.0, 2.0]
            pub.publish(junk)
            pub.publish(Float64MultiArray())
            pub.publish(wire.to_msg(wire.pack("rollout_request", "ok", {"theta": dmp.theta.reshape(1, -1)},
                                              list(dmp.joint_names), worker=worker)))
            refused = lambda: {p.id for p in replies if p.meta["status"] == "refused"}
            assert wait_for(lambda: "ok" in executed and len(refused()) >= len(expected_refused), 30, spin)
            spin(0.5)
            assert gen.running()
    finally:
        code = gen.stop()
    assert code == 0
    # every unsafe request refused, none executed; the worker's topic keeps the last 5 trajectories (a worker
    # has at most 2 in flight), so of a burst of safe ones only the latest are guaranteed to arrive
    assert len(expected_refused) > 10 and refused() == expected_refused
    assert not set(executed) & expected_refused and "ok" in executed
    assert "ignored a malformed rollout request" in gen.log()
