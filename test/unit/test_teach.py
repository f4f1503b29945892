"""The built-in kinesthetic-style circle demonstrations (dmp_learning.robot.teach)."""
import numpy as np
import pytest
import wam_published as published

from dmp_learning.core.geometry import fit_circle, tracking_error
from dmp_learning.robot.model import WAM7_Q_WORK, forward_kinematics, load_robot
from dmp_learning.robot.teach import (
    circle_demonstration,
    circle_reference,
    coaching_demonstration,
    wrist_ik,
)

RATE = 500.0
HOLD = 1.0
BASE_TO_SHOULDER = np.array([0.0, 0.0, published.SHOULDER_HEIGHT])
#: Where q1, q2 and q4 are extreme on the WAM's circle (q3, q5-q7 at 0): the wrist centre of the DH chain of
#: Barrett's Table 5 (test/support/wam_published.py) at the circle's quarter points, rounded to 4 digits.
QUARTER_POINTS = {0.0: (0.1697, 0.6121, 1.7701), np.pi / 2: (0.0, 0.5054, 1.6273),
                  np.pi: (-0.1697, 0.6121, 1.7701), 3 * np.pi / 2: (0.0, 0.7305, 1.9124)}


def wam_q(q1, q2, q4):
    return np.array([q1, q2, 0.0, q4, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


@pytest.fixture(scope="module")
def demo(wam):
    """The default demonstration, with and without sensor noise (its speed is measured in benchmarks/)."""
    t, q = circle_demonstration(wam)
    _, q_clean = circle_demonstration(wam, noise_std=0.0)
    return t, q, q_clean


@pytest.fixture(scope="module")
def coaching(wam):
    t, q = coaching_demonstration(wam, noise_std=0.0)
    return t, q


def test_reference_circle_is_the_wam_working_circle(wam):
    ref = circle_reference(wam)
    # the wrist centre of q_c by the DH chain, (0.5835, 0, 0.2377) in the shoulder frame 0, 0.346 m above base_link
    np.testing.assert_allclose(ref.centre, published.wrist_centre(WAM7_Q_WORK) + BASE_TO_SHOULDER, atol=1e-12)
    assert np.allclose(ref.centre, [0.5835, 0.0, 0.2377 + 0.346], atol=5e-4)
    assert np.allclose(ref.normal, [1.0, 0.0, 0.0]) and ref.radius == 0.10
    assert np.allclose(ref.point(np.pi / 2), ref.centre + [0.0, 0.0, 0.10])
    # the quarter points' joint values put the wrist centre on it, by the DH chain and by the URDF
    for phi, (q1, q2, q4) in QUARTER_POINTS.items():
        q = wam_q(q1, q2, q4)
        assert np.allclose(published.wrist_centre(q) + BASE_TO_SHOULDER, ref.point(phi), atol=2e-4), phi
        assert np.allclose(forward_kinematics(wam, q), ref.point(phi), atol=2e-4), phi
    q0 = np.array([0.1697, 0.6121, 0.0, 1.7701, 0.0, 0.0, 0.0])
    assert np.allclose(forward_kinematics(wam, q0), ref.point(0.0), atol=5e-4)


def test_shape_and_time_grid(demo):
    t, q, _ = demo
    n = int(round((20.0 + 2 * HOLD) * RATE)) + 1
    assert t.shape == (n,) and q.shape == (n, 7)
    assert t[0] == 0.0 and np.allclose(np.diff(t), 1.0 / RATE)
    assert np.all(np.isfinite(q))


def test_still_before_and_after_the_loop(demo):
    t, _, q = demo
    k = int(HOLD * RATE)
    step = np.abs(np.diff(q, axis=0)).max(axis=1)
    assert step[:k].max() < 1e-8 and step[-k:].max() < 1e-8
    # ...and it moves in between, starting smoothly (no jump right after the hold)
    assert step[k:-k].max() > 1e-5
    assert step[k:k + 5].max() < 1e-7
    # the sensor noise is there in the default demonstration
    noise = demo[1] - q
    assert 1.5e-4 < noise.std() < 2.5e-4


def test_wrist_draws_a_rough_vertical_circle(wam, demo):
    _, _, q = demo
    x = forward_kinematics(wam, q)
    circle = fit_circle(x)
    ref = circle_reference(wam)
    assert 0.085 < circle.radius < 0.115
    assert np.linalg.norm(circle.centre - ref.centre) < 0.015
    assert abs(circle.normal @ ref.normal) > 0.99
    assert np.abs(circle.plane_offset(x)).max() < 0.006           # planar within a few mm ...
    err = tracking_error(circle, x)
    assert 0.001 < err.rms < 0.008                                 # ... but not a perfect circle
    assert err.max < 0.02
    # one full loop: the unwrapped angle covers 2 pi
    angles = np.unwrap(circle.angle_of(x))
    assert abs(abs(angles[-1] - angles[0]) - 2 * np.pi) < 0.2


def test_uneven_angular_speed(wam, demo):
    t, _, q = demo
    x = forward_kinematics(wam, q)
    ref = circle_reference(wam)
    k = int(HOLD * RATE)
    rate = np.gradient(np.unwrap(ref.angle_of(x)), t)[k + 1500:-k - 1500]   # between the ramps
    assert rate.min() > 0
    assert rate.max() / rate.min() > 1.3


def test_same_seed_identical_and_different_seed_differs(wam, demo):
    _, q_again = circle_demonstration(wam, seed=0)
    assert np.array_equal(q_again, demo[1])
    _, q_other = circle_demonstration(wam, seed=5)
    assert np.abs(q_other - demo[1]).max() > 1e-2


def test_within_joint_limits(wam, demo, coaching):
    for q in (demo[1], coaching[1]):
        assert np.all(q >= wam.q_lower) and np.all(q <= wam.q_upper)


def test_wrist_joints_drift_a_little_and_do_not_move_the_wrist_centre(wam, demo):
    _, _, q = demo
    peak = np.abs(q[:, 4:7]).max(axis=0)
    assert np.all(peak > 0.03) and np.all(peak < 0.2), peak
    assert np.allclose(q[0, 4:7], 0.0)
    locked = q.copy()
    locked[:, 4:7] = 0.0
    sub = slice(None, None, 50)
    assert np.abs(forward_kinematics(wam, locked[sub]) - forward_kinematics(wam, q[sub])).max() < 1e-12


def test_j3_is_zero_in_the_circle_demo_and_swings_in_the_coaching_demo(wam, demo, coaching):
    assert np.abs(demo[1][:, 2]).max() < 5 * 2e-4 * 1.5    # noise only
    assert np.all(demo[2][:, 2] == 0.0)
    q3 = coaching[1][:, 2]
    assert 0.2 <= np.abs(q3).max() <= 0.3
    assert q3.max() > 0.2 and q3.min() < -0.2               # two swings, one each way
    assert abs(q3[0]) < 1e-12 and abs(q3[-1]) < 1e-9
    # the wrist still follows a rough circle: IK compensated with q1, q2, q4
    x = forward_kinematics(wam, coaching[1])
    circle = fit_circle(x)
    assert 0.085 < circle.radius < 0.115
    assert tracking_error(circle, x).max < 0.02
    # compensation visible in q1, q2, q4 compared with the same seed's plain circle
    _, plain = circle_demonstration(wam, seed=1, noise_std=0.0)
    assert np.allclose(forward_kinematics(wam, plain[::100]), x[::100], atol=1e-6)
    assert np.abs(plain[:, [0, 1, 3]] - coaching[1][:, [0, 1, 3]]).max() > 0.02


def test_wrist_ik_converges_on_arbitrary_circle_points(wam):
    ref = circle_reference(wam)
    angles = np.linspace(0.0, 2 * np.pi, 400)
    targets = ref.point(angles)
    q_fixed = np.zeros((angles.size, 7))
    q_fixed[:, 4:] = 0.3 * np.sin(angles)[:, None]
    q = wrist_ik(wam, targets, q_fixed, q_start=WAM7_Q_WORK, tol=1e-9)
    assert np.abs(forward_kinematics(wam, q) - targets).max() < 1e-6
    assert np.array_equal(q[:, [2, 4, 5, 6]], q_fixed[:, [2, 4, 5, 6]])
    # q1 in [-0.170, 0.170], q2 in [0.505, 0.731], q4 in [1.627, 1.912] over the circle: QUARTER_POINTS
    low, high = np.min(list(QUARTER_POINTS.values()), axis=0), np.max(list(QUARTER_POINTS.values()), axis=0)
    np.testing.assert_allclose(q[:, [0, 1, 3]].min(axis=0), low, atol=2e-4)
    np.testing.assert_allclose(q[:, [0, 1, 3]].max(axis=0), high, atol=2e-4)
    assert q[:, 0].min() == pytest.approx(-0.170, abs=2e-3) and q[:, 0].max() == pytest.approx(0.170, abs=2e-3)
    assert q[:, 1].min() == pytest.approx(0.505, abs=2e-3) and q[:, 1].max() == pytest.approx(0.731, abs=2e-3)
    assert q[:, 3].min() == pytest.approx(1.627, abs=2e-3) and q[:, 3].max() == pytest.approx(1.912, abs=2e-3)


def test_wrist_ik_reports_unreachable_targets(wam):
    with pytest.raises(RuntimeError, match="did not converge"):
        wrist_ik(wam, np.array([[3.0, 0.0, 0.5]]), np.zeros(7), q_start=WAM7_Q_WORK, max_iter=5)


def test_bad_arguments(wam):
    with pytest.raises(ValueError, match="ramp"):
        circle_demonstration(wam, duration=2.0, ramp=2.0)
    with pytest.raises(ValueError, match="noise_std"):
        circle_demonstration(wam, noise_std=-1.0)
    with pytest.raises(ValueError, match="joint limits"):
        coaching_demonstration(wam, duration=4.0, rate=50.0, ramp=1.0, swing=3.0)
