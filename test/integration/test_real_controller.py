"""Learning against the real ros2_control joint_trajectory_controller (Jazzy: ros2_control 4.25,
ros2_controllers 4.20) on mock hardware for the WAM's seven joints: through its topic interface, on stale joint
states, with the worker's tolerances (the operator's actions on it: test_operator_on_real_controller.py).

The ``mock_arm`` fixture (conftest.py, test/support/ros2control.py) starts ``ros2_control_node`` in the test's own DDS
domain; without the ros2_control tree (a clone without ../shared/ros2-control) these tests skip with the reason.
What the controller did is read from its own log (its goal, cancel and success lines) and from
``/joint_states``, never from our nodes' word alone.
"""
import numpy as np
import pytest

import real_arm
from real_arm import StateWatch, bag_of, controller_says, farthest_from_path, generator, learner, stop_all
from rosproc import wait_for


@pytest.fixture(scope="module")
def brief_model(tmp_path_factory):
    return real_arm.brief_model(tmp_path_factory.mktemp("model") / "brief.yaml")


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
