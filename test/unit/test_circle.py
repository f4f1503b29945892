"""Circle fit (dmp_learning.core.geometry) and the WAM circle-tracking task (dmp_learning.tasks.circle)."""
import numpy as np
import pytest

from dmp_learning.core.dmp import differentiate, minimum_jerk
from dmp_learning.core.geometry import Circle, fit_circle, tracking_error
from dmp_learning.robot.model import WAM7_Q_WORK, load_robot
from dmp_learning.robot.teach import circle_demonstration, circle_reference, wrist_ik
from dmp_learning.tasks.circle import ACCEL_SHARE, CircleTask, smooth_joints, wrist_path


def random_circle(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    u, v = q[:, 0], q[:, 1]
    return Circle(centre=rng.uniform(-1, 1, 3), normal=np.cross(u, v), radius=rng.uniform(0.05, 0.5), u=u, v=v)


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


@pytest.fixture(scope="module")
def exact(wam):
    """A task on the nominal circle over 300 steps and the joint trajectory whose wrist hits every target."""
    n = 300
    t = np.linspace(0.0, 6.0, n)
    angles = minimum_jerk([0.0], [2 * np.pi], t)[0][:, 0]
    task = CircleTask(wam, circle_reference(wam), angles, dt=t[1] - t[0])
    q = wrist_ik(wam, task.targets, np.zeros(7), q_start=WAM7_Q_WORK, tol=1e-10)
    return task, t, q


@pytest.fixture(scope="module")
def demo(wam):
    return circle_demonstration(wam)


# ------------------------------------------------------------------------------------------------ circle fit


@pytest.mark.parametrize("seed", range(5))
def test_fit_recovers_a_known_circle(seed):
    rng = np.random.default_rng(seed)
    truth = random_circle(rng)
    arc = rng.uniform(np.pi, 2 * np.pi)                       # partial arcs too
    angles = rng.uniform(0.0, arc, 400)
    noise = 1e-4 * truth.radius
    points = truth.point(angles) + rng.normal(0.0, noise, (angles.size, 3))
    fit = fit_circle(points)
    assert fit.radius == pytest.approx(truth.radius, rel=1e-3)
    assert np.linalg.norm(fit.centre - truth.centre) < 1e-3 * truth.radius
    assert abs(abs(fit.normal @ truth.normal) - 1.0) < 1e-6
    # orthonormal, right-handed basis; the first point at angle 0
    basis = np.array([fit.u, fit.v, fit.normal])
    assert np.allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    assert np.allclose(np.cross(fit.u, fit.v), fit.normal)
    assert abs(fit.angle_of(points[0])) < 1e-2
    assert np.sqrt(np.mean(fit.distance(points) ** 2)) < 3 * noise


def test_fit_orients_the_normal_along_the_direction_of_travel():
    truth = Circle(centre=np.zeros(3), normal=np.array([0.0, 0.0, 1.0]), radius=1.0,
                   u=np.array([1.0, 0.0, 0.0]), v=np.array([0.0, 1.0, 0.0]))
    angles = np.linspace(0.3, 5.0, 100)
    assert np.allclose(fit_circle(truth.point(angles)).normal, [0, 0, 1])
    assert np.allclose(fit_circle(truth.point(angles[::-1])).normal, [0, 0, -1])
    unwrapped = np.unwrap(fit_circle(truth.point(angles)).angle_of(truth.point(angles)))
    assert np.all(np.diff(unwrapped) > 0)


def test_geometric_refinement_beats_the_algebraic_start():
    # a short noisy arc: the Kasa fit alone is biased towards a smaller radius; the geometric fit is not
    rng = np.random.default_rng(3)
    truth = random_circle(rng)
    angles = np.linspace(0.0, 1.2, 200)
    points = truth.point(angles) + rng.normal(0.0, 0.01 * truth.radius, (angles.size, 3))
    fit = fit_circle(points)
    residual = np.sum(fit.distance(points) ** 2)
    assert residual <= np.sum(truth.distance(points) ** 2) * 1.0001    # a least-squares optimum
    # the Kasa fit in the fitted plane
    x, y = (points - fit.centre) @ fit.u, (points - fit.centre) @ fit.v
    (a, b, c), *_ = np.linalg.lstsq(np.column_stack([2 * x, 2 * y, np.ones_like(x)]), x**2 + y**2, rcond=None)
    kasa = Circle(centre=fit.centre + a * fit.u + b * fit.v, normal=fit.normal, radius=np.sqrt(c + a**2 + b**2),
                  u=fit.u, v=fit.v)
    assert residual < np.sum(kasa.distance(points) ** 2)
    assert abs(fit.radius - truth.radius) < abs(kasa.radius - truth.radius)


def test_point_angle_round_trip():
    rng = np.random.default_rng(7)
    circle = random_circle(rng)
    angles = rng.uniform(-np.pi, np.pi, (4, 25))
    points = circle.point(angles)
    assert points.shape == (4, 25, 3)
    assert np.allclose(circle.angle_of(points), angles, atol=1e-12)
    assert np.allclose(circle.distance(points), 0.0, atol=1e-12)
    assert np.allclose(np.linalg.norm(points - circle.centre, axis=-1), circle.radius)
    # off-circle points: distance = hypot(offset along the normal, radial offset)
    off = points + 0.03 * circle.normal + 0.04 * (points - circle.centre) / circle.radius
    assert np.allclose(circle.distance(off), 0.05)
    assert np.allclose(circle.nearest(off), points, atol=1e-12)


def test_fit_and_circle_validation():
    with pytest.raises(ValueError, match="points"):
        fit_circle(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="line"):
        fit_circle(np.outer(np.arange(10.0), [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="orthonormal"):
        Circle(centre=np.zeros(3), normal=np.array([0.0, 0, 1]), radius=1.0, u=np.array([1.0, 0, 0]),
               v=np.array([1.0, 1.0, 0]))


# ------------------------------------------------------------------------------------------------ the task


def test_zero_tracking_cost_on_the_targets(exact):
    task, _, q = exact
    track, accel = task.cost_terms(q, None, np.zeros_like(q))
    assert track.shape == (task.n_steps,)
    assert track.max() < 1e-12
    assert np.all(accel == 0.0)
    assert task.tracking_error(q).max < 1e-9


def test_cost_grows_with_radial_offset(wam, exact):
    task, _, _ = exact
    totals = []
    for offset in (0.0, 0.002, 0.005, 0.01):
        ring = Circle(centre=task.circle.centre, normal=task.circle.normal, radius=task.circle.radius + offset,
                      u=task.circle.u, v=task.circle.v)
        q = wrist_ik(wam, ring.point(task.target_angles), np.zeros(7), q_start=WAM7_Q_WORK, tol=1e-10)
        cost = task.costs(q, None, np.zeros_like(q))
        # squared error in cm^2 (track_weight = 1e4 m^-2) at every step
        assert np.allclose(cost, 1e4 * offset**2, atol=1e-9)
        err = tracking_error(task.circle, wrist_path(wam, q))
        assert err.rms == pytest.approx(offset, abs=1e-8) and err.max == pytest.approx(offset, abs=1e-8)
        totals.append(cost.sum())
    assert np.all(np.diff(totals) > 0)


def test_time_mode_penalises_standing_still_on_the_circle_nearest_mode_does_not(wam, exact):
    task, _, q = exact
    still = np.repeat(q[:1], task.n_steps, axis=0)               # the start point, all the time
    zeros = np.zeros_like(still)
    nearest = CircleTask(wam, task.circle, task.target_angles, mode="nearest")
    assert nearest.costs(still, None, zeros).max() < 1e-12        # the degenerate optimum of "nearest"
    assert task.costs(still, None, zeros).sum() > 100.0           # "time" expects the loop
    # on a path that does follow the targets both agree
    assert np.allclose(nearest.costs(q, None, zeros), task.costs(q, None, zeros), atol=1e-12)


def test_acceleration_term_scales_with_accelerations_squared(exact):
    task, t, q = exact
    _, qdd = differentiate(q, t[1] - t[0])
    track1, accel1 = task.cost_terms(q, None, qdd)
    track2, accel2 = task.cost_terms(q, None, 2.0 * qdd)
    assert np.allclose(track1, track2)
    assert np.allclose(accel2, 4.0 * accel1)
    assert np.allclose(accel1, task.accel_weight * np.sum(qdd**2, axis=1))
    assert np.allclose(task.costs(q, None, 3.0 * qdd), track1 + 9.0 * accel1)


def test_wrong_number_of_steps_or_shapes_raise(exact):
    task, _, q = exact
    with pytest.raises(ValueError, match=r"y must .*N = 300"):
        task.costs(q[:-1], None, np.zeros_like(q[:-1]))
    with pytest.raises(ValueError, match="y must"):
        task.costs(q[:, :6], None, np.zeros_like(q[:, :6]))
    with pytest.raises(ValueError, match="ydd"):
        task.costs(q, None, np.zeros_like(q[:-1]))
    with pytest.raises(ValueError, match="yd"):
        task.costs(q, np.zeros((3, 7)), np.zeros_like(q))
    with pytest.raises(ValueError, match="mode"):
        CircleTask(task.robot, task.circle, task.target_angles, mode="closest")


def test_batch_costs_equal_per_rollout_costs(exact):
    task, t, q = exact
    rng = np.random.default_rng(0)
    batch = q + rng.normal(0.0, 0.01, (3,) + q.shape)
    qdd = rng.normal(0.0, 0.1, batch.shape)
    costs = task.costs(batch, None, qdd)
    assert costs.shape == (3, task.n_steps)
    for k in range(3):
        assert np.allclose(costs[k], task.costs(batch[k], None, qdd[k]), rtol=0, atol=1e-14)
    err = task.tracking_error(batch)
    assert err.rms.shape == (3,) and np.all(err.rms > 0)


def test_from_demonstration(wam, demo):
    t, q = demo
    task = CircleTask.from_demonstration(wam, t, q)
    # grid: the resampled demonstration, trimmed like fit_recording (here nothing is trimmed: the sensor noise
    # makes the ends look like motion at the default threshold)
    assert task.n_steps <= t.size and task.dt == pytest.approx(t[1] - t[0])
    assert task.mode == "time"
    assert 0.085 < task.circle.radius < 0.115
    # the targets follow the demonstration's own timing: the demo is off them by its geometric error only
    x = wrist_path(wam, q[:task.n_steps])
    err_time = tracking_error(task.circle, x, task.targets)
    err_circle = tracking_error(task.circle, x)
    assert 0.001 < err_time.rms < 0.008
    assert err_time.rms == pytest.approx(err_circle.rms, rel=0.05)
    # the targets are smooth (sensor noise smoothed out) and go once around
    assert np.all(np.diff(task.target_angles) > -1e-4)
    assert abs(task.target_angles[-1] - task.target_angles[0]) == pytest.approx(2 * np.pi, abs=0.2)
    # a fixed weight and a different grid
    task2 = CircleTask.from_demonstration(wam, t, q, n_steps=1001, accel_weight=2.5, mode="nearest")
    assert task2.n_steps == 1001 and task2.accel_weight == 2.5 and task2.mode == "nearest"
    with pytest.raises(ValueError, match="N = 1001"):
        task2.costs(q, None, q)


@pytest.mark.parametrize("share", [ACCEL_SHARE, 0.5])
def test_calibrated_acceleration_weight_gives_the_share_on_a_cubic_demonstration(wam, share):
    """The calibration against accelerations known in closed form, not through the task's own differentiator.

    Every joint follows a cubic q = a + b t + c t^2 + d t^3, so q'' = 2 c + 6 d t exactly, and the cubic
    Savitzky-Golay smoothing the task applies leaves the positions as they are.  J1 moves faster than the
    still threshold throughout, so nothing is trimmed and the task's grid is the demonstration's.
    """
    assert ACCEL_SHARE == 0.2                                  # the documented default
    t = np.arange(401) * 0.01                                  # 4 s at 100 Hz
    b = np.array([0.15, 0.02, 0.0, -0.03, 0.0, 0.0, 0.0])
    c = np.array([0.0, 0.01, 0.0, 0.02, 0.0, 0.0, 0.0])
    d = np.array([0.004, -0.002, 0.0, 0.003, 0.0, 0.0, 0.0])
    q = WAM7_Q_WORK + np.outer(t, b) + np.outer(t**2, c) + np.outer(t**3, d)
    qdd = 2 * c + 6 * np.outer(t, d)
    task = CircleTask.from_demonstration(wam, t, q, accel_share=share)
    assert task.n_steps == t.size and task.dt == pytest.approx(0.01)
    accel = task.accel_weight * np.sum(qdd**2)                 # accel_weight * sum_i sum_j q''_ij^2
    track, _ = task.cost_terms(q, None, np.zeros_like(q))
    assert track.sum() > 0                                     # the wrist path is not the fitted circle
    assert accel / (track.sum() + accel) == pytest.approx(share, rel=1e-6)


def test_from_demonstration_trims_still_ends(wam):
    t, q = circle_demonstration(wam, duration=8.0, rate=100.0, ramp=1.0, noise_std=0.0)
    task = CircleTask.from_demonstration(wam, t, q)
    assert task.n_steps < t.size - 150          # at least the 1 s holds at each end are gone
    assert task.times[-1] == pytest.approx((task.n_steps - 1) * 0.01)


def test_initial_cost_breakdown_on_the_demonstration(wam, demo):
    t, q = demo
    task = CircleTask.from_demonstration(wam, t, q)
    # a smooth reproduction of the demonstration (what a well-fitted DMP returns) as the initial policy
    y = smooth_joints(q, task.dt, 0.5)
    _, ydd = differentiate(q, task.dt, window=251)
    track, accel = task.cost_terms(y, None, ydd)
    share = accel.sum() / (track.sum() + accel.sum())
    assert 0.1 < share < 0.3
    assert 3.0 < task.accel_weight < 5.0        # documented: 3.98 for the built-in demonstration
