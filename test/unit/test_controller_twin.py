"""The simulated joint_trajectory_controller without ROS (runtime/twin.py): goals followed to their end, replaced,
canceled, left unanswered by a deactivation; the control tick's catch-up, speed scaling, feedback and
publishing; the sim node's batch answer (runtime/batch.py) and the teach mode's playback
(runtime/demonstration.py).  The same behaviour over ROS, against the real controller: integration/test_twin.py."""
from concurrent.futures import Future

import numpy as np
import pytest

from dmp_learning.robot.model import load_robot
from dmp_learning.robot.simulator import ComputedTorqueSim
from dmp_learning.runtime import jtc, wire
from dmp_learning.runtime.batch import answer
from dmp_learning.runtime.demonstration import Demonstration
from dmp_learning.runtime.twin import BROADCASTER, FEEDBACK_PERIOD, MAX_CATCH_UP, ControllerTwin


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text, **kw):
        self.lines.append(("info", text))

    def warning(self, text, **kw):
        self.lines.append(("warning", text))

    def error(self, text, **kw):
        self.lines.append(("error", text))


class Goal:
    is_cancel_requested = False


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


def make_twin(wam, **kw):
    sim = ComputedTorqueSim(wam)
    q = np.array(wam.q_default, dtype=float)
    tol = kw.pop("tolerances", jtc.Tolerances.uniform(wam.nv))
    return ControllerTwin(sim, wam.joint_names, q, np.zeros(wam.nv), tol, name="arm", log=Log(), **kw)


def goal_to(twin, offset, duration, now, goal=None, stamp=0.0):
    """An execution from the hold position to ``hold + offset`` in ``duration`` s, with a future for its answer."""
    q_end = twin.hold + offset
    ex = twin.plan(twin.joints, [duration], [q_end], [np.zeros(len(q_end))], [[]], stamp, now, twin.tolerances, goal)
    ex.done = Future()
    return ex


def run_until(twin, t0, t1, period=0.01):
    """Control ticks from ``t0`` to ``t1`` s; the ticks."""
    ticks = []
    for now in np.arange(t0, t1 + 1e-9, period):
        tick = twin.advance(float(now))
        if tick is not None:
            ticks.append((tick, twin.judge(tick, float(now))))
    return ticks


def test_a_goal_is_followed_to_its_end_and_the_arm_holds_its_last_point(wam):
    twin = make_twin(wam)
    assert twin.advance(0.0) is None                      # the first tick only starts the clock
    ex = goal_to(twin, 0.05, 0.3, 0.0, Goal())
    twin.replace(ex)
    run_until(twin, 0.01, 0.6)
    verdict = ex.done.result(timeout=0)
    assert verdict.code == jtc.SUCCESSFUL and not verdict.canceled
    assert twin.execution is None
    np.testing.assert_array_equal(twin.hold, ex.spline.q_end)
    assert np.abs(twin.q - ex.spline.q_end).max() < 1e-3


def test_a_tick_simulates_the_control_periods_since_the_last_and_publishes_every_publish_period(wam):
    twin = make_twin(wam)
    twin.advance(1.0)
    tick = twin.advance(1.0105)                            # 10.5 control periods: 10 are simulated
    assert tick.times.size == 11 and tick.times[0] == 1.0
    assert tick.res.q.shape == (11, wam.nv)
    assert list(tick.published(1000.0, 500.0)) == [2, 4, 6, 8, 10]
    assert list(tick.published(1000.0, 2000.0)) == list(range(1, 11))
    assert twin.advance(1.0107) is None                   # not a whole period since


def test_after_a_stall_the_tick_catches_up_at_most_its_limit_and_says_so(wam):
    twin = make_twin(wam)
    twin.advance(0.0)
    tick = twin.advance(5.0)
    assert tick.times[-1] == pytest.approx(5.0) and tick.times[-1] - tick.times[0] == pytest.approx(MAX_CATCH_UP)
    assert any(kind == "warning" and "behind the clock" in text for kind, text in twin.log.lines)


def test_a_new_goal_cancels_the_running_one_and_a_topic_message_keeps_it(wam):
    twin = make_twin(wam)
    twin.advance(0.0)
    first = goal_to(twin, 0.05, 1.0, 0.0, Goal())
    twin.replace(first)
    run_until(twin, 0.01, 0.1)
    second = goal_to(twin, -0.05, 1.0, 0.1, Goal())
    twin.replace(second)
    assert first.done.result(timeout=0).canceled and first.done.result(timeout=0).code == jtc.SUCCESSFUL
    topic = goal_to(twin, 0.02, 1.0, 0.1)                # from the topic: no goal of its own
    twin.follow_topic(topic)
    assert twin.execution is topic and topic.goal is second.goal and topic.done is second.done
    assert not second.done.done()


def test_a_cancel_request_ends_the_goal_canceled_where_the_arm_is(wam):
    twin = make_twin(wam)
    twin.advance(0.0)
    goal = Goal()
    ex = goal_to(twin, 0.1, 1.0, 0.0, goal)
    twin.replace(ex)
    run_until(twin, 0.01, 0.2)
    goal.is_cancel_requested = True
    twin.advance(0.21)
    assert ex.done.result(timeout=0).canceled and twin.execution is None
    assert not np.array_equal(twin.hold, ex.spline.q_end)  # held where it was, not at the end


def test_deactivation_leaves_the_goal_unanswered_until_the_next_goal_drops_it(wam):
    twin = make_twin(wam)
    twin.advance(0.0)
    ex = goal_to(twin, 0.1, 1.0, 0.0, Goal())
    twin.replace(ex)
    run_until(twin, 0.01, 0.1)
    twin.switch("arm", False)
    assert not twin.running and twin.execution is None and not ex.done.done()
    np.testing.assert_array_equal(twin.hold, twin.q_meas)
    twin.switch("arm", True)
    twin.replace(goal_to(twin, 0.0, 0.5, 0.2, Goal()))
    assert ex.done.result(timeout=0).canceled
    assert [text for kind, text in twin.log.lines if kind == "info"] == ["deactivated arm", "activated arm"]
    twin.switch(BROADCASTER, False)
    assert not twin.broadcasting and twin.running


def test_a_path_tolerance_violation_aborts_the_goal(wam):
    twin = make_twin(wam, tolerances=jtc.Tolerances.uniform(wam.nv, path=1e-7))
    twin.advance(0.0)
    ex = goal_to(twin, 0.2, 0.3, 0.0, Goal())
    twin.replace(ex)
    run_until(twin, 0.01, 0.3)
    assert ex.done.result(timeout=0).code == jtc.PATH_TOLERANCE_VIOLATED and twin.execution is None


def test_a_trajectory_that_ended_before_now_is_refused(wam):
    twin = make_twin(wam)
    with pytest.raises(jtc.GoalError) as info:
        goal_to(twin, 0.1, 0.5, now=10.0, stamp=9.0)
    assert info.value.code == jtc.OLD_HEADER_TIMESTAMP


def test_speed_scaling_plays_the_trajectory_in_its_own_slower_time(wam):
    twin = make_twin(wam, speed_scaling=0.5)
    twin.advance(0.0)
    ex = goal_to(twin, 0.05, 1.0, 0.0, Goal())
    twin.replace(ex)
    tick = twin.advance(0.1)
    np.testing.assert_allclose(tick.tau, 0.5 * (tick.times - tick.times[0]))
    assert ex.tau == pytest.approx(0.05)


def test_feedback_is_due_once_per_feedback_period_and_only_for_a_goal(wam):
    twin = make_twin(wam)
    twin.advance(0.0)
    twin.replace(goal_to(twin, 0.05, 2.0, 0.0, Goal()))
    dues = [now for now in np.arange(0.01, 0.5, 0.01) if twin.judge(twin.advance(float(now)), float(now)) is not None]
    assert len(dues) >= 5 and np.all(np.diff(dues) >= FEEDBACK_PERIOD - 1e-9)
    twin.follow_topic(goal_to(twin, 0.0, 2.0, 0.5))        # keeps the goal: still fed back
    other = make_twin(wam)
    other.advance(0.0)
    other.replace(goal_to(other, 0.05, 2.0, 0.0))          # no goal: never
    assert all(other.judge(other.advance(float(t)), float(t)) is None for t in np.arange(0.01, 0.3, 0.01))


# ----------------------------------------------------------------------------------------- the batch answer
def references(wam, k, n=200):
    t = np.arange(n) / 500.0
    q = np.array(wam.q_default) + 0.1 * np.sin(2 * np.pi * t)[None, :, None] * np.arange(1, k + 1)[:, None, None]
    qd = np.gradient(q, t, axis=1)
    return t, q, qd, np.gradient(qd, t, axis=1)


def test_a_batch_request_is_simulated_once_and_every_id_answered_as_alone(wam):
    t, q, qd, qdd = references(wam, 2)
    items = [(f"r{k}", t, {"q": q[k], "qd": qd[k], "qdd": qdd[k]}) for k in range(2)]
    msg = wire.encode(wire.pack_batch("trajectory_request", items, list(wam.joint_names)))
    out = answer(ComputedTorqueSim(wam), list(wam.joint_names), msg)
    results = [wire.decode(m) for m in out.results]
    assert out.error is None and out.ids == ["r0", "r1"] and [r.id for r in results] == ["r0", "r1"]
    for k, r in enumerate(results):
        alone = ComputedTorqueSim(wam).run(t, q[k], qd[k], qdd[k])
        assert r.meta["status"] == "ok" and r.meta["batch"] == "2"
        assert np.array_equal(r.group("q"), alone.q) and np.array_equal(r.group("effort"), alone.effort)
    last = ComputedTorqueSim(wam).run(t, q[1], qd[1], qdd[1])
    np.testing.assert_array_equal(out.q, last.q_true[-1])


def test_a_bad_batch_request_answers_every_id_with_the_reason(wam):
    t, q, qd, qdd = references(wam, 2)
    items = [(f"r{k}", t, {"q": q[k], "qd": qd[k], "qdd": qdd[k]}) for k in range(2)]
    joints = list(wam.joint_names)
    wrong = wire.encode(wire.pack_batch("trajectory_request", items, joints[::-1]))
    out = answer(ComputedTorqueSim(wam), joints, wrong)
    errors = [wire.decode(m) for m in out.results]
    assert [e.id for e in errors] == ["r0", "r1"] and all(e.meta["status"] == "error" for e in errors)
    assert "are not this robot's" in out.error and out.q is None
    kind = wire.encode(wire.pack_batch("trajectory_result", items, joints))
    assert "expected kind=trajectory_request" in answer(ComputedTorqueSim(wam), joints, kind).error
    garbage = answer(ComputedTorqueSim(wam), joints, b"not a request")
    assert garbage.ids == ["unknown"] and len(garbage.results) == 1


# ----------------------------------------------------------------------------------------- the teach playback
def test_the_demonstration_plays_its_samples_then_holds_at_rest_for_its_tail():
    t = np.array([0.0, 0.1, 0.2])
    q = np.array([[0.0], [1.0], [2.0]])
    qd = np.array([[10.0], [10.0], [10.0]])
    demo = Demonstration(t, q, qd, 2 * q, "note")
    assert [v.tolist() for v in demo.at(0.15, tail=1.0)] == [[1.0], [10.0], [2.0]]
    assert [v.tolist() for v in demo.at(0.5, tail=1.0)] == [[2.0], [0.0], [4.0]]   # the last pose, at rest
    assert demo.at(1.21, tail=1.0) is None


def test_the_taught_circle_is_the_robots_and_coaching_is_the_wams_only(wam):
    from dmp_learning.robot.teach import circle_demonstration

    demo = Demonstration.taught(wam, "circle", 4.0, 100.0, 0)
    assert np.array_equal(demo.q, circle_demonstration(wam, duration=4.0, rate=100.0, seed=0)[1])
    assert demo.effort.shape == demo.q.shape and demo.qd.shape == demo.q.shape and "circle of radius" in demo.note
    with pytest.raises(ValueError, match="WAM only"):
        Demonstration.taught(load_robot("panda"), "coaching", 4.0, 100.0, 0)
