"""Learning against the real ros2_control joint_trajectory_controller (Jazzy: ros2_control 4.25,
ros2_controllers 4.20) on mock hardware for the WAM's seven joints, and each operator action and fault on it:
Ctrl-C / SIGTERM of the worker, the learner's ~/stop and ~/pause, the controller deactivated mid-goal, another
client's goal on the controller, stale joint states.

The ``mock_arm`` fixture (conftest.py, test/support/ros2control.py) starts ``ros2_control_node`` in the test's own DDS
domain; without the ros2_control tree (a clone without ../shared/ros2-control) these tests skip with the reason.
What the controller did is read from its own log (its goal, cancel and success lines) and from
``/joint_states``, never from our nodes' word alone.
"""
import signal
import threading

import numpy as np
import pytest

from ros2control import farthest_from_path
from rosproc import Proc, client_node, taught_model, wait_for

CONTROLLER = "/arm_controller"


@pytest.fixture(scope="module")
def brief_model(tmp_path_factory):
    """A 1.5 s taught loop: each rollout on the (mock) arm takes about 3 s with its approach."""
    return taught_model(tmp_path_factory.mktemp("model") / "brief.yaml", duration=1.5, n_basis=10, seed=4,
                        hold=0.2, ramp=0.5)


def generator(arm, model, cwd, *args, interface="action"):
    return Proc("generator", ["generator", "--ros-args", "-p", f"model:={model}", "-p", f"interface:={interface}",
                              "-p", f"controller:={CONTROLLER}", "-p", "approach_time:=0.5", *args], arm.env, cwd)


def learner(arm, model, out, cwd, n_updates=1, n_rollouts=2, *args):
    return Proc("learner", ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}",
                            "-p", f"n_updates:={n_updates}", "-p", f"n_rollouts:={n_rollouts}",
                            "-p", "max_in_flight:=1",
                            "-p", "variance:=4.0", "-p", "coordination:=none", *args], arm.env, cwd)


def bag_of(out):
    """The rollouts and updates the learner logged; the bag must read without warnings (closed cleanly)."""
    from dmp_learning.bags.reader import Bag
    bag = Bag(out / "rollouts")
    assert not bag.warnings, bag.warnings
    read = lambda topic: [m for *_, m in bag.messages([topic])] if bag.counts.get(topic) else []
    return read("/rollouts"), read("/updates")


def controller_says(arm):
    """How often the controller logged each step of a goal's life."""
    log = arm.log()
    return {k: log.count(text) for k, text in (("received", "Received new action goal"),
                                              ("accepted", "Accepted new action goal"),
                                              ("succeeded", "Goal reached, success!"),
                                              ("canceled", "Canceling active action goal because cancel callback"),
                                              ("deactivated", "Deactivating controllers: [ arm_controller ]"),
                                              ("rejected_end", "Velocity of last trajectory point"))}


def oks(gen):
    """Rollouts the worker reported executed."""
    import re
    return len(re.findall(r"rollout \S+ ok\b", gen.log()))


class StateWatch:
    """/joint_states heard by the test itself, in a thread, until ``close()``."""

    def __init__(self, env):
        from sensor_msgs.msg import JointState
        self.samples, self._stop = [], threading.Event()
        self._ready = threading.Event()

        def spin():
            with client_node(env, "state_watch") as (node, spin_once):
                node.create_subscription(JointState, "/joint_states", lambda m: self.samples.append(
                    (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, np.array(m.position),
                     np.array(m.velocity))), 100)
                self._ready.set()
                while not self._stop.is_set():
                    spin_once(0.05)

        self._thread = threading.Thread(target=spin, daemon=True)
        self._thread.start()
        self._ready.wait(30)

    def moving(self, speed=0.05):
        return bool(self.samples) and np.max(np.abs(self.samples[-1][2])) > speed

    def close(self):
        self._stop.set()
        self._thread.join(timeout=10)


def call_trigger(env, service):
    """Call a std_srvs/Trigger service; its response."""
    from std_srvs.srv import Trigger
    with client_node(env, "operator") as (node, spin):
        client = node.create_client(Trigger, service)
        assert wait_for(client.service_is_ready, 30, spin), f"no service {service}"
        future = client.call_async(Trigger.Request())
        assert wait_for(future.done, 30, spin), f"no answer from {service}"
        return future.result()


def stop_all(*procs):
    return [p.stop() for p in procs]


def a_rollout_goal_just_began(arm, gen, watch, n_ok, approach_time=0.5):
    """Wait until ``n_ok`` rollouts were executed and the controller is early in the next rollout's own goal,
    the arm moving: an operator action taken now lands with most of the rollout still ahead, never in the last
    moments of a goal about to end.  A rollout's goal is told from its approach (``approach_time`` long, and
    skipped where the arm is at the start already) by still running past ``approach_time`` + 0.2 s."""
    import time

    assert wait_for(lambda: oks(gen) >= n_ok, 90), gen.log()
    seen = {"accepted": controller_says(arm)["accepted"], "at": None}

    def under_way():
        says, now = controller_says(arm), time.monotonic()
        if says["accepted"] != seen["accepted"]:           # a new goal: time it from here
            seen.update(accepted=says["accepted"], at=now if says["accepted"] > says["succeeded"] else None)
        elif says["succeeded"] >= says["accepted"]:
            seen["at"] = None                              # it ended: wait for the next one
        return seen["at"] is not None and now - seen["at"] > approach_time + 0.2

    assert wait_for(under_way, 60), arm.log()[-3000:]
    assert wait_for(watch.moving, 10), arm.log()[-3000:]


def test_learning_through_the_topic_interface_is_confirmed_from_controller_state(mock_arm, brief_model, tmp_path):
    """interface:=topic: the controller answers nothing on its topic; every rollout counts only once its
    ~/controller_state showed it following the trajectory, and the executed trajectory is what /joint_states
    reported."""
    out = tmp_path / "topic"
    watch = StateWatch(mock_arm.env)
    gen = generator(mock_arm, brief_model, tmp_path, interface="topic")
    lrn = learner(mock_arm, brief_model, out, tmp_path)
    try:
        assert lrn.wait(timeout=120) == 0, lrn.log() + gen.log()
    finally:
        codes = stop_all(lrn, gen)
        watch.close()
    assert codes == [0, 0], gen.log()
    rolls, updates = bag_of(out)
    assert len(rolls) == 3 + 1 and all(r.status == "ok" for r in rolls), [(r.status, r.detail) for r in rolls]
    assert len(updates) == 2
    # every executed sample lies on the path /joint_states reported (interpolated between its 100 Hz states)
    path = np.array([q for _, q, _ in watch.samples])
    for r in rolls:
        off = farthest_from_path(np.asarray(r.q).reshape(-1, 7), path)
        assert off < 1e-3, off
    assert "settle segment" in gen.log()                       # the DMP does not end at rest: brought to rest


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stopping_the_worker_cancels_the_goal_and_the_arm_holds(mock_arm, brief_model, tmp_path, sig):
    out = tmp_path / "run"
    watch = StateWatch(mock_arm.env)
    gen = generator(mock_arm, brief_model, tmp_path)
    lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=3)
    try:
        a_rollout_goal_just_began(mock_arm, gen, watch, 1)
        before = controller_says(mock_arm)
        gen.popen.send_signal(sig)
        assert gen.wait(timeout=30) == 0, gen.log()
        assert wait_for(lambda: controller_says(mock_arm)["canceled"] > before["canceled"], 10), mock_arm.log()[-3000:]
        # the arm holds: /joint_states stop changing once the cancel took effect
        assert wait_for(lambda: not watch.moving(0.001), 10)
        n = len(watch.samples)
        assert wait_for(lambda: len(watch.samples) > n + 50, 10)
        held = np.array([q for _, q, _ in watch.samples[n:]])
        assert np.ptp(held, axis=0).max() < 1e-9, np.ptp(held, axis=0)
        done = oks(gen)
    finally:
        codes = stop_all(lrn, gen)
        watch.close()
    assert codes[0] == 0, lrn.log()
    assert "goal canceled, the arm holds" in gen.log()
    rolls, _ = bag_of(out)
    assert sum(r.status == "ok" for r in rolls) == done >= 1      # nothing executed is missing from the bag


def test_the_learners_stop_cancels_the_goal_and_ends_the_run_with_the_reason(mock_arm, brief_model, tmp_path):
    out = tmp_path / "run"
    watch = StateWatch(mock_arm.env)
    gen = generator(mock_arm, brief_model, tmp_path)
    lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=3)
    try:
        a_rollout_goal_just_began(mock_arm, gen, watch, 2)
        before = controller_says(mock_arm)
        answer = call_trigger(mock_arm.env, "/learner/stop")
        assert answer.success and "canceled" in answer.message, answer.message
        assert lrn.wait(timeout=30) == 0, lrn.log()
        assert wait_for(lambda: controller_says(mock_arm)["canceled"] > before["canceled"], 10), mock_arm.log()[-3000:]
        assert wait_for(lambda: "canceled by the learner" in gen.log(), 10), gen.log()
        done = oks(gen)
    finally:
        codes = stop_all(lrn, gen)
        watch.close()
    assert codes == [0, 0]
    assert "~/stop: stopped at update" in lrn.log()
    rolls, _ = bag_of(out)
    assert sum(r.status == "ok" for r in rolls) == done >= 2
    assert (out / "summary.md").is_file()


def test_pause_and_resume_hold_back_new_rollouts_and_go_on(mock_arm, brief_model, tmp_path):
    out = tmp_path / "run"
    gen = generator(mock_arm, brief_model, tmp_path)
    lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=1)
    try:
        assert wait_for(lambda: oks(gen) >= 1, 90), gen.log()
        answer = call_trigger(mock_arm.env, "/learner/pause")
        assert answer.success, answer.message
        paused_at = oks(gen)
        # what was under way when it paused finishes; after that no goal reaches the controller until ~/resume
        assert wait_for(lambda: oks(gen) > paused_at or "failed" in gen.log(), 30), gen.log()
        goals = controller_says(mock_arm)["received"]
        assert not wait_for(lambda: controller_says(mock_arm)["received"] > goals, 3.0)
        assert call_trigger(mock_arm.env, "/learner/resume").success
        assert lrn.wait(timeout=120) == 0, lrn.log()
    finally:
        codes = stop_all(lrn, gen)
    assert codes == [0, 0]
    rolls, updates = bag_of(out)
    # every rollout ran; on a busy machine the mock arm's joint states can pause for longer than the generator
    # bridges (0.33 s was seen with two test processes on two cores), which fails that rollout with that reason
    gaps = [r for r in rolls if r.status != "ok"]
    assert len(rolls) == 3 + 1 and len(updates) == 2 and len(gaps) <= 1, [(r.status, r.detail) for r in rolls]
    assert all("the robot's state stream stopped" in r.detail for r in gaps), [(r.status, r.detail) for r in gaps]


def test_a_controller_deactivated_mid_goal_pauses_the_worker_until_it_is_active_again(mock_arm, brief_model,
                                                                                      tmp_path):
    """The deactivation cancels the goal under way (the controller's on_deactivate); the worker pauses, gives
    the rollout back and takes none while the controller is inactive; once it is active again the run goes on.
    No update is spent on it: every rollout of the run is executed."""
    out = tmp_path / "run"
    watch = StateWatch(mock_arm.env)
    gen = generator(mock_arm, brief_model, tmp_path)
    lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=1)
    try:
        a_rollout_goal_just_began(mock_arm, gen, watch, 1)
        mock_arm.switch(deactivate=["arm_controller"])
        assert wait_for(lambda: "pausing this worker" in gen.log(), 15), gen.log()
        assert wait_for(lambda: "given back" in lrn.log(), 15), lrn.log()
        goals = controller_says(mock_arm)["received"]
        assert not wait_for(lambda: controller_says(mock_arm)["received"] > goals, 3.0)   # no rollout taken
        mock_arm.switch(activate=["arm_controller"])
        assert wait_for(lambda: "active again: resuming" in gen.log(), 15), gen.log()
        assert lrn.wait(timeout=120) == 0, lrn.log()
    finally:
        codes = stop_all(lrn, gen)
        watch.close()
    assert codes == [0, 0]
    assert "paused: controller arm_controller is inactive" in lrn.log()
    rolls, updates = bag_of(out)
    assert len(rolls) == 3 + 1 and all(r.status == "ok" for r in rolls), [(r.status, r.detail) for r in rolls]
    assert len(updates) == 2


def test_another_clients_goal_is_never_preempted(mock_arm, brief_model, tmp_path):
    """A goal of another client (teleoperation, MoveIt) runs when the worker wants the controller: the worker
    waits, then fails that rollout with the reason, and the other goal is still running (it was not preempted);
    once it has ended (here the other client cancels it), learning goes on."""
    from control_msgs.action import FollowJointTrajectory
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectoryPoint

    from dmp_learning.nodes.common import duration_msg
    from ros2control import WAM_JOINTS

    out = tmp_path / "run"
    with client_node(mock_arm.env, "teleoperation") as (node, spin):
        now = {}
        node.create_subscription(JointState, "/joint_states", lambda m: now.update(q=list(m.position)), 10)
        client = ActionClient(node, FollowJointTrajectory, f"{CONTROLLER}/follow_joint_trajectory")
        assert wait_for(lambda: "q" in now and client.server_is_ready(), 30, spin)
        goal = FollowJointTrajectory.Goal()
        goal.trajectory.joint_names = WAM_JOINTS
        goal.trajectory.points = [JointTrajectoryPoint(positions=now["q"], velocities=[0.0] * 7,
                                                       time_from_start=duration_msg(120.0))]   # hold, for long
        sent = client.send_goal_async(goal)
        assert wait_for(sent.done, 10, spin) and sent.result().accepted
        handle = sent.result()
        result = handle.get_result_async()
        gen = generator(mock_arm, brief_model, tmp_path, "-p", "busy_timeout:=1.5")
        lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=1)
        try:
            assert wait_for(lambda: "another client's goal" in gen.log() and "failed" in gen.log(), 90, spin), \
                gen.log()
            wait_for(lambda: False, 0.5, spin)                      # its latest status has arrived
            assert not result.done(), f"the other client's goal ended: {result.result()}"   # never preempted
            canceled = handle.cancel_goal_async()
            assert wait_for(lambda: canceled.done() and result.done(), 10, spin)
            assert lrn.wait(timeout=120) == 0, lrn.log()
        finally:
            codes = stop_all(lrn, gen)
    assert codes == [0, 0]
    assert "waits: another client's goal" in gen.log()
    rolls, _ = bag_of(out)
    failed = [r for r in rolls if r.status != "ok"]
    assert failed and all("another client's goal" in r.detail and "not preempted" in r.detail for r in failed), \
        [(r.status, r.detail) for r in rolls]
    assert len(rolls) == 4 and sum(r.status == "ok" for r in rolls) >= 1      # the run went on


def test_no_goal_is_sent_on_stale_joint_states(mock_arm, brief_model, tmp_path):
    """The joint states stop (joint_state_broadcaster deactivated) after the worker has heard them: it takes no
    rollout and sends the controller nothing; once they come back, the run goes on."""
    out = tmp_path / "run"
    gen = generator(mock_arm, brief_model, tmp_path)
    try:
        assert wait_for(lambda: "matched publisher /joint_state_broadcaster" in gen.log(), 60), gen.log()
        mock_arm.switch(deactivate=["joint_state_broadcaster"])
        lrn = learner(mock_arm, brief_model, out, tmp_path, n_updates=0)
        assert wait_for(lambda: "not ready: no joint_states" in gen.log(), 30), gen.log()
        assert not wait_for(lambda: controller_says(mock_arm)["received"] > 0, 3.0)
        mock_arm.switch(activate=["joint_state_broadcaster"])
        assert lrn.wait(timeout=90) == 0, lrn.log()
    finally:
        codes = stop_all(*([lrn] if "lrn" in locals() else []), gen)
    assert codes == [0, 0]
    rolls, _ = bag_of(out)
    assert len(rolls) == 1 and rolls[0].status == "ok", [(r.status, r.detail) for r in rolls]


def test_the_topic_interface_counts_nothing_the_controller_did_not_play(mock_arm, brief_model, tmp_path):
    """An inactive controller ignores its topic, and nothing answers there; with its state not checked
    (controller_manager:=''), only controller_state can tell: every rollout fails with that reason, none
    counts as executed by the clock, and the learner stops with the reasons."""
    out = tmp_path / "run"
    mock_arm.switch(deactivate=["arm_controller"])
    gen = generator(mock_arm, brief_model, tmp_path, "-p", "controller_manager:=''", interface="topic")
    lrn = learner(mock_arm, brief_model, out, tmp_path, 1, 2)
    try:
        assert lrn.wait(timeout=120) == 1, lrn.log()
    finally:
        codes = stop_all(lrn, gen)
    assert codes == [1, 0]
    rolls, _ = bag_of(out)
    assert len(rolls) == 3 and all(r.status == "failed" and "did not report the controller following" in r.detail
                                   for r in rolls), [(r.status, r.detail) for r in rolls]
    assert "nothing to learn from" in lrn.log()


def test_the_workers_tolerances_go_in_every_goal_and_the_controllers_abort_fails_the_rollout(mock_arm, brief_model,
                                                                                              tmp_path):
    """path_tolerance is set in each goal: the controller (whose own path tolerance is 0, unchecked) aborts a
    goal the arm cannot follow that closely; the rollout fails with the controller's status, code and text."""
    out = tmp_path / "run"
    gen = generator(mock_arm, brief_model, tmp_path, "-p", "path_tolerance:=1e-6")
    lrn = learner(mock_arm, brief_model, out, tmp_path, 1, 2)
    try:
        assert lrn.wait(timeout=120) == 1, lrn.log()
    finally:
        codes = stop_all(lrn, gen)
    assert codes == [1, 0]
    rolls, _ = bag_of(out)
    assert len(rolls) == 3 and all(
        r.status == "failed" and "ABORTED, error code PATH_TOLERANCE_VIOLATED (-4): Aborted due to path tolerance "
        "violation" in r.detail for r in rolls), [(r.status, r.detail) for r in rolls]
    assert "Aborted due to state tolerance violation" in mock_arm.log()        # the controller's own word
