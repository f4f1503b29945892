"""Each operator action and fault on the real ros2_control joint_trajectory_controller (mock hardware, the WAM's
seven joints) while our learner runs: Ctrl-C / SIGTERM of the worker, the learner's ~/stop and ~/pause, the
controller deactivated mid-goal, another client's goal on the controller.

As in test_real_controller.py, what the controller did is read from its own log and from ``/joint_states``, never
from our nodes' word alone; without the ros2_control tree these tests skip with the reason.
"""
import re
import signal

import numpy as np
import pytest

import real_arm
from real_arm import (CONTROLLER, StateWatch, a_rollout_goal_just_began, bag_of, call_trigger, controller_says,
                      generator, learner, oks, stop_all)
from rosproc import client_node, wait_for


@pytest.fixture(scope="module")
def brief_model(tmp_path_factory):
    return real_arm.brief_model(tmp_path_factory.mktemp("model") / "brief.yaml")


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
        # a stop is not sent twice: the learner ends with the first, and its answer may be lost on the way
        answer = call_trigger(mock_arm.env, "/learner/stop", resend=False)
        assert answer is None or (answer.success and "canceled" in answer.message), answer.message
        assert lrn.wait(timeout=30) == 0, lrn.log()
        assert wait_for(lambda: controller_says(mock_arm)["canceled"] > before["canceled"], 10), mock_arm.log()[-3000:]
        assert wait_for(lambda: "canceled by the learner" in gen.log(), 10), gen.log()
        done = oks(gen)
    finally:
        codes = stop_all(lrn, gen)
        watch.close()
    assert codes == [0, 0]
    assert len(re.findall(r"~/stop: stopped at update \d+, [1-9]\d* rollout\(s\) under way canceled", lrn.log())) == 1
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
