"""Joint states matched by name and the executed trajectory rebuilt from them (dmp_learning.runtime.streaming)."""
import numpy as np
import pytest

from dmp_learning.runtime.streaming import StateBuffer, executed_on_reference_grid


def test_states_are_matched_by_name_whatever_the_order_and_extra_joints():
    buf = StateBuffer(["a", "b"])
    assert buf.add(1.0, ["gripper", "b", "a"], [9.0, 2.0, 1.0], [0.0, 0.2, 0.1], [])
    assert not buf.add(1.1, ["a"], [1.0])                                # a joint missing
    assert not buf.add(1.2, ["a", "b"], [1.0])                           # arrays of another length
    assert not buf.add(1.3, ["a", "b"], [np.nan, 1.0])                   # NaN position
    assert buf.skipped == 3 and len(buf.samples) == 1
    stamp, q = buf.latest
    assert stamp == 1.0 and q.tolist() == [1.0, 2.0]
    t, q, qd, eff = buf.window(0.5, 1.5)
    assert t.tolist() == [0.5] and q.tolist() == [[1.0, 2.0]] and qd.tolist() == [[0.1, 0.2]] and eff is None


def test_window_includes_the_neighbours_that_cover_it():
    buf = StateBuffer(["a"])
    for s in (0.0, 0.5, 1.0, 1.1, 2.0):
        buf.add(s, ["a"], [s])
    t, q, _, _ = buf.window(0.7, 1.5)
    assert t.tolist() == pytest.approx([-0.2, 0.3, 0.4, 1.3])            # 0.5 before, 2.0 after the window


def test_executed_trajectory_on_the_reference_grid():
    t_ref = np.linspace(0.0, 1.0, 11)
    t_states = np.linspace(-0.01, 1.02, 104)[::-1]                        # any order, any times
    q = np.stack([0.3 + 2.0 * t_states, -t_states], axis=1)               # linear: interpolation is exact
    q_e, qd_e, qdd_e, eff = executed_on_reference_grid(t_states, q, None, None, t_ref)
    np.testing.assert_allclose(q_e, np.stack([0.3 + 2.0 * t_ref, -t_ref], axis=1), atol=1e-12)
    np.testing.assert_allclose(qd_e, np.tile([2.0, -1.0], (11, 1)), atol=1e-9)
    np.testing.assert_allclose(qdd_e, 0.0, atol=1e-6)
    assert eff.shape == (11, 2) and not eff.any()


@pytest.mark.parametrize("t_states, words", [
    ([0.0], "did not report"),                                          # one state
    (np.linspace(0.2, 1.0, 50), "did not report its state throughout"),  # starts late
    (np.linspace(0.0, 0.8, 50), "did not report its state throughout"),  # ends early
    (np.r_[np.linspace(0, 0.3, 20), np.linspace(0.7, 1.0, 20)], "stream stopped"),   # a 0.4 s gap
])
def test_states_that_do_not_cover_the_execution_are_refused(t_states, words):
    t_states = np.asarray(t_states, dtype=float)
    with pytest.raises(ValueError, match=words):
        executed_on_reference_grid(t_states, np.zeros((t_states.size, 1)), None, None, np.linspace(0, 1, 11))


def test_a_goal_starts_only_from_a_fresh_state_of_an_arm_at_rest():
    """start_state: no state, a stale one, a joint moving by its published velocity, one moving by its positions
    while the hardware publishes zero velocities (1 rad/s: 0.01 rad every 10 ms), and an arm at rest."""
    names = ["a", "b"]
    buf = StateBuffer(names)
    q, qd, why = buf.start_state(1.0, 0.1, 0.01, "/js")
    assert q is None and "no joint_states on /js" in why
    buf.add(0.0, names, [0.0, 0.0], [0.0, 0.0])
    assert "0.500 s old" in buf.start_state(0.5, 0.1, 0.01)[2]
    buf.add(0.5, ["b", "a"], [0.0, 0.0], [0.5, 0.0])                                  # b at 0.5 rad/s, by name
    assert "the arm is moving: b at 0.5 rad/s" in buf.start_state(0.5, 0.1, 0.01)[2]
    still = StateBuffer(names)
    for i in range(11):
        still.add(1.0 + 0.01 * i, names, [0.2, 0.01 * i], [0.0, 0.0])
    q, qd, why = still.start_state(1.1, 0.1, 0.01)
    assert "the arm is moving: b at 1 rad/s" in why and abs(qd[1] - 1.0) < 1e-9 and qd[0] == 0.0
    rest = StateBuffer(names)
    for i in range(11):
        rest.add(1.0 + 0.01 * i, names, [0.2, 0.3], [0.0, 0.0])
    q, qd, why = rest.start_state(1.1, 0.1, 0.01)
    assert why == "" and list(q) == [0.2, 0.3]
