"""Issue 4 over real DDS: learner, generator and simulator workers as separate processes."""
import numpy as np
import pytest

from rosproc import Proc, client_node, pick_domain_id, ros_env, wait_for


@pytest.fixture(scope="module")
def short_model(tmp_path_factory):
    """A 4 s taught circle fitted at 50 Hz with 15 kernels: the pipeline of the demo, but quick."""
    from dmp_learning.demonstration import fit_recording
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.teach import circle_demonstration

    robot = load_robot("wam7")
    t, q = circle_demonstration(robot, duration=4.0, hold=0.5, seed=3)
    path = tmp_path_factory.mktemp("model") / "short.yaml"
    fit_recording(t, q, n_basis=15, rate=50.0, joint_names=list(robot.joint_names),
                  metadata={"robot": "wam7"}).dmp.save(path)
    return path


@pytest.fixture
def env(tmp_path):
    return ros_env(tmp_path, pick_domain_id())


def test_three_updates_two_workers_logged_to_mcap(tmp_path, env, short_model):
    out = tmp_path / "run"
    sims = [Proc(f"sim{i}", ["sim", "--ros-args", "-r", f"__ns:=/sim{i}", "-p", f"seed:={i}"], env, tmp_path)
            for i in (1, 2)]
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}"], env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "n_updates:=3", "-p", "seed:=2", "-p", "variance:=4.0",
                               "-p", "coordination:=cmu"], env, tmp_path)
    try:
        assert learner.wait(timeout=120) == 0, learner.log()
    finally:
        codes = [learner.stop(), gen.stop()] + [s.stop() for s in sims]
    assert codes == [0, 0, 0, 0], learner.log()
    for name in ("summary.md", "learned.yaml", "checkpoint.npz", "learning_curve.png"):
        assert (out / name).is_file(), name

    from dmp_learning.bags.reader import Bag
    bag = Bag(out / "rollouts")
    assert not bag.warnings
    assert bag.counts["/run_config"] == 1
    # 3 updates x (10 explorations + noise-free) + the final noise-free evaluation
    assert bag.counts["/rollouts"] == 3 * 11 + 1 and bag.counts["/updates"] == 4
    rollouts = [m for *_, m in bag.messages(["/rollouts"])]
    assert {(r.update, r.index) for r in rollouts} == {(u, k) for u in range(3) for k in range(11)} | {(3, 0)}
    assert all(r.status == "ok" for r in rollouts)
    assert {r.worker for r in rollouts} == {"/sim1", "/sim2"}          # both workers received rollouts
    r0 = rollouts[0]
    n = r0.n_steps
    assert r0.n_dof == 7 and len(r0.q) == n * 7 and len(r0.effort) == n * 7 and len(r0.cost) == n
    assert np.isclose(r0.total_cost, np.sum(r0.cost)) and len(r0.theta) == 7 * 15
    assert len(r0.noise) == len(r0.parameters) == r0.r * 15
    updates = [m for *_, m in bag.messages(["/updates"])]
    costs = [u.noise_free_cost for u in updates]
    assert costs[-1] < costs[0], costs                                   # seeded short run improves
    assert all(len(u.k_co) == 7 * u.r for u in updates) and len(updates[0].rollout_costs) == 10
    import yaml
    cfg = yaml.safe_load(next(m for *_, m in bag.messages(["/run_config"])).yaml)
    assert cfg["coordination"] == "cmu" and cfg["n_rollouts"] == 10 and cfg["eta"] == 20.0

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next((out / "rollouts").glob("*.mcap")), "rb") as fh:
        topics = [c.topic for _, c, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
                  .iter_decoded_messages()]
    assert topics.count("/rollouts") == 34 and topics.count("/updates") == 4


def test_generator_refuses_unsafe_weights_and_does_not_execute(tmp_path, env, short_model):
    from std_msgs.msg import Float64MultiArray

    from dmp_learning import wire
    from dmp_learning.dmp import Dmp
    from dmp_learning.nodes.common import REQUEST_DEPTH, bulk_qos

    dmp = Dmp.load(short_model)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}"], env, tmp_path)
    executed, replies = [], []
    try:
        with client_node(env, "fake_worker") as (node, spin):
            node.create_subscription(Float64MultiArray, "/w/batch/request", lambda m: executed.append(wire.from_msg(m)),
                                     bulk_qos())
            node.create_subscription(Float64MultiArray, "/rollout/result", lambda m: replies.append(wire.from_msg(m)),
                                     bulk_qos(REQUEST_DEPTH))
            pub = node.create_publisher(Float64MultiArray, "/rollout/request", bulk_qos(REQUEST_DEPTH))
            assert wait_for(lambda: pub.get_subscription_count() > 0, 20, spin)
            cases = {"safe": dmp.theta, "huge": dmp.theta * 1e6, "nan": np.where(dmp.theta > 0, np.nan, dmp.theta),
                     "short": dmp.theta[:, :5]}
            for name, theta in cases.items():
                pub.publish(wire.to_msg(wire.pack("rollout_request", name, {"theta": np.reshape(theta, (1, -1))},
                                                  list(dmp.joint_names), worker="/w")))
            assert wait_for(lambda: len(executed) + len(replies) == 4, 20, spin)
            spin(0.5)
    finally:
        code = gen.stop()
    assert code == 0
    assert [p.id for p in executed] == ["safe"]
    q = executed[0].group("q")
    assert np.allclose(q, dmp.rollout(from_rest=True)[0])       # a robot is started from rest
    refused = {p.id: p.meta["detail"] for p in replies}
    assert set(refused) == {"huge", "nan", "short"} and all(p.meta["status"] == "refused" for p in replies)
    assert "beyond the limit" in refused["huge"] and "NaN" in refused["nan"] and "expected" in refused["short"]


def test_learner_without_workers_stops_cleanly(tmp_path, env, short_model):
    out = tmp_path / "idle"
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "no_worker_timeout:=3.0"], env, tmp_path)
    code = learner.wait(timeout=30)
    learner.stop()
    assert code == 1
    assert "the generator is not up" in learner.log() and "stopping with everything done so far saved" in learner.log()
    assert (out / "rollouts" / "metadata.yaml").is_file()          # the bag was closed cleanly


def test_learner_rejects_model_of_another_robot(tmp_path, env, short_model):
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", "robot:=panda",
                               "-p", f"output:={tmp_path / 'x'}"], env, tmp_path)
    assert learner.wait(timeout=30) == 2
    learner.stop()
    assert "not panda's" in learner.log()


def test_realtime_mode_streams_to_a_robot_driver(tmp_path, env, short_model):
    """A robot driven in real time: the generator streams points and records its joint states."""
    out = tmp_path / "rt"
    sim = Proc("robot", ["sim", "--ros-args", "-r", "__ns:=/wam", "-p", "mode:=realtime", "-p", "publish_rate:=250.0"],
               env, tmp_path)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}", "-p", "mode:=realtime",
                             "-p", "workers:=[/wam]"], env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "n_updates:=1", "-p", "n_rollouts:=2", "-p", "workers:=[/wam]",
                               "-p", "max_in_flight:=1",
                               "-p", "variance:=4.0", "-p", "coordination:=none"], env, tmp_path)
    try:
        assert learner.wait(timeout=90) == 0, learner.log() + gen.log()
    finally:
        codes = [learner.stop(), gen.stop(), sim.stop()]
    assert codes == [0, 0, 0]
    from dmp_learning.bags.reader import Bag
    from dmp_learning.dmp import Dmp
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 3 + 1 and all(r.status == "ok" and r.worker == "/wam" for r in rolls)
    dmp = Dmp.load(short_model)
    noise_free = next(r for r in rolls if r.update == 1)
    q = np.asarray(noise_free.q).reshape(-1, 7)
    # The robot followed the streamed reference.  Bound: the realtime sim advances in clock ticks and the
    # states are resampled from their arrival times, so scheduling jitter of up to ~50 ms on a loaded 2-core
    # machine, at this 4 s loop's joint speeds (<= 0.3 rad/s), allows 0.015 rad; 0.03 rad leaves a margin.
    assert q.shape == (dmp.n_steps, 7)
    assert np.max(np.abs(q - Dmp.load(out / "learned.yaml").rollout()[0])) < 0.03


def test_dual_strategy_executes_through_the_generator(tmp_path, env, short_model):
    """Model files have no second kernel layer; the generator adds the one the dual strategy explores."""
    out = tmp_path / "dual"
    sim = Proc("sim", ["sim", "--ros-args", "-r", "__ns:=/sim1"], env, tmp_path)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}"], env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "n_updates:=2", "-p", "strategy:=dual", "-p", "variance:=100.0",
                               "-p", "coordination:=none"], env, tmp_path)
    try:
        assert learner.wait(timeout=90) == 0, learner.log()
    finally:
        codes = [learner.stop(), gen.stop(), sim.stop()]
    assert codes == [0, 0, 0]
    from dmp_learning.bags.reader import Bag
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 2 * 11 + 1 and all(r.status == "ok" for r in rolls)
    assert all(len(r.theta_e) == 7 * 5 for r in rolls)
