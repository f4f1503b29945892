"""Learner, generators and simulators (batch workers, or a joint_trajectory_controller) as separate processes
over real DDS."""
import numpy as np
import pytest

from rosproc import Proc, batch_worker, call_until_answered, client_node, taught_model, wait_for


def test_three_updates_two_workers_logged_to_mcap(tmp_path, env, short_model):
    out = tmp_path / "run"
    workers = [p for i in (1, 2) for p in batch_worker(i, short_model, env, tmp_path, sim_args=["-p", f"seed:={i}"])]
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "robot:=wam7",
                               "-p", "workers:=[/generator_1,/generator_2]",     # starts once both are ready
                               "-p", "n_updates:=3", "-p", "seed:=2", "-p", "variance:=4.0",
                               "-p", "coordination:=cmu",
                               "-p", "max_in_flight:=6"], env, tmp_path)    # each worker's share in one batch
    try:
        assert learner.wait(timeout=120) == 0, learner.log()
    finally:
        codes = [learner.stop()] + [p.stop() for p in workers]
    assert codes == [0] * 5, learner.log()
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
    assert {r.worker for r in rollouts} == {"/generator_1", "/generator_2"}   # both workers received rollouts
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


def announced_worker(node, spin, timeout=20):
    """The id a generator announces on /rollout/workers (waits for it)."""
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.nodes.generator import ANNOUNCE_QOS
    from dmp_learning.runtime import wire

    heard = []
    node.create_subscription(Float64MultiArray, "/rollout/workers", lambda m: heard.append(wire.from_msg(m)),
                             ANNOUNCE_QOS)
    assert wait_for(lambda: heard, timeout, spin), "no generator announced itself"
    return heard[-1]


def test_generator_refuses_unsafe_weights_and_does_not_execute(tmp_path, env, short_model):
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import REQUEST_QOS, RESULT_QOS
    from dmp_learning.runtime import wire

    dmp = Dmp.load(short_model)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}", "-p", "controller:=/w",
                             "-p", "robot:=wam7"],
               env, tmp_path)
    executed, replies = [], []
    try:
        with client_node(env, "fake_learner") as (node, spin):
            node.create_subscription(Float64MultiArray, "/w/batch/request", lambda m: executed.append(wire.from_msg(m)),
                                     RESULT_QOS)
            node.create_subscription(Float64MultiArray, "/rollout/result", lambda m: replies.append(wire.from_msg(m)),
                                     RESULT_QOS)
            pub = node.create_publisher(Float64MultiArray, "/rollout/request", REQUEST_QOS)
            worker = announced_worker(node, spin)
            assert worker.meta["name"] == "/generator" and worker.joints == list(dmp.joint_names)
            assert wait_for(lambda: pub.get_subscription_count() > 0, 20, spin)
            cases = {"safe": dmp.theta, "huge": dmp.theta * 1e6, "nan": np.where(dmp.theta > 0, np.nan, dmp.theta),
                     "short": dmp.theta[:, :5]}
            send = lambda name, theta, to: pub.publish(wire.to_msg(wire.pack(
                "rollout_request", name, {"theta": np.reshape(theta, (1, -1))}, list(dmp.joint_names), worker=to)))
            send("elsewhere", dmp.theta, "another-worker")          # addressed to someone else: ignored
            for name, theta in cases.items():
                send(name, theta, worker.id)
            send("safe", dmp.theta, worker.id)                        # a resend of an id it took: not run again
            final = lambda: [p for p in replies if p.meta["status"] != "accepted"]
            assert wait_for(lambda: len(final()) == 3 and len(executed) == 1, 20, spin)
            spin(0.5)
    finally:
        code = gen.stop()
    assert code == 0
    assert [p.id for p in executed] == ["safe"]                       # once, although it was sent twice
    q = executed[0].group("q")
    assert np.allclose(q, dmp.rollout(from_rest=True)[0])               # a robot starts from rest
    refused = {p.id: p.meta["detail"] for p in final()}
    assert set(refused) == {"huge", "nan", "short"} and all(p.meta["status"] == "refused" for p in final())
    assert "beyond the limit" in refused["huge"] and "NaN" in refused["nan"] and "expected" in refused["short"]
    accepted = [p.id for p in replies if p.meta["status"] == "accepted"]
    assert sorted(accepted) == sorted(list(cases) + ["safe"]) and "elsewhere" not in accepted
    assert all(p.meta["worker"] == worker.id for p in replies)


def test_learner_without_workers_stops_cleanly(tmp_path, env, short_model):
    out = tmp_path / "idle"
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "robot:=wam7",
                               "-p", "no_worker_timeout:=3.0"], env, tmp_path)
    code = learner.wait(timeout=30)
    learner.stop()
    assert code == 1
    assert "no generator has announced itself" in learner.log()
    assert "stopping with everything done so far saved" in learner.log()
    assert (out / "rollouts" / "metadata.yaml").is_file()          # the bag was closed cleanly


def test_learner_stops_with_the_reasons_when_no_rollout_of_an_update_executes(tmp_path, env, short_model):
    """A gate that refuses everything (an acceleration limit no movement meets): the learner does not learn
    from penalties alone; it stops with exit code 1 and the reasons, its bag closed and nothing lost."""
    out = tmp_path / "stuck"
    worker = batch_worker(1, short_model, env, tmp_path, generator_args=["-p", "acceleration_limit:=1e-6"])
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "robot:=wam7",
                               "-p", "n_updates:=3"], env, tmp_path)
    try:
        code = learner.wait(timeout=90)
    finally:
        codes = [learner.stop()] + [p.stop() for p in worker]
    assert code == 1 and codes[1:] == [0, 0], learner.log()
    log = learner.log()
    assert "no rollout of update 0 executed" in log and "refused: acceleration of" in log, log
    assert "update 1/" not in log                                       # it did not go on
    from dmp_learning.bags.reader import Bag
    bag = Bag(out / "rollouts")
    assert not bag.warnings and bag.counts["/rollouts"] == 11            # closed cleanly, every rollout logged


def test_learner_rejects_model_of_another_robot(tmp_path, env, short_model):
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", "robot:=panda",
                               "-p", f"output:={tmp_path / 'x'}"], env, tmp_path)
    assert learner.wait(timeout=30) == 2
    learner.stop()
    assert "not panda's" in learner.log()


@pytest.fixture(scope="module")
def quick_model(tmp_path_factory):
    """A 1.5 s taught loop at 50 Hz: rollouts on a (simulated) arm take their real duration."""
    return taught_model(tmp_path_factory.mktemp("model") / "quick.yaml", duration=1.5, n_basis=10, seed=4,
                        hold=0.2, ramp=0.5)


def arm_run(tmp_path, env, model, interface, n_updates=1, faults=None):
    """Learn on ``sim`` in realtime mode (a joint_trajectory_controller) through ``interface``; ``faults(node,
    spin, results)`` may change the arm's parameters while it runs.  Returns the rollouts logged."""
    out = tmp_path / interface
    arm = Proc("arm", ["sim", "--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=250.0"], env, tmp_path)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={model}", "-p", f"interface:={interface}",
                             "-p", "approach_time:=0.5"], env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}",
                               "-p", f"n_updates:={n_updates}", "-p", "n_rollouts:=2", "-p", "max_in_flight:=1",
                               "-p", "variance:=4.0", "-p", "coordination:=none"], env, tmp_path)
    try:
        if faults is not None:
            faults(env)
        assert learner.wait(timeout=150) == 0, learner.log() + gen.log()
    finally:
        codes = [learner.stop(), gen.stop(), arm.stop()]
    assert codes == [0, 0, 0], learner.log() + gen.log() + arm.log()
    from dmp_learning.bags.reader import Bag
    return out, [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])], gen.log()


@pytest.mark.parametrize("interface", ["action", "topic"])
def test_learning_on_a_joint_trajectory_controller(tmp_path, env, quick_model, interface, request):
    """The generator drives the arm as ros2_control's controller is driven, and rebuilds what it executed
    from the joint states.  The topic interface confirms execution from the controller's controller_state,
    whose message type only the full control_msgs has (the ros2_control tree's here)."""
    from dmp_learning.core.dmp import Dmp

    if interface == "topic":
        import ros2control
        request.getfixturevalue("ros2_control")
        env = ros2control.control_env(env)

    out, rolls, _ = arm_run(tmp_path, env, quick_model, interface)
    assert len(rolls) == 3 + 1 and all(r.status == "ok" and r.worker == "/generator" for r in rolls), \
        [(r.status, r.detail) for r in rolls]
    dmp = Dmp.load(quick_model)
    noise_free = next(r for r in rolls if r.update == 1)
    q = np.asarray(noise_free.q).reshape(-1, 7)
    # The arm followed the reference: the sim's computed-torque tracking error on this loop is ~1e-4 rad;
    # the executed trajectory is rebuilt from 250 Hz states by their stamps, which adds at most one state
    # period of interpolation at <= 1.2 rad/s (5 mrad).  0.01 rad leaves a margin, and a reference played
    # late, early or not at all (the arm stays at the start) is off by more than 0.05 rad.
    assert q.shape == (dmp.n_steps, 7)
    assert np.max(np.abs(q - Dmp.load(out / "learned.yaml").rollout(from_rest=True)[0])) < 0.01


def test_rejected_and_aborted_goals_fail_their_rollout_and_the_run_goes_on(tmp_path, env, quick_model):
    """The arm rejects goals (its controller inactive; the worker cannot tell why without controller_manager_msgs),
    then aborts them (a path tolerance no tracking can meet), each for a while; those rollouts fail with the
    controller's reason, the rest run."""
    import threading

    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_msgs.msg import Float64MultiArray

    from dmp_learning.nodes.generator import RESULT_QOS
    from dmp_learning.runtime import wire

    log = []

    def faults(env):
        def inject():
            with client_node(env, "fault_injector") as (node, spin):
                results = []
                node.create_subscription(Float64MultiArray, "/rollout/result",
                                         lambda m: results.append(wire.from_msg(m).meta), RESULT_QOS)
                client = node.create_client(SetParameters, "/sim/set_parameters")
                assert wait_for(lambda: client.service_is_ready(), 30, spin)

                def set_(name, value):
                    typed = (dict(type=ParameterType.PARAMETER_BOOL, bool_value=value) if isinstance(value, bool)
                             else dict(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
                    req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(**typed))])
                    answer = call_until_answered(client, req, spin)
                    assert answer is not None and answer.results[0].successful
                    log.append((name, value))

                done = lambda status, words: any(r.get("status") == status and words in r.get("detail", "")
                                                 for r in results)
                assert wait_for(lambda: done("ok", ""), 60, spin)
                set_("active", False)
                assert wait_for(lambda: done("failed", "rejected"), 30, spin)
                set_("active", True)
                set_("path_tolerance", 1e-7)
                assert wait_for(lambda: done("failed", "PATH_TOLERANCE_VIOLATED"), 30, spin)
                set_("path_tolerance", 0.0)
        thread = threading.Thread(target=inject, daemon=True)
        thread.start()
        faults.thread = thread

    out, rolls, gen_log = arm_run(tmp_path, env, quick_model, "action", n_updates=3, faults=faults)
    faults.thread.join(timeout=30)
    assert [n for n, _ in log] == ["active", "active", "path_tolerance", "path_tolerance"], log
    assert len(rolls) == 3 * 3 + 1
    failed = [r for r in rolls if r.status == "failed"]
    assert any("rejected by joint_trajectory_controller/follow_joint_trajectory" in r.detail for r in failed)
    assert any("PATH_TOLERANCE_VIOLATED" in r.detail and "off the path" in r.detail for r in failed)
    assert sum(r.status == "ok" for r in rolls) >= 4                  # the run went on between and after them


def test_dual_strategy_executes_through_the_generator(tmp_path, env, short_model):
    """Model files have no second kernel layer; the generator adds the one the dual strategy explores."""
    out = tmp_path / "dual"
    worker = batch_worker(1, short_model, env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "robot:=wam7",
                               "-p", "n_updates:=2", "-p", "strategy:=dual", "-p", "variance:=100.0",
                               "-p", "coordination:=none"], env, tmp_path)
    try:
        assert learner.wait(timeout=90) == 0, learner.log()
    finally:
        codes = [learner.stop()] + [p.stop() for p in worker]
    assert codes == [0, 0, 0]
    from dmp_learning.bags.reader import Bag
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 2 * 11 + 1 and all(r.status == "ok" for r in rolls)
    assert all(len(r.theta_e) == 7 * 5 for r in rolls)


def test_a_simulator_of_another_robot_stops_the_run_with_its_reason_and_no_traceback(tmp_path, env, short_model):
    """The WAM model's generator drives a sim started for the panda: the sim rejects every request, the
    learner logs the sim's reason, stops after update 0 (exit 1) instead of updating on NaN costs, and writes
    its summary and learning curve without a traceback."""
    out = tmp_path / "wrong"
    worker = batch_worker(1, short_model, env, tmp_path, sim_args=["-p", "robot:=panda"],
                          generator_args=["-p", "robot:=wam7"])
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={out}",
                               "-p", "robot:=wam7",
                               "-p", "n_updates:=3", "-p", "n_rollouts:=3"], env, tmp_path)
    try:
        code = learner.wait(timeout=90)
    finally:
        codes = [learner.stop()] + [p.stop() for p in worker]
    log = learner.log()
    assert code == 1 and codes[1:] == [0, 0], log
    assert "Traceback" not in log, log
    assert "no rollout of update 0 executed" in log and "simulator:" in log and "panda" in log, log
    assert "update 1/" not in log
    from dmp_learning.bags.reader import Bag
    assert Bag(out / "rollouts").counts["/rollouts"] == 4
    assert "not executed" in (out / "summary.md").read_text() and (out / "learning_curve.png").is_file()


def test_a_speed_scaled_execution_fails_its_rollout_rather_than_being_paired_with_the_reference(tmp_path, env,
                                                                                                quick_model):
    """The arm plays trajectories at 60 % of their speed (a speed-scaled controller: a robot's speed slider).
    Paired by the wall clock, the executed trajectory would be a stretched copy of the reference; the action
    feedback shows the controller's own time base, so the rollout fails with that reason (and its goal is not
    canceled early for running late).  The real controller of this release has no speed scaling."""
    out = tmp_path / "scaled"
    arm = Proc("arm", ["sim", "--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=250.0",
                       "-p", "speed_scaling:=0.6"], env, tmp_path)
    gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={quick_model}", "-p", "interface:=action",
                             "-p", "approach_time:=0.5"], env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={quick_model}", "-p", f"output:={out}",
                               "-p", "n_updates:=0", "-p", "max_in_flight:=1", "-p", "max_attempts:=1"], env, tmp_path)
    try:
        assert learner.wait(timeout=150) == 1, learner.log() + gen.log()
    finally:
        codes = [learner.stop(), gen.stop(), arm.stop()]
    assert codes == [1, 0, 0], gen.log() + arm.log()
    from dmp_learning.bags.reader import Bag
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 1 and rolls[0].status == "failed", [(r.status, r.detail) for r in rolls]
    assert "played the trajectory at another speed" in rolls[0].detail, rolls[0].detail
    assert "no result" not in gen.log()                                  # not canceled for running late
