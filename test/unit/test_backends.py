"""The generator's decisions without ROS: the worker's handling of the learner's requests, and each controller
interface's backend (batch sim, FollowJointTrajectory action, joint_trajectory topic) driven through stand-ins
for its ROS entities (test/support/backends.py)."""
import numpy as np
import pytest
from backends import (WAM, Client, Clock, GoalHandle, Log, Messages, Publisher, Timer, decoded, joint_state,
                      request, settings)

from dmp_learning.runtime import wire
from dmp_learning.runtime.backends import Backend
from dmp_learning.runtime.backends.action import ActionBackend
from dmp_learning.runtime.backends.batch import BATCH_QUIET, BatchBackend
from dmp_learning.runtime.backends.robot import STATE_WAIT
from dmp_learning.runtime.backends.topic import TopicBackend
from dmp_learning.runtime.worker import Answers, Worker


@pytest.fixture(scope="module")
def gate(short_model):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.robot.model import load_robot
    from dmp_learning.runtime import safety
    from dmp_learning.runtime.reference import ReferenceGenerator

    robot = load_robot("wam7")
    return ReferenceGenerator(Dmp.load(short_model).reordered(robot.joint_names), safety.Limits.from_robot(robot))


class Taken(Backend):
    """A backend that keeps what the worker hands it."""
    interface = "test"

    def __init__(self):
        self.taken, self.canceled = [], []

    def ready(self):
        return True

    def take(self, rid, ref, last=False):
        self.taken.append((rid, ref, last))

    def cancel(self, rid, why):
        self.canceled.append(rid)


def statuses(answers):
    return [(p.id, p.meta["status"]) for p in decoded(answers.outbox)]


# ------------------------------------------------------------------------------------------------ the worker

def test_the_worker_executes_each_request_id_once_and_only_those_addressed_to_it(gate):
    log = Log()
    answers = Answers("me", WAM, Publisher(readers=0), log)
    backend = Taken()
    worker = Worker(gate, answers, backend, log)
    theta = gate.dmp.theta
    worker.on_request(request("r1", theta, "someone-else"))
    assert backend.taken == [] and statuses(answers) == []
    worker.on_request(request("r1", theta, "me", last=1))
    worker.on_request(request("r1", theta, "me"))          # a resend: accepted again, not executed again
    assert [(rid, last) for rid, _, last in backend.taken] == [("r1", True)]
    assert statuses(answers) == [("r1", "accepted"), ("r1", "accepted")]
    np.testing.assert_array_equal(backend.taken[0][1].q, gate.reference(theta).q)
    worker.on_request(wire.encode(wire.pack("rollout_cancel", "r1", {}, WAM, worker="me")))
    assert backend.canceled == ["r1"]


def test_the_worker_refuses_weights_of_the_wrong_size_and_ignores_garbage(gate):
    log = Log()
    answers = Answers("me", WAM, Publisher(readers=0), log)
    backend = Taken()
    worker = Worker(gate, answers, backend, log)
    worker.on_request(request("bad", np.zeros(5), "me"))
    assert statuses(answers) == [("bad", "accepted"), ("bad", "refused")] and backend.taken == []
    assert "theta has 5 values" in decoded(answers.outbox)[-1].meta["detail"]
    worker.on_request(b"\x00\x01 not a packet")
    assert log.said("ignored a malformed rollout request", "error") and len(answers.outbox) == 2


def test_answers_wait_for_the_learners_subscription():
    results = Publisher(readers=0)
    answers = Answers("me", WAM, results, Log())
    answers.answer("r1", "accepted")
    assert results.sent == [] and len(answers.outbox) == 1
    results.readers = 1
    answers.flush()
    assert len(results.sent) == 1 and not answers.outbox


# ------------------------------------------------------------------------------------------------- batch

def batch_backend(sim_readers=1):
    clock = Clock(0.0)
    answers = Answers("me", WAM, Publisher(readers=0), Log())
    to_sim = Publisher(readers=sim_readers)
    backend = BatchBackend(WAM, answers, to_sim, lambda: 1, "/w/batch/request", Log(), Timer, clock=clock)
    return backend, answers, to_sim, clock


def test_batch_references_that_come_together_go_to_the_sim_as_one_request(gate):
    backend, answers, to_sim, clock = batch_backend()
    refs = [gate.reference(gate.dmp.theta + k) for k in range(3)]
    for k, ref in enumerate(refs):
        backend.take(f"r{k}", ref)
    assert to_sim.sent == [] and backend.batch_timer.resets == 3
    backend.send_batch()                                   # too soon after the last request: more may come
    assert to_sim.sent == []
    clock.t += 2 * BATCH_QUIET
    backend.send_batch()
    (pkt,) = [wire.decode(m) for m in to_sim.sent]
    assert wire.batch_ids(pkt) == ["r0", "r1", "r2"]
    _, q, _, qdd = wire.split_batch(pkt, ("q", "qd", "qdd"))
    assert all(np.array_equal(q[k], r.q) and np.array_equal(qdd[k], r.qdd) for k, r in enumerate(refs))
    backend.take("r9", refs[0], last=True)                 # marked last: sent at once, alone
    assert len(to_sim.sent) == 2 and wire.decode(to_sim.sent[1]).id == "r9"


def test_batch_requests_without_a_sim_are_lost_and_those_of_a_sim_that_left_too(gate):
    backend, answers, to_sim, _ = batch_backend(sim_readers=0)
    assert not backend.ready()
    backend.take("r0", gate.reference(gate.dmp.theta))
    assert statuses(answers) == [("r0", "lost")] and "no simulator on /w/batch/request" in \
        decoded(answers.outbox)[0].meta["detail"]
    to_sim.readers = 1
    backend.take("r1", gate.reference(gate.dmp.theta), last=True)
    to_sim.readers = 0
    backend.poll()
    assert statuses(answers)[-1] == ("r1", "lost") and backend.in_sim == {} and backend.commanded == {}


def test_batch_results_are_relayed_with_the_commanded_reference_or_failed_with_the_sims_reason(gate):
    backend, answers, to_sim, _ = batch_backend()
    ref = gate.reference(gate.dmp.theta)
    backend.take("r0", ref, last=True)
    backend.take("r1", ref, last=True)
    rng = np.random.default_rng(0)
    executed = {"t": ref.t, **{n: rng.standard_normal(ref.q.shape) for n in ("q", "qd", "qdd", "effort")}}
    backend.on_result(wire.encode(wire.pack("trajectory_result", "r0", executed, WAM, status="ok", batch=2)))
    backend.on_result(wire.encode(wire.pack("trajectory_result", "r1", {}, WAM, status="error", detail="diverged")))
    backend.on_result(wire.encode(wire.pack("trajectory_result", "r1", executed, WAM, status="ok")))   # given up
    ok, failed = decoded(answers.outbox)
    assert ok.meta["status"] == "ok" and ok.meta["batch"] == "2"
    for name in ("q", "qd", "qdd", "effort"):
        np.testing.assert_array_equal(ok.group(name), executed[name])
    for name, cmd in (("q_cmd", ref.q), ("qd_cmd", ref.qd), ("qdd_cmd", ref.qdd)):
        np.testing.assert_array_equal(ok.group(name), cmd)
    assert failed.id == "r1" and failed.meta["status"] == "failed" and "diverged" in failed.meta["detail"]


# ------------------------------------------------------------------------------------- robots: action, topic

def robot_backend(kind, gen, clock, cm_client=None, **changed):
    answers = Answers("me", WAM, Publisher(readers=0), Log())
    common = (gen, WAM, answers, settings(**changed), clock, Log(), Messages(), "joint_states",
              type("Watch", (), {"poll": lambda self: {}})(), "jtc")
    manager = {"manager": "controller_manager", "cm_client": cm_client, "cm_request": object} if cm_client else {}
    if kind == "action":
        client = Client()
        return ActionBackend(*common, client=client, target="jtc/follow_joint_trajectory", **manager), answers, client
    publisher = Publisher()
    return (TopicBackend(*common, publisher=publisher, target="jtc/joint_trajectory",
                         state_topic="jtc/controller_state", state_publishers=lambda: 1, **manager), answers, publisher)


def at_rest(backend, clock, q):
    """Joint states of an arm at rest at ``q`` up to now."""
    for k in range(5, -1, -1):
        backend.on_state(joint_state(clock() - 0.01 * k, WAM, q))


@pytest.mark.parametrize("kind", ["action", "topic"])
def test_an_arm_away_from_the_start_is_approached_first_stamped_ahead_only_on_the_topic(gate, kind):
    clock = Clock()
    backend, answers, link = robot_backend(kind, gate, clock)
    ref = gate.reference(gate.dmp.theta)
    assert not backend.ready()                              # no joint states yet
    at_rest(backend, clock, ref.q[0] + 0.05)
    assert backend.ready()
    backend.take("r1", ref)
    backend.tick()
    assert backend.current.phase == "approach"
    sent = link.goals[0].goal.trajectory if kind == "action" else link.sent[0]
    np.testing.assert_allclose(sent.q[-1], ref.q[0], atol=1e-12)
    np.testing.assert_allclose(sent.q[0], ref.q[0] + 0.05, atol=1e-12)
    assert sent.start == (0.0 if kind == "action" else pytest.approx(clock() + 0.2))


@pytest.mark.parametrize("kind", ["action", "topic"])
def test_an_arm_at_the_start_gets_the_rollout_stamped_start_delay_ahead(gate, kind):
    clock = Clock()
    backend, answers, link = robot_backend(kind, gate, clock, start_delay=0.3)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    backend.take("r1", ref)
    backend.tick()
    assert backend.current.phase == "rollout"
    sent = link.goals[0].goal.trajectory if kind == "action" else link.sent[0]
    assert sent.start == pytest.approx(clock() + 0.3)
    np.testing.assert_array_equal(sent.q[:len(ref.q)], ref.q)


def test_a_moving_arm_fails_the_rollout_after_the_state_wait(gate):
    clock = Clock()
    backend, answers, link = robot_backend("topic", gate, clock)
    ref = gate.reference(gate.dmp.theta)
    for k in range(5, -1, -1):                              # 0.5 rad/s on the first joint
        backend.on_state(joint_state(clock() - 0.01 * k, WAM, ref.q[0] + np.r_[-0.005 * k, np.zeros(6)]))
    backend.take("r1", ref)
    backend.tick()
    assert backend.current.phase == "start" and link.sent == [] and statuses(answers) == []
    clock.t += STATE_WAIT + 0.1
    at_rest_q = ref.q[0]
    for k in range(5, -1, -1):
        backend.on_state(joint_state(clock() - 0.01 * k, WAM, at_rest_q + np.r_[-0.005 * k, np.zeros(6)]))
    backend.tick()
    ((rid, status),) = statuses(answers)
    assert (rid, status) == ("r1", "failed") and "the arm is moving" in decoded(answers.outbox)[0].meta["detail"]


def test_another_clients_goal_is_waited_for_never_preempted(gate):
    clock = Clock()
    backend, answers, client = robot_backend("action", gate, clock, busy_timeout=1.5)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    status = lambda goal_id, code: type("S", (), {"goal_info": type("I", (), {"goal_id": type("U", (), {
        "uuid": list(goal_id)})})(), "status": code})()
    backend.on_goal_status(type("A", (), {"status_list": [status(bytes(range(16)), 2)]})())   # EXECUTING
    backend.take("r1", ref)
    backend.tick()
    assert client.goals == [] and backend.current.waiting.startswith("another client's goal")
    clock.t += 1.6
    at_rest(backend, clock, ref.q[0])
    backend.tick()
    assert client.goals == [] and statuses(answers) == [("r1", "failed")]
    assert "it is not preempted" in decoded(answers.outbox)[0].meta["detail"]


def test_a_rejected_goal_waits_for_the_controllers_state_and_an_inactive_one_pauses_the_worker(gate):
    clock = Clock()
    manager = Client()
    backend, answers, client = robot_backend("action", gate, clock, cm_client=manager)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    backend.take("r1", ref)
    backend.take("r2", ref)
    backend.tick()
    client.goals[0].future.set(GoalHandle(accepted=False))
    backend.tick()
    assert backend.current.phase == "verdict" and len(manager.calls) == 1
    controllers = type("R", (), {"controller": [type("C", (), {"name": "jtc", "state": "inactive"})()]})()
    manager.calls[0].set(controllers)
    backend.tick()
    got = dict(statuses(answers))
    assert got == {"r1": "paused", "r2": "paused"} and backend.paused.startswith("controller jtc is inactive")
    assert "goal rejected by jtc/follow_joint_trajectory" in decoded(answers.outbox)[-1].meta["detail"]
    assert not backend.ready() and backend.poll() == {"paused": backend.paused}


def test_an_action_rollout_played_slower_than_sent_fails_with_the_reason(gate):
    clock = Clock()
    backend, answers, client = robot_backend("action", gate, clock)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    backend.take("r1", ref)
    backend.tick()
    cur = backend.current
    handle = GoalHandle()
    client.goals[0].future.set(handle)
    backend.tick()                                          # accepted in time: the lead-in is checked
    assert cur.result is handle.result_future and handle.canceled == 0
    # the controller's desired positions at half speed: the point of time s is reached at 2 s
    for s in np.linspace(0.0, cur.duration / 2, 40):
        q = cur.spline.sample(np.array([s]))[0][0]
        stamp = cur.t0 + 2 * s
        sec = int(stamp)
        fb = type("F", (), {"feedback": type("B", (), {
            "joint_names": WAM, "desired": type("D", (), {"positions": list(q)})(),
            "header": type("H", (), {"stamp": type("T", (), {"sec": sec, "nanosec": int((stamp - sec) * 1e9)})()})()
        })()})()
        client.goals[0].feedback(fb)
    result = type("R", (), {"status": 4, "result": type("X", (), {"error_code": 0, "error_string": ""})()})()
    handle.result_future.set(result)                        # SUCCEEDED
    clock.t = cur.t0 + cur.duration + 0.1
    for t, q in zip(ref.t, ref.q):
        backend.states.add(cur.t0 + t, WAM, q)
    backend.tick()
    ((rid, status),) = statuses(answers)
    assert (rid, status) == ("r1", "failed") and decoded(answers.outbox)[0].meta["detail"].startswith("rollout: ")


def test_the_topic_backend_fails_a_rollout_the_controller_state_does_not_show(gate):
    clock = Clock()
    backend, answers, publisher = robot_backend("topic", gate, clock)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    backend.take("r1", ref)
    backend.tick()
    cur = backend.current
    clock.t = cur.t0 + cur.duration + 0.2                   # past the end and the settle time, no controller_state
    backend.tick()
    ((rid, status),) = statuses(answers)
    assert status == "failed" and "jtc/controller_state did not report the controller" in \
        decoded(answers.outbox)[0].meta["detail"]


@pytest.mark.parametrize("kind", ["action", "topic"])
def test_a_cancel_stops_the_motion_and_fails_the_rollout(gate, kind):
    clock = Clock()
    backend, answers, link = robot_backend(kind, gate, clock)
    ref = gate.reference(gate.dmp.theta)
    at_rest(backend, clock, ref.q[0])
    backend.take("r1", ref)
    backend.take("r2", ref)
    backend.tick()
    handle = GoalHandle()
    if kind == "action":
        link.goals[0].future.set(handle)
        backend.tick()
    backend.cancel("r2", "canceled by the learner")         # waiting in the queue
    backend.cancel("r1", "canceled by the learner")         # under way
    assert dict(statuses(answers)) == {"r1": "failed", "r2": "failed"} and backend.current is None
    if kind == "action":
        assert handle.canceled == 1
    else:
        assert link.sent[-1].kind == "hold"
        np.testing.assert_array_equal(link.sent[-1].q, ref.q[0])
