"""Computed-torque simulator: tracking, model mismatch, saturation, joint limits, noise, grids, validation."""
import numpy as np
import pinocchio as pin
import pytest
import wam_published as published

from dmp_learning.robot.model import forward_kinematics, load_robot
from dmp_learning.robot.simulator import ComputedTorqueSim, SimResult

Q_C = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])  # the package's working configuration, far from the limits
AMPLITUDE = 0.3 * np.array([1.0, 0.5, 1.0, 0.5, 1.0, 1.0, 1.0])  # rad; J2/J4 halved to stay near q_c
PERIOD = 2.0  # s
KP, KD = 900.0, 60.0  # wn = 30 rad/s, zeta = 1
RATE = 1000.0


def sinusoid(duration=3.0, ref_rate=500.0, amplitude=AMPLITUDE, period=PERIOD, centre=Q_C):
    """q = centre + amplitude sin(w t) sampled at ``ref_rate``, with exact derivatives."""
    t = np.arange(int(round(duration * ref_rate)) + 1) / ref_rate
    w = 2 * np.pi / period
    s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
    return t, centre + amplitude * s, amplitude * w * c, -amplitude * w**2 * s


def hold(q, duration=1.5, ref_rate=500.0):
    t = np.arange(int(round(duration * ref_rate)) + 1) / ref_rate
    q = np.tile(q, (t.size, 1))
    return t, q, np.zeros_like(q), np.zeros_like(q)


def max_error(result):
    return float(np.abs(result.tracking_error()).max())


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


@pytest.fixture(scope="module")
def nominal(wam):
    return ComputedTorqueSim(wam, kp=KP, kd=KD, rate=RATE).run(*sinusoid())


# --------------------------------------------------------------------------------------------------- tracking


@pytest.mark.parametrize("ref_rate", [500.0, 300.0])
def test_nominal_model_tracks_within_the_integration_bound(wam, ref_rate):
    # With the controller's model equal to the plant, the continuous-time error obeys e'' + Kd e' + Kp e = 0
    # and stays 0.  What remains is the discretisation: semi-implicit Euler with the torque held over a period
    # moves q by dt^2 qdd per step instead of dt^2 qdd / 2, a velocity bias of dt qdd / 2 that the PD loop turns
    # into a position lag of (Kd / Kp) (dt / 2) |qdd| = (60/900)(0.0005)(0.3 (2 pi / 2)^2) = 9.9e-5 rad.  Linear
    # interpolation of the 300-500 Hz reference adds < h^2 |qdd| / 8 = 4e-6 rad.  Bound: 1.5 x the lag.  A
    # missing gravity or Coriolis term, or a controller/plant armature mismatch, gives errors of 1e-3 rad or more.
    result = ComputedTorqueSim(wam, kp=KP, kd=KD, rate=RATE).run(*sinusoid(ref_rate=ref_rate))
    qdd_max = float((AMPLITUDE * (2 * np.pi / PERIOD) ** 2).max())
    lag = KD / KP * (0.5 / RATE) * qdd_max
    assert max_error(result) < 1.5 * lag
    assert max_error(result) > 0.2 * lag  # the lag is there: the estimate, not luck, explains the bound
    assert result.saturated == 0 and result.limit_hits == 0 and result.overspeed == 0
    np.testing.assert_array_equal(result.q, result.q_true)  # no noise configured


def test_finer_integration_reduces_the_lag(wam):
    # The lag is proportional to the plant step: 4 substeps cut it about 4x; RK4 removes most of it.
    args = sinusoid(duration=2.0)
    euler = max_error(ComputedTorqueSim(wam, kp=KP, kd=KD).run(*args))
    sub4 = max_error(ComputedTorqueSim(wam, kp=KP, kd=KD, substeps=4).run(*args))
    rk4 = max_error(ComputedTorqueSim(wam, kp=KP, kd=KD, integrator="rk4").run(*args))
    assert 2.5 < euler / sub4 < 6.0
    assert rk4 < 0.3 * euler


def test_control_law_is_computed_torque(wam):
    # First control sample: tau = M(q0) (qdd + Kd (qd_ref - qd) + Kp (q_ref - q)) + h(q0, qd0), with M from
    # crba and h from nonLinearEffects, independently of the simulator's single rnea call.
    t, q, qd, qdd = sinusoid(duration=0.5)
    q0, qd0 = Q_C + 0.01, np.full(7, 0.05)
    result = ComputedTorqueSim(wam, kp=KP, kd=KD).run(t, q, qd, qdd, q0=q0, qd0=qd0, output="control")
    data = wam.model.createData()
    mass = pin.crba(wam.model, data, q0)
    mass = np.triu(mass) + np.triu(mass, 1).T
    a_cmd = qdd[0] + KD * (qd[0] - qd0) + KP * (q[0] - q0)
    expected = mass @ a_cmd + pin.nonLinearEffects(wam.model, data, q0, qd0)
    np.testing.assert_allclose(result.effort[0], np.clip(expected, -wam.tau_max, wam.tau_max), rtol=1e-10,
                               atol=1e-10)
    np.testing.assert_allclose(result.q[0], q0)
    np.testing.assert_allclose(result.qd[0], qd0)


# ---------------------------------------------------------------------------------------------------- mismatch


def test_model_mismatch_increases_the_tracking_error(wam, nominal):
    args = sinusoid()
    friction = [1.0, 1.0, 0.5, 0.5, 0.05, 0.05, 0.01]  # N m s/rad, small on the light wrist joints
    payload = max_error(ComputedTorqueSim(wam, kp=KP, kd=KD, payload=2.0).run(*args))
    rubbing = max_error(ComputedTorqueSim(wam, kp=KP, kd=KD, viscous_friction=friction).run(*args))
    both = ComputedTorqueSim(wam, kp=KP, kd=KD, payload=2.0, viscous_friction=friction).run(*args)
    assert payload > 10 * max_error(nominal)
    assert rubbing > 3 * max_error(nominal)
    assert max_error(both) > 10 * max_error(nominal)
    assert both.saturated == 0  # the error comes from the mismatch, not from the effort limits


def test_payload_is_a_point_mass_at_the_wrist_centre(wam):
    # Holding still, the plant's extra gravity torque J^T (0, 0, m g) is balanced by the PD term only:
    # M(q) Kp (q_ref - q) = J(q)^T m g e_z  at the final, settled state (J: wrist-centre position Jacobian).
    mass = 2.0
    result = ComputedTorqueSim(wam, kp=KP, kd=KD, payload=mass).run(*hold(Q_C), output="control")
    q_end = result.q_true[-1]
    data = wam.model.createData()
    jacobian = pin.computeFrameJacobian(wam.model, data, q_end, wam.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    extra_gravity = jacobian.T @ np.array([0.0, 0.0, mass * 9.81])
    mass_matrix = pin.crba(wam.model, data, q_end)
    mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
    predicted = np.linalg.solve(KP * mass_matrix, -extra_gravity)  # q - q_ref, from Kp M (q_ref - q) = extra
    # A settled state (1.5 s = 45 time constants) is an exact fixed point of the integrator: tight tolerance.
    np.testing.assert_allclose(result.tracking_error()[-1], predicted, rtol=1e-6, atol=1e-6 * np.abs(predicted).max())
    assert np.abs(predicted).max() > 1e-3  # the check is not vacuous


def test_friction_too_stiff_for_the_step_is_refused(wam):
    args = sinusoid(duration=0.5)
    with pytest.raises(ValueError, match="substeps >= 3"):
        ComputedTorqueSim(wam, viscous_friction=1.0).run(*args)  # J7: 1 / 3.8e-4 kg m^2 -> h lambda = 2.7
    result = ComputedTorqueSim(wam, viscous_friction=1.0, substeps=3).run(*args)
    assert np.all(np.isfinite(result.q))


# -------------------------------------------------------------------------------------- saturation and limits


def test_effort_saturation_is_reported(wam):
    t, q, qd, qdd = hold(Q_C, duration=0.5)
    q0 = Q_C + np.array([0.5, -0.4, 0.5, 0.5, 0.0, 0.0, 0.0])  # 0.5 rad off: Kp e = 450 rad/s^2 demanded
    result = ComputedTorqueSim(wam, kp=KP, kd=KD).run(t, q, qd, qdd, q0=q0, output="control")
    assert result.saturated > 0
    assert result.saturated_per_joint[0] > 0 and result.saturated_per_joint[3] > 0
    assert np.all(np.abs(result.effort) <= wam.tau_max)
    assert np.isclose(np.abs(result.effort[:, 0]).max(), wam.tau_max[0])
    assert np.abs(result.tracking_error()[-1]).max() < 0.01  # saturation slows the approach; still converges


def test_joint_limits_clamp_position_and_outward_velocity(wam):
    start = Q_C.copy()
    start[3] = 2.9
    goal = start.copy()
    goal[3] = 3.4  # J4 upper limit is 3.1
    t = np.arange(1001) / 500.0
    s = np.clip(t / 1.0, 0, 1)[:, None]
    q = start + (goal - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    result = ComputedTorqueSim(wam, kp=KP, kd=KD).run(t, q, qd, qdd, output="control")
    assert result.limit_hits > 0
    assert result.limit_hits_per_joint[3] == result.limit_hits
    assert np.all(result.limit_hits_per_joint[[0, 1, 2, 4, 5, 6]] == 0)
    assert result.q_true[:, 3].max() <= wam.q_upper[3]
    at_limit = result.q_true[:, 3] == wam.q_upper[3]
    assert at_limit.sum() >= result.limit_hits
    assert np.all(result.qd_true[at_limit, 3] <= 0)


# ---------------------------------------------------------------------------------------------------- noise


def test_noise_is_reproducible_with_a_seed(wam):
    args = sinusoid(duration=1.0)
    first = ComputedTorqueSim(wam, noise_std=1e-3, seed=11).run(*args)
    again = ComputedTorqueSim(wam, noise_std=1e-3, seed=11).run(*args)
    other = ComputedTorqueSim(wam, noise_std=1e-3, seed=12).run(*args)
    for name in ("q", "qd", "effort", "q_true"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
        assert not np.array_equal(getattr(first, name), getattr(other, name))
    measured = (first.q - first.q_true)
    assert 0.8e-3 < measured.std() < 1.2e-3 and abs(measured.mean()) < 2e-4


def test_successive_runs_draw_fresh_noise(wam):
    args = sinusoid(duration=0.5)
    sim = ComputedTorqueSim(wam, noise_std=1e-3, velocity_noise_std=1e-2, seed=5)
    a, b = sim.run(*args), sim.run(*args)
    assert not np.array_equal(a.q, b.q)
    assert 0.8e-2 < (a.qd - a.qd_true).std() < 1.2e-2


# ------------------------------------------------------------------------------------------- grids and batches


def test_output_grids(wam):
    t, q, qd, qdd = sinusoid(duration=1.0, ref_rate=500.0)
    sim = ComputedTorqueSim(wam)
    control = sim.run(t, q, qd, qdd, output="control")
    reference = sim.run(t, q, qd, qdd)
    assert isinstance(reference, SimResult) and reference.output == "reference"
    assert control.q.shape == (1001, 7) and np.allclose(np.diff(control.t), 1e-3)
    assert reference.q.shape == (501, 7)
    np.testing.assert_array_equal(reference.t, t)
    np.testing.assert_array_equal(reference.q_ref, q)
    # 500 Hz reference times are every second control sample: decimation copies them.
    for name in ("q", "qd", "qdd", "effort"):
        np.testing.assert_array_equal(getattr(reference, name), getattr(control, name)[::2])
    np.testing.assert_allclose(control.q_ref[::2], q, atol=1e-15)


def test_batch_matches_single_runs(wam):
    t, q1, qd1, qdd1 = sinusoid(duration=0.5)
    _, q2, qd2, qdd2 = sinusoid(duration=0.5, amplitude=-AMPLITUDE, period=1.5)
    sim = ComputedTorqueSim(wam, payload=1.0)
    batch = sim.run(t, np.stack([q1, q2]), np.stack([qd1, qd2]), np.stack([qdd1, qdd2]))
    assert batch.q.shape == (2, t.size, 7) and batch.saturated.shape == (2,)
    for k, single in enumerate([sim.run(t, q1, qd1, qdd1), sim.run(t, q2, qd2, qdd2)]):
        np.testing.assert_array_equal(batch.q[k], single.q)
        np.testing.assert_array_equal(batch.effort[k], single.effort)
        assert batch.saturated[k] == single.saturated


def test_the_wrist_follows_the_reference_in_cartesian_space(wam, nominal):
    # To first order a joint error e_j moves the wrist by r_j |e_j|, r_j the wrist's distance from axis j, at
    # most the largest shoulder-wrist distance: upper arm plus forearm of the DH table (Barrett D1001 Table 5),
    # hypot(0.55, 0.045) + hypot(0.3, 0.045) = 0.8552 m.  |dx| <= 0.8552 sum_j |e_j| (+ 1 % for the second-order
    # terms).
    reach = np.hypot(published.DH_D[2], published.DH_A[2]) + np.hypot(published.DH_D[4], published.DH_A[3])
    assert reach == pytest.approx(0.8552, abs=5e-5)
    wrist, target = forward_kinematics(wam, nominal.q_true), forward_kinematics(wam, nominal.q_ref)
    distance = np.linalg.norm(wrist - target, axis=1)
    assert np.all(distance <= 1.01 * reach * np.abs(nominal.tracking_error()).sum(axis=1) + 1e-12)
    assert distance.max() > 1e-6


# ----------------------------------------------------------------------------------------------- validation


@pytest.mark.parametrize("change, words", [
    (lambda a: {**a, "q_ref": a["q_ref"][:, :6]}, ["q_ref", "(501, 7)"]),
    (lambda a: {**a, "qd_ref": a["qd_ref"][:-1]}, ["qd_ref", "like q_ref"]),
    (lambda a: {**a, "qdd_ref": np.where(np.arange(7) == 2, np.nan, a["qdd_ref"])}, ["qdd_ref", "finite"]),
    (lambda a: {**a, "t_ref": a["t_ref"][:-1]}, ["q_ref", "len(t_ref)"]),
    (lambda a: {**a, "t_ref": a["t_ref"][::-1]}, ["t_ref", "increasing"]),
    (lambda a: {**a, "q0": np.zeros(6)}, ["q0", "(7,)"]),
    (lambda a: {**a, "qd0": np.zeros((2, 7))}, ["qd0", "(7,)"]),
    (lambda a: {**a, "output": "both"}, ["output", "reference"]),
])
def test_run_rejects_bad_arguments(wam, change, words):
    t, q, qd, qdd = sinusoid(duration=1.0)
    args = change({"t_ref": t, "q_ref": q, "qd_ref": qd, "qdd_ref": qdd})
    with pytest.raises(ValueError) as info:
        ComputedTorqueSim(wam).run(**args)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("kwargs, word", [
    ({"kp": np.ones(6)}, "kp"), ({"kd": -1.0}, "kd"), ({"rate": 0.0}, "rate"), ({"payload": -1.0}, "payload"),
    ({"viscous_friction": [1.0, 2.0]}, "viscous_friction"), ({"noise_std": np.nan}, "noise_std"),
    ({"integrator": "euler"}, "integrator"), ({"substeps": 0}, "substeps"),
    ({"payload": 1.0, "payload_frame": "hand"}, "frame"),
])
def test_constructor_rejects_bad_arguments(wam, kwargs, word):
    with pytest.raises(ValueError, match=word):
        ComputedTorqueSim(wam, **kwargs)


def test_other_robot_runs(wam):
    panda = load_robot("panda")
    centre = (panda.q_lower + panda.q_upper) / 2
    result = ComputedTorqueSim(panda).run(*sinusoid(duration=1.0, centre=centre, amplitude=0.1 * np.ones(7)))
    assert max_error(result) < 1e-3 and result.saturated == 0
