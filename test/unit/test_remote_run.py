"""The learner's loop without ROS (runtime/remote.py and the classes it drives): requests out, results and costs in,
worker bookkeeping, the external scorer's handshake and the reuse of rollouts a crashed run logged."""
import numpy as np
import pytest

from dmp_learning.bags.reader import Bag
from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime import wire
from dmp_learning.runtime.dispatch import Dispatcher
from dmp_learning.runtime.output import RunOutput
from dmp_learning.runtime.remote import ACK_TIMEOUT, RemoteRun
from dmp_learning.runtime.reuse import LoggedRollouts
from dmp_learning.runtime.run import DmpExecutor, LearningRun
from dmp_learning.runtime.scorer import ExternalScorer
from dmp_learning.runtime.workers import Workers
from dmp_learning.tasks.base import Evaluation, Task

JOINTS = ["a", "b", "c"]
S = 1_000_000_000                                  # ns per s: the loop takes the node clock's nanoseconds


def demo_dmp():
    t = np.linspace(0, 1.0, 51)
    y, _, _ = minimum_jerk(np.zeros(3), np.array([0.6, -0.4, 0.2]), t)
    return Dmp.fit(t, y + 0.05 * np.sin(np.pi * t)[:, None] ** 2, n_basis=6, joint_names=JOINTS)


class Reach(Task):
    name = "reach"

    def evaluate(self, rollout):
        return Evaluation.of({"reach": np.sum((rollout.q - [0.7, -0.3, 0.2]) ** 2, axis=-1)})


class External(Task):
    """What the loop needs of the external task: its timeout, cost topic and how it reads an answer."""
    name, asynchronous, timeout, cost_topic = "external", True, 3.0, "task/cost"

    def costs_from_answer(self, values):
        values = np.asarray(values, dtype=float)
        if values.size != 51:
            raise ValueError(f"expected 51 values, got {values.size}")
        return values


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))

    def has(self, level, part):
        return sum(lv == level and part in text for lv, text in self.lines)


def make_run(n_updates=1, n_rollouts=3, seed=1):
    dmp = demo_dmp()
    cfg = LearnConfig(coordination="none", variance=20.0, cma=False, n_updates=n_updates, n_rollouts=n_rollouts,
                      seed=seed)
    return dmp, LearningRun(Learner(dmp, cfg), Reach(), run_id="r")


def rig(tmp_path, n_updates=1, n_rollouts=3, listed=("auto",), scorer=False, logged=None, no_worker_timeout=60.0,
        **dispatch):
    dmp, run = make_run(n_updates, n_rollouts)
    log = Log()
    output = RunOutput(tmp_path, run, "standard", dmp.n_dof)
    output.open({"task": "reach"}, 0)
    summaries = []                          # the summary itself (and its plot): unit/test_reports.py
    output.summary = lambda elapsed: summaries.append(elapsed) or tmp_path / "summary.md"
    workers = Workers(JOINTS, listed, timeout=3.0, no_worker_timeout=no_worker_timeout, log=log)
    ext = ExternalScorer(External(), JOINTS, "/task/rollout", tmp_path, log) if scorer else None
    checkpoints = []
    remote = RemoteRun(run, output, workers, Dispatcher(**{"timeout": 30.0, "max_in_flight": 2, **dispatch}), ext,
                       LoggedRollouts(logged), checkpoint=lambda: checkpoints.append(run.update), log=log,
                       token="tok", now=0)
    remote.dmp, remote.checkpoints, remote.summaries, remote.log_ = dmp, checkpoints, summaries, log  # for the tests
    return remote


def announce(wid, name, ready=True, joints=JOINTS, **meta):
    return wire.encode(wire.pack("worker", wid, {}, joints, name=name, ready=int(ready), **meta))


def requests(raws):
    return [wire.decode(raw) for raw in raws]


def result(remote, pkt, status="ok", **meta):
    """The worker's answer to request ``pkt``: the DMP rolled out with its weights (executed = commanded)."""
    if status != "ok":
        return wire.encode(wire.pack("rollout_result", pkt.id, {}, JOINTS, status=status, worker=pkt.meta["worker"],
                                     **meta))
    jid = pkt.id.rpartition(".")[0]
    o, = DmpExecutor(remote.dmp).execute([remote.run.job(jid)])
    groups = {"t": o.t, "q": o.q, "qd": o.qd, "qdd": o.qdd, "effort": np.zeros_like(o.q), "q_cmd": o.q_cmd,
              "qd_cmd": o.qd_cmd, "qdd_cmd": o.qdd_cmd}
    return wire.encode(wire.pack("rollout_result", pkt.id, groups, JOINTS, status="ok", worker=pkt.meta["worker"]))


def logged_rollouts(remote):
    """The rollouts in the run's bag (closed first: the loop is over)."""
    remote.output.close()
    return [m for *_, m in Bag(remote.output.folder / "rollouts").messages(["/rollouts"])]


# ------------------------------------------------------------------------------------------ dispatch and results
def test_requests_go_to_the_ready_workers_and_the_answered_update_completes(tmp_path):
    remote = rig(tmp_path)
    remote.announce(announce("w1", "/g1"), 1 * S)
    remote.announce(announce("w2", "/g2"), 1 * S)
    sent = requests(remote.tick(1 * S, reachable=True))
    # 3 explorations + the noise-free rollout, two per worker, each request named <job id>.<token>-<attempt>
    assert sorted(p.id for p in sent) == [f"r-u0-k{k}.tok-1" for k in range(4)]
    assert sorted(p.meta["worker"] for p in sent) == ["w1", "w1", "w2", "w2"]
    # only each worker's last request of the burst is marked, so a batch worker starts on its two at once
    assert [p.meta.get("last") for p in sent] == [None, None, "1", "1"]
    for p in sent:
        assert np.array_equal(p.group("theta").reshape(-1), remote.run.job(p.id[:-6]).theta.reshape(-1))
    for p in sent[:3]:
        assert remote.take_result(result(remote, p), 2 * S, True) == (True, None)
    assert remote.run.update == 0 and remote.checkpoints == []
    assert remote.take_result(result(remote, sent[3]), 2 * S, True) == (True, None)
    assert remote.take_result(result(remote, sent[3]), 2 * S, True) == (False, None)     # a duplicate
    assert remote.tick(3 * S, True) == [] and remote.run.update == 1 and remote.checkpoints == [1]
    assert (tmp_path / "learned.yaml").is_file()
    assert remote.rollouts_done == 4
    remote.announce(announce("w1", "/g1"), 4 * S)                       # w2 falls silent
    last, = requests(remote.tick(4 * S, True))                          # the last step: the noise-free policy
    assert last.id == "r-u1-k0.tok-1"
    remote.take_result(result(remote, last), 5 * S, True)
    assert remote.tick(5 * S, True) == [] and remote.checkpoints == [1, 2] and not remote.done
    remote.announce(announce("w1", "/g1"), 6 * S)
    assert remote.tick(6 * S, True) == [] and remote.done and remote.exit_code == 0
    assert remote.summaries == [6.0] and remote.log_.has("info", "done: cost ") == 1
    remote.output.close()
    bag = Bag(tmp_path / "rollouts")
    stamps = {}
    for _, _, stamp, m in bag.messages(["/rollouts", "/updates"]):
        stamps.setdefault(int(m.update), set()).add(stamp)
    assert stamps == {0: {2 * S}, 1: {5 * S}}         # an update's records share the time of its first result
    rolls = logged_rollouts(remote)
    assert sorted((r.update, r.index) for r in rolls) == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0)]
    assert {r.worker for r in rolls} == {"/g1", "/g2"}


def test_nothing_goes_out_while_requests_and_results_cannot_travel(tmp_path):
    remote = rig(tmp_path)
    remote.announce(announce("w1", "/g1"), 1 * S)
    assert remote.tick(1 * S, reachable=False) == []
    assert len(remote.tick(2 * S, reachable=True)) == 2


def test_a_request_not_confirmed_is_sent_again_unchanged_and_a_confirmed_one_is_not(tmp_path):
    remote = rig(tmp_path, max_in_flight=1)
    remote.announce(announce("w1", "/g1"), 1 * S)
    remote.announce(announce("w2", "/g2"), 1 * S)
    first = requests(remote.tick(1 * S, True))
    accepted = wire.encode(wire.pack("rollout_result", first[0].id, {}, JOINTS, status="accepted",
                                     worker=first[0].meta["worker"]))
    assert remote.take_result(accepted, 1 * S, True) == (False, None)
    later = int((1 + ACK_TIMEOUT + 0.1) * S)
    for raw in (announce("w1", "/g1"), announce("w2", "/g2")):
        remote.announce(raw, later)
    again = requests(remote.tick(later, True))
    assert [(p.id, p.meta["worker"]) for p in again] == [(first[1].id, first[1].meta["worker"])]


def test_replies_to_an_earlier_try_or_another_process_are_not_taken(tmp_path):
    remote = rig(tmp_path)
    remote.announce(announce("w1", "/g1"), 1 * S)
    pkt = requests(remote.tick(1 * S, True))[0]
    for rid in (pkt.id.replace(".tok-", ".old-"), pkt.id[:-1] + "0"):      # another process's, an earlier try's
        lost = wire.encode(wire.pack("rollout_result", rid, {}, JOINTS, status="lost", worker="w1"))
        assert remote.take_result(lost, 2 * S, True) == (False, None)
    assert remote.dispatcher.in_flight == 2 and "w1" in remote.workers.heard
    lost = wire.encode(wire.pack("rollout_result", pkt.id, {}, JOINTS, status="lost", worker="w1"))
    assert remote.take_result(lost, 2 * S, True) == (True, None)         # the current try's: taken
    # its worker is forgotten (it lost its robot): what it held waits for another worker
    assert remote.dispatcher.in_flight == 0 and len(remote.dispatcher.queue) == 4 and remote.workers.heard == {}


def test_a_lost_rollout_runs_elsewhere_and_its_worker_is_not_used_until_it_announces_itself(tmp_path):
    remote = rig(tmp_path, max_in_flight=1)
    remote.announce(announce("w1", "/g1"), 1 * S)
    remote.announce(announce("w2", "/g2"), 1 * S)
    sent = requests(remote.tick(1 * S, True))
    on_w1 = next(p for p in sent if p.meta["worker"] == "w1")
    assert remote.take_result(result(remote, on_w1, "lost", detail="robot gone"), 2 * S, True) == (True, None)
    assert "w1" not in remote.workers.heard and set(remote.dispatcher.workers) == {"w2"}
    assert remote.take_result(result(remote, next(p for p in sent if p is not on_w1)), 2 * S, True)[0]
    retry = requests(remote.tick(2 * S, True))
    assert retry[0].id == on_w1.id[:-1] + "2" and retry[0].meta["worker"] == "w2"


def test_a_paused_worker_gives_its_rollout_back_at_no_cost_to_its_tries_and_gets_no_new_one(tmp_path):
    remote = rig(tmp_path, max_in_flight=1, max_attempts=2)
    remote.announce(announce("w1", "/g1"), 1 * S)
    pkt = requests(remote.tick(1 * S, True))[0]
    paused = result(remote, pkt, "paused", detail="controller inactive")
    assert remote.take_result(paused, 2 * S, True) == (True, None)
    assert remote.log_.has("info", "given back by /g1 (paused: controller inactive)")
    assert remote.workers.heard["w1"].paused == "controller inactive"
    assert remote.tick(3 * S, True) == []                               # paused: nothing sent to it
    assert remote.log_.has("warning", "worker /g1 paused: controller inactive") == 1
    remote.announce(announce("w1", "/g1"), 4 * S)                       # ready again
    again = requests(remote.tick(4 * S, True))
    assert again[0].id == pkt.id[:-1] + "2"                            # a new request
    assert remote.log_.has("info", "worker /g1 resumed") == 1
    remote.announce(announce("w1", "/g1"), 35 * S)
    remote.tick(35 * S, True)                          # its first try timed out: the pause did not count as one
    assert remote.log_.has("warning", "timed out on w1; retrying elsewhere") == 1
    assert not remote.log_.has("warning", "giving up")


def test_a_rollout_without_result_is_retried_elsewhere_then_fails_with_the_reason(tmp_path):
    remote = rig(tmp_path, n_updates=0, max_in_flight=1, max_attempts=2, timeout=5.0)    # the noise-free one only

    def tick(t):
        for wid in ("w1", "w2"):
            remote.announce(announce(wid, "/g" + wid[1]), int(t * S))
        return {p.id: p.meta["worker"] for p in requests(remote.tick(int(t * S), True))}

    first = tick(1)
    assert first == {"r-u0-k0.tok-1": "w1"}
    assert tick(7) == first                                             # unconfirmed: sent again, then expired
    assert remote.log_.has("warning", "rollout r-u0-k0 timed out on w1; retrying elsewhere") == 1
    assert tick(7) == {"r-u0-k0.tok-2": "w2"}                           # a second try, elsewhere, a new id
    tick(13)
    assert remote.log_.has("warning", "rollout r-u0-k0 timed out on w2; giving up") == 1
    assert remote.run.update == 1                                       # stalled: nothing executed
    assert remote.exit_code == 1 and remote.done and len(remote.summaries) == 1
    assert remote.log_.has("error", "Reasons: failed: no result after 2 tries")
    assert {r.detail for r in logged_rollouts(remote)} == {"no result after 2 tries"}


def test_a_refused_rollout_is_recorded_with_the_worker_s_reason(tmp_path):
    remote = rig(tmp_path)
    remote.announce(announce("w1", "/g1"), 1 * S)
    sent = requests(remote.tick(1 * S, True))
    assert remote.take_result(result(remote, sent[0], "refused", detail="joint limit"), 2 * S, True)[0]
    assert remote.log_.has("warning", f"rollout {sent[0].id[:-6]} refused on /g1: joint limit")
    assert remote.run._outcomes[sent[0].id[:-6]].status == "refused"


# ------------------------------------------------------------------------------------------------ workers
def test_a_worker_of_other_joints_is_refused_once_and_never_used(tmp_path):
    remote = rig(tmp_path)
    for t in (1, 2):
        remote.announce(announce("w9", "/g9", joints=["x", "b", "c"]), t * S)
    assert remote.log_.has("error", "worker /g9 (w9) drives joints ['x', 'b', 'c']") == 1
    assert remote.tick(2 * S, True) == [] and remote.workers.heard == {}


def test_listed_workers_are_waited_for_then_the_run_goes_on_with_those_ready(tmp_path):
    remote = rig(tmp_path, listed=["generator_1", "/generator_2/"], no_worker_timeout=10.0)
    remote.announce(announce("w1", "/generator_1"), 1 * S)
    remote.announce(announce("w3", "/other"), 1 * S)                     # not listed: ignored
    assert remote.tick(1 * S, True) == [] and set(remote.workers.heard) == {"w1"}
    remote.announce(announce("w1", "/generator_1"), 11 * S)
    sent = requests(remote.tick(11 * S, True))                          # after no_worker_timeout: go on
    assert {p.meta["worker"] for p in sent} == {"w1"}
    assert remote.log_.has("warning", "listed worker(s) ['/generator_2'] not ready after 10 s")


def test_all_listed_workers_ready_start_the_run_at_once(tmp_path):
    remote = rig(tmp_path, listed=["/generator_1", "/generator_2"])
    remote.announce(announce("w1", "/generator_1"), 1 * S)
    assert remote.tick(1 * S, True) == []
    remote.announce(announce("w2", "/generator_2"), 2 * S)
    assert {p.meta["worker"] for p in requests(remote.tick(2 * S, True))} == {"w1", "w2"}


@pytest.mark.parametrize("heard", [False, True])
def test_without_a_worker_the_run_warns_then_stops(tmp_path, heard):
    remote = rig(tmp_path, no_worker_timeout=4.0)
    if heard:
        remote.announce(announce("w1", "/g1", ready=False), 1 * S)
    for t in (0.6, 1.2, 2.0, 2.4, 3.5, 4.2):
        assert remote.tick(int(t * S), True) == []
        if t < 2.0:                                       # min(grace, timeout / 2) = 2 s
            assert not remote.log_.lines
    what = "no worker is ready" if heard else "no generator has announced itself"
    assert remote.log_.has("warning", f"{what}; waiting up to 4 s") == 1
    assert remote.done and remote.exit_code == 1 and remote.log_.has("error", "no worker for 4 s")


def test_a_silent_worker_is_gone_and_its_rollouts_run_elsewhere(tmp_path):
    remote = rig(tmp_path, max_in_flight=4)
    remote.announce(announce("w1", "/g1"), 1 * S)
    assert len(remote.tick(1 * S, True)) == 4
    remote.announce(announce("w2", "/g2"), 4 * S)                       # w1 silent for more than 3 s
    sent = requests(remote.tick(int(4.1 * S), True))
    assert len(sent) == 4 and {p.meta["worker"] for p in sent} == {"w2"}
    assert remote.log_.has("warning", "worker(s) lost; 4 rollout(s) will run elsewhere")


# ---------------------------------------------------------------------------------------------- operator
def test_pause_holds_back_new_rollouts_resume_goes_on_and_stop_cancels_what_is_under_way(tmp_path):
    remote = rig(tmp_path)
    assert remote.pause() == (True, "paused at update 0: no rollout is sent until ~/resume; 0 under way finish")
    remote.announce(announce("w1", "/g1"), 1 * S)
    assert remote.tick(1 * S, True) == []
    assert remote.resume() == (True, "resumed") and remote.resume() == (False, "not paused")
    sent = requests(remote.tick(2 * S, True))
    cancels = requests(remote.cancel_in_flight("stopped"))
    assert sorted(c.id for c in cancels) == sorted(p.id for p in sent)
    assert {(c.kind, c.meta["worker"], c.meta["detail"]) for c in cancels} == {("rollout_cancel", "w1", "stopped")}
    ok, message = remote.stop(len(cancels), 3 * S)
    assert ok and message.startswith("stopped at update 0, 2 rollout(s) under way canceled")
    assert remote.done and remote.exit_code == 0 and remote.summaries == [3.0]
    assert remote.stop(0, 4 * S) == (False, "the run is over") and remote.pause() == (False, "the run is over")


# ---------------------------------------------------------------------------------------------- external
def test_no_rollout_goes_out_before_a_scoring_node_listens_and_none_for_too_long_stops(tmp_path):
    remote = rig(tmp_path, scorer=True, no_worker_timeout=5.0)
    for t in (1, 3, 5):
        remote.announce(announce("w1", "/g1"), t * S)
        assert remote.tick(t * S, True, listening=False) == []
    assert remote.log_.has("warning", "waiting for a node that scores rollouts (a subscriber of /task/rollout)") == 1
    assert not remote.done
    remote.announce(announce("w1", "/g1"), 7 * S)
    assert remote.tick(7 * S, True, listening=False) == [] and remote.done and remote.exit_code == 1
    assert remote.log_.has("error", "no node subscribed to /task/rollout for 5 s")


def test_external_costs_are_asked_for_taken_by_their_id_and_a_missing_one_fails_its_rollout(tmp_path):
    remote = rig(tmp_path, scorer=True, max_in_flight=4)
    remote.announce(announce("w1", "/g1"), 1 * S)
    sent = requests(remote.tick(1 * S, True, listening=True))
    asks = []
    for p in sent:
        ended, ask = remote.take_result(result(remote, p), 2 * S, True)
        assert ended and ask.job_id == p.id[:-6]
        asks.append(ask)
    assert asks[0].times[0] == 0.0 and len(asks[0].columns["positions"]) == len(asks[0].times) == 51
    assert set(asks[0].columns) == {"positions", "velocities", "accelerations", "effort"}
    assert remote.rollouts_done == 0                                     # nothing scored yet
    assert not remote.take_cost("r-u0-k9", np.ones(51), 2 * S)           # no such rollout waits
    assert remote.take_cost(asks[0].job_id, np.full(51, 0.5), 2 * S)
    assert not remote.take_cost(asks[0].job_id, np.full(51, 0.5), 2 * S)  # answered already
    assert remote.take_cost(asks[1].job_id, np.ones(3), 2 * S)           # unreadable: fails
    assert remote.log_.has("error", "failed: external task: expected 51 values, got 3")
    remote.announce(announce("w1", "/g1"), int(5.1 * S))
    remote.tick(int(5.1 * S), True, listening=True)                      # the other two: past their 3 s
    assert remote.log_.has("error", "no cost for r-u0-k2 on task/cost within 3 s")
    assert remote.run.update == 1
    rolls = {r.index: r for r in logged_rollouts(remote)}
    assert rolls[0].status == "ok" and np.array_equal(rolls[0].cost, np.full(51, 0.5))
    assert [rolls[k].status for k in (1, 2, 3)] == ["failed"] * 3


# ------------------------------------------------------------------------------------------- crash reuse
def test_rollouts_a_crashed_run_logged_with_the_same_noise_are_reused_and_the_others_executed(tmp_path):
    _, twin = make_run()                                  # the same seed draws the same noise
    jobs = twin.start_update()
    done = DmpExecutor(demo_dmp()).execute(jobs)
    for o in done:
        o.costs = np.full(51, 7.0)
    logged = {1: (jobs[1].noise.reshape(-1), done[1]), 2: (jobs[2].noise.reshape(-1) + 1.0, done[2])}
    remote = rig(tmp_path, logged=logged)
    remote.announce(announce("w1", "/g1"), 1 * S)
    sent = requests(remote.tick(1 * S, True))
    assert sorted(p.id[:-6] for p in sent) == ["r-u0-k0", "r-u0-k2"]     # k1 reused, k2's noise differs
    assert remote.logged.reused == 1 and remote.logged.found == {}
    assert remote.run._outcomes["r-u0-k1"] is done[1]
    for p in sent:
        remote.take_result(result(remote, p), 2 * S, True)
    sent = requests(remote.tick(2 * S, True))
    assert [p.id[:-6] for p in sent] == ["r-u0-k3"]
    remote.take_result(result(remote, sent[0]), 2 * S, True)
    remote.tick(2 * S, True)
    assert remote.run.update == 1
    assert sorted(r.index for r in logged_rollouts(remote)) == [0, 2, 3]   # the reused one is not logged again
