"""The joint_trajectory_controller rules the simulator's drop-in and the generator share (dmp_learning.runtime.jtc)."""
import numpy as np
import pytest

from dmp_learning.runtime import jtc

JOINTS = ["a", "b"]


def poly(t):
    """A quintic in time per joint, with its exact derivatives: the quintic Hermite must reproduce it."""
    t = np.asarray(t, dtype=float)[:, None]
    c = np.array([[0.1, -0.2], [0.3, 0.1], [-0.4, 0.2], [0.05, -0.1], [0.02, 0.03], [-0.01, 0.004]])
    q = sum(c[k] * t ** k for k in range(6))
    qd = sum(k * c[k] * t ** (k - 1) for k in range(1, 6))
    qdd = sum(k * (k - 1) * c[k] * t ** (k - 2) for k in range(2, 6))
    return q, qd, qdd


def test_quintic_hermite_reproduces_a_quintic_between_its_points():
    knots = np.array([0.0, 0.7, 1.5, 3.0])
    q, qd, qdd = poly(knots)
    spline = jtc.Spline(jtc.Points(knots, q, qd, qdd), q[0])
    t = np.linspace(0, 3.0, 301)[:-1]
    got = spline.sample(t)
    for g, want in zip(got, poly(t)):
        np.testing.assert_allclose(g, want, atol=1e-9)


def test_cubic_hermite_matches_positions_and_velocities_at_the_points_and_linear_is_linear():
    knots = np.array([0.0, 1.0, 2.5])
    q, qd, _ = poly(knots)
    cubic = jtc.Spline(jtc.Points(knots, q, qd), q[0])
    cq, cqd, _ = cubic.sample(knots[:-1])
    np.testing.assert_allclose(cq, q[:-1], atol=1e-12)
    np.testing.assert_allclose(cqd, qd[:-1], atol=1e-12)
    lin = jtc.Spline(jtc.Points(knots, q), q[0])
    mid = lin.sample([0.5])[0][0]
    np.testing.assert_allclose(mid, (q[0] + q[1]) / 2, atol=1e-12)


def test_a_later_first_point_starts_from_the_current_state_and_the_end_is_held():
    q1 = np.array([[0.5, -0.5]])
    spline = jtc.Spline(jtc.Points(np.array([2.0]), q1, np.zeros((1, 2)), np.zeros((1, 2))), np.zeros(2))
    q, qd, _ = spline.sample([0.0, 1.0, 2.0, 5.0])
    np.testing.assert_allclose(q[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(q[1], [0.25, -0.25], atol=1e-12)    # quintic rest-to-rest: half way at half time
    np.testing.assert_allclose(q[2:], np.repeat(q1, 2, axis=0), atol=1e-12)
    np.testing.assert_allclose(qd[3], 0.0)


def test_goals_are_checked_like_the_controller_does():
    ok = jtc.validate(JOINTS, ["b", "a"], [0.0, 1.0], [[2.0, 1.0], [2.5, 1.5]], [[], []], [[], []],
                      q_hold=[1.0, 2.0])
    np.testing.assert_array_equal(ok.q, [[1.0, 2.0], [1.5, 2.5]])      # reordered to the controller's joints
    assert ok.qd is None
    cases = [
        (dict(names=["a"]), jtc.INVALID_JOINTS, "missing"),
        (dict(names=["a", "b", "c"]), jtc.INVALID_JOINTS, "unknown"),
        (dict(times=[0.0, 0.0]), jtc.INVALID_GOAL, "strictly increasing"),
        (dict(positions=[[1.0], [1.0, 2.0]]), jtc.INVALID_GOAL, "positions"),
        (dict(positions=[[1.0, 2.0], [np.nan, 2.0]]), jtc.INVALID_GOAL, "NaN"),
        (dict(velocities=[[0.0, 0.0], [0.01, 0.0]]), jtc.INVALID_GOAL, "Velocity of last trajectory point of "
                                                                          "joint a is not zero"),
        (dict(times=[], positions=[], velocities=[], accelerations=[]), jtc.INVALID_GOAL, "no points"),
    ]
    base = dict(names=["a", "b"], times=[0.0, 1.0], positions=[[1.0, 2.0], [1.5, 2.5]], velocities=[[], []],
                accelerations=[[], []], q_hold=[1.0, 2.0])
    for change, code, words in cases:
        with pytest.raises(jtc.GoalError, match=words) as err:
            jtc.validate(JOINTS, **{**base, **change})
        assert err.value.code == code
    # the controller does not compare the first point with the arm: it moves there from wherever it is
    far = jtc.validate(JOINTS, **{**base, "q_hold": [0.0, -3.0]})
    np.testing.assert_array_equal(far.q[0], [1.0, 2.0])
    # a client may allow an end velocity; a partial goal (where allowed) holds the joints it leaves out
    moving = dict(base, velocities=[[0.0, 0.0], [0.01, 0.0]])
    assert jtc.validate(JOINTS, **moving, allow_nonzero_end_velocity=True).qd[-1, 0] == 0.01
    part = jtc.validate(JOINTS, ["b"], [0.0, 1.0], [[2.0], [2.5]], [[0.0], [0.0]], [[], []], q_hold=[0.7, 0.0],
                        allow_partial=True)
    np.testing.assert_array_equal(part.q[:, 0], [0.7, 0.7])
    np.testing.assert_array_equal(part.q[:, 1], [2.0, 2.5])


def test_path_and_goal_tolerances():
    knots = np.array([0.0, 1.0])
    q = np.array([[0.0, 0.0], [1.0, 1.0]])
    spline = jtc.Spline(jtc.Points(knots, q), q[0])
    tol = jtc.Tolerances.uniform(2, path=0.05, goal=0.01, goal_time=0.5)
    t = np.array([0.2, 0.4])
    on_path = spline.sample(t)[0]
    assert jtc.judge(spline, tol, JOINTS, t, on_path).code is None
    off = on_path + [[0.0, 0.0], [0.0, 0.06]]
    v = jtc.judge(spline, tol, JOINTS, t, off)
    assert v.code == jtc.PATH_TOLERANCE_VIOLATED and "b was 0.06" in v.message
    assert jtc.judge(spline, tol, JOINTS, [1.1], [[1.0, 1.005]]).code == jtc.SUCCESSFUL
    assert jtc.judge(spline, tol, JOINTS, [1.2], [[1.0, 1.02]]).code is None          # still within goal time
    late = jtc.judge(spline, tol, JOINTS, [1.6], [[1.0, 1.02]])
    assert late.code == jtc.GOAL_TOLERANCE_VIOLATED and "b ended" in late.message
    patient = jtc.Tolerances.uniform(2, path=0.05, goal=0.01, goal_time=0.0)      # 0: wait for the goal, as JTC
    assert jtc.judge(spline, patient, JOINTS, [100.0], [[1.0, 1.02]]).code is None
    # a goal's own entries: -1 turns a check off, > 0 sets it, 0 keeps the controller's
    loose = tol.overridden(JOINTS, path_entries=[("b", -1.0)], goal_entries=[("b", 0.05)])
    assert jtc.judge(spline, loose, JOINTS, t, off).code is None
    assert jtc.judge(spline, loose, JOINTS, [1.6], [[1.0, 1.02]]).code == jtc.SUCCESSFUL
    assert loose.path[0] == 0.05
    # one bad entry (an unknown joint, an illegal negative value, an acceleration's too): the controller's
    # tolerances throughout
    for bad in ([("b", -1.0), ("c", 0.5)], [("b", -1.0), ("a", -0.5)], [("b", -1.0, 0.0, -2.0)]):
        fallback = tol.overridden(JOINTS, path_entries=bad)
        assert jtc.judge(spline, fallback, JOINTS, t, off).code == jtc.PATH_TOLERANCE_VIOLATED
    # a legal acceleration leaves the entry applied (and is not enforced: nothing measures accelerations)
    assert jtc.judge(spline, tol.overridden(JOINTS, path_entries=[("b", -1.0, 0.0, 1e-9)]), JOINTS, t, off).code \
        is None
    # velocity tolerances: on the path (from a goal's entry) and at the goal (stopped velocity)
    fast = jtc.Tolerances.uniform(2, stopped_velocity=0.01).overridden(JOINTS, path_entries=[("a", 0.0, 0.2)])
    qd_path = spline.sample(t)[1] + [[0.0, 0.0], [0.3, 0.0]]
    v = jtc.judge(spline, fast, JOINTS, t, on_path, qd_path)
    assert v.code == jtc.PATH_TOLERANCE_VIOLATED and "rad/s" in v.message
    assert jtc.judge(spline, fast, JOINTS, [1.1], [[1.0, 1.0]], [[0.02, 0.0]]).code is None    # still moving
    assert jtc.judge(spline, fast, JOINTS, [1.1], [[1.0, 1.0]], [[0.005, 0.0]]).code == jtc.SUCCESSFUL


def test_a_reference_not_ending_at_rest_gets_a_settle_segment_that_stops_it():
    """A DMP ends with a small velocity; the controller rejects a last point whose velocity is above float
    epsilon.  The settle segment continues the reference smoothly and ends exactly at rest."""
    t = np.arange(50) * 0.02
    q, qd, qdd = poly(t)
    cmd = jtc.at_rest(t, q, qd, qdd, settle=0.2)
    assert cmd.n_ref == 50 and len(cmd.t) == 60 and abs(cmd.settle - 0.2) < 1e-9
    np.testing.assert_array_equal(cmd.q[:50], q)                      # the scored part is the reference itself
    assert np.all(cmd.qd[-1] == 0.0) and np.all(cmd.qdd[-1] == 0.0)
    np.testing.assert_allclose(np.diff(cmd.t), 0.02, atol=1e-12)       # the same grid
    # continuous across the join: the first settle step moves as the reference's last velocity says
    np.testing.assert_allclose(cmd.q[50] - cmd.q[49], qd[-1] * 0.02, atol=5e-4)
    # it adds no motion of its own: it goes no further than the last velocity and acceleration carry the arm
    reach = np.abs(qd[-1]) * 0.2 + np.abs(qdd[-1]) * 0.2 ** 2 / 2
    assert np.all(np.abs(cmd.q[50:] - q[-1]) <= reach)
    # a reference already at rest (within the controller's float epsilon) is sent as it is
    qd[-1], qdd[-1] = 1e-9, -1e-9
    rest = jtc.at_rest(t, q, qd, qdd, settle=0.2)
    assert rest.n_ref == len(rest.t) == 50 and rest.settle == 0.0 and np.all(rest.qd[-1] == 0.0)


def test_the_lead_in_to_the_first_point_is_what_the_gate_sees():
    q_now, q_first = np.array([0.0, 1.0]), np.array([0.01, 1.0])
    for _t, q, qd, qdd in jtc.lead_in(q_now, None, q_first, 0.1, 0.02):
        np.testing.assert_allclose(q[0], q_now)
        np.testing.assert_allclose(q[-1], q_first, atol=1e-12)
        np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)
        assert 0.05 < np.abs(qdd).max() < 7.0                          # 6 d / T^2 (cubic), 5.77 d / T^2 (quintic)


def test_only_succeeded_with_code_zero_is_a_success():
    assert jtc.result_outcome(4, 0, "Goal successfully reached!") == (True, "")
    ok, detail = jtc.result_outcome(5, 0, "")                          # a cancel returns an empty result
    assert not ok and detail.startswith("CANCELED")
    ok, detail = jtc.result_outcome(5, -1, "Current goal cancelled during deactivate transition.")
    assert not ok and "INVALID_GOAL (-1)" in detail and "deactivate" in detail
    ok, detail = jtc.result_outcome(6, -4, "Aborted due to path tolerance violation")
    assert not ok and "ABORTED" in detail and "PATH_TOLERANCE_VIOLATED" in detail
    assert not jtc.result_outcome(4, -5, "")[0]


def test_a_trajectory_played_at_another_speed_is_told_from_one_played_on_its_times():
    knots = np.linspace(0.0, 2.0, 101)
    q, qd, qdd = poly(knots)
    spline = jtc.Spline(jtc.Points(knots, q, qd, qdd), q[0])
    stamps = np.arange(0.0, 2.0, 0.05)
    jitter = stamps + np.random.default_rng(1).uniform(-0.01, 0.01, stamps.size)   # the stamps' own jitter
    assert jtc.time_base_mismatch(spline, jitter, spline.sample(stamps)[0]) is None
    slow = jtc.time_base_mismatch(spline, stamps, spline.sample(0.7 * stamps)[0])  # 70 % speed scaling
    assert slow is not None and "another speed" in slow
    assert jtc.time_base_mismatch(spline, stamps, spline.sample(0.9 * stamps)[0]) is not None    # 90 %
    late = stamps + 0.05                                # stamps 50 ms behind our clock: load, not scaling
    assert jtc.time_base_mismatch(spline, late, spline.sample(stamps)[0]) is None


def test_a_goal_stamped_ahead_is_reached_from_the_state_measured_when_it_was_first_sampled():
    """The controller samples a goal stamped 0.5 s ahead at once: it moves from its state then to the first point
    (time 0) in those 0.5 s, where a goal starting now would jump to it."""
    q1 = np.array([[0.5, -0.5], [0.5, -0.5]])
    points = jtc.Points(np.array([0.0, 1.0]), q1, np.zeros((2, 2)))
    spline = jtc.Spline(points, np.zeros(2), t_before=-0.5)
    q, qd, _ = spline.sample([-0.6, -0.5, -0.25, 0.0, 0.5])
    np.testing.assert_allclose(q[:2], 0.0, atol=1e-12)                     # holds its state until then
    np.testing.assert_allclose(q[2], [0.25, -0.25], atol=1e-12)            # half way at half time (cubic)
    np.testing.assert_allclose(q[3:], q1, atol=1e-12)
    now = jtc.Spline(points, np.zeros(2))                                  # not ahead: no move before it
    np.testing.assert_allclose(now.sample([0.0])[0], q1[:1], atol=1e-12)
