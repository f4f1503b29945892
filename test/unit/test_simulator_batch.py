"""Batch simulation: a batch of K rollouts stepped together equals K single runs, bit for bit, and a plain
per-rollout, per-step reference loop (written here from the module's documented model) to rounding."""
import numpy as np
import pinocchio as pin
import pytest

from dmp_learning.robot.model import load_robot
from dmp_learning.robot.simulator import ComputedTorqueSim

Q_C = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])
KP, KD = 900.0, 60.0
FRICTION = np.array([1.0, 1.0, 0.5, 0.5, 0.05, 0.05, 0.01])  # N m s/rad, stable at 1 kHz
FIELDS = ("q", "qd", "qdd", "effort", "q_true", "qd_true", "q_ref", "qd_ref")
COUNTS = ("saturated", "limit_hits", "overspeed", "saturated_per_joint", "limit_hits_per_joint")


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


def three_rollouts(duration=1.0, ref_rate=1000.0):
    """(t, q, qd, qdd, q0) for a batch of three that behave differently: 0 tracks a sinusoid quietly, 1 starts
    0.5 rad off on J1/J2/J4 (effort saturation), 2 drives J4 past its upper limit of 3.1 rad (limit hits)."""
    t = np.arange(int(round(duration * ref_rate)) + 1) / ref_rate
    w = 2 * np.pi / 2.0
    amplitude = 0.3 * np.array([1.0, 0.5, 1.0, 0.5, 1.0, 1.0, 1.0])
    s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
    sine = (Q_C + amplitude * s, amplitude * w * c, -amplitude * w**2 * s)
    still = (np.tile(Q_C, (t.size, 1)), np.zeros((t.size, 7)), np.zeros((t.size, 7)))
    start, goal = Q_C.copy(), Q_C.copy()
    start[3], goal[3] = 2.9, 3.4
    x = np.clip(t / (0.6 * duration), 0, 1)[:, None]
    ramp_q = start + (goal - start) * (10 * x**3 - 15 * x**4 + 6 * x**5)
    ramp_qd = np.gradient(ramp_q, t, axis=0)
    ramp = (ramp_q, ramp_qd, np.gradient(ramp_qd, t, axis=0))
    q, qd, qdd = (np.stack(parts) for parts in zip(sine, still, ramp))
    q0 = q[:, 0].copy()
    q0[1] += np.array([0.5, -0.4, 0.0, 0.5, 0.0, 0.0, 0.0])
    return t, q, qd, qdd, q0


def reference_loop(robot, t, q_ref, qd_ref, qdd_ref, q0, payload, friction, noise_std, vel_noise_std, seed,
                   substeps=1, rate=1000.0):
    """The documented simulator, one rollout and one control step at a time (control-rate reference,
    semi-implicit Euler, pinocchio.rnea / pinocchio.aba in their default convention).  Noise is drawn as
    documented: per rollout in order, its positions' noise for all samples, then its velocities'."""
    rng = np.random.default_rng(seed)
    ctrl, ctrl_data = robot.model, robot.model.createData()
    plant = pin.Model(robot.model)
    frame = plant.frames[plant.getFrameId(robot.ee_frame)]
    plant.inertias[frame.parentJoint] = plant.inertias[frame.parentJoint] + pin.Inertia(
        payload, np.array(frame.placement.translation), np.zeros((3, 3)))
    plant_data = plant.createData()
    h = 1.0 / (rate * substeps)
    n_traj, n, nv = q_ref.shape
    out = {name: np.zeros((n_traj, n, nv)) for name in ("q", "qd", "q_true", "qd_true", "qdd", "effort")}
    sat = np.zeros((n_traj, n, nv), dtype=bool)
    hit = np.zeros((n_traj, n, nv), dtype=bool)
    for r in range(n_traj):
        noise_q = rng.standard_normal((n, nv)) * noise_std
        noise_v = rng.standard_normal((n, nv)) * vel_noise_std
        q, v = q0[r].copy(), qd_ref[r, 0].copy()
        for k in range(n):
            qm, vm = q + noise_q[k], v + noise_v[k]
            a_cmd = qdd_ref[r, k] + KD * (qd_ref[r, k] - vm) + KP * (q_ref[r, k] - qm)
            tau = pin.rnea(ctrl, ctrl_data, qm, vm, a_cmd)
            effort = np.clip(tau, -robot.tau_max, robot.tau_max)
            qdd = pin.aba(plant, plant_data, q, v, effort - friction * v).copy()
            for name, value in (("q", qm), ("qd", vm), ("q_true", q), ("qd_true", v), ("qdd", qdd),
                                ("effort", effort)):
                out[name][r, k] = value
            sat[r, k] = tau != effort
            if k == n - 1:
                break
            for _ in range(substeps):
                acc = pin.aba(plant, plant_data, q, v, effort - friction * v)
                v = v + h * acc
                q = q + h * v
                for j in range(nv):
                    if q[j] < robot.q_lower[j]:
                        q[j], v[j], hit[r, k + 1, j] = robot.q_lower[j], max(v[j], 0.0), True
                    elif q[j] > robot.q_upper[j]:
                        q[j], v[j], hit[r, k + 1, j] = robot.q_upper[j], min(v[j], 0.0), True
    return out, sat.any(axis=2).sum(axis=1), hit.any(axis=2).sum(axis=1)


@pytest.mark.parametrize("substeps", [1, 3])
def test_batch_agrees_with_a_per_step_reference_loop(wam, substeps):
    # Payload, friction, noise on positions and velocities, saturation and joint limits all at once.  The
    # reference loop uses pinocchio.aba's LOCAL convention where the batch uses abaInParallel (WORLD), and
    # computes a_cmd in a different order: agreement to rounding (1e-13 relative seen), not bit for bit.
    t, q, qd, qdd, q0 = three_rollouts(duration=0.6)
    sim = ComputedTorqueSim(wam, kp=KP, kd=KD, payload=1.5, viscous_friction=FRICTION, noise_std=1e-3,
                            velocity_noise_std=1e-2, seed=21, substeps=substeps)
    batch = sim.run(t, q, qd, qdd, q0=q0, output="control")
    ref, saturated, limit_hits = reference_loop(wam, t, q, qd, qdd, q0, 1.5, FRICTION, 1e-3, 1e-2, 21, substeps)
    for name, value in ref.items():
        scale = np.abs(value).max()
        np.testing.assert_allclose(getattr(batch, name), value, rtol=0, atol=1e-11 * scale, err_msg=name)
    np.testing.assert_array_equal(batch.saturated, saturated)
    np.testing.assert_array_equal(batch.limit_hits, limit_hits)
    # The scenario exercises what it claims to: rollout 0 is quiet, 1 saturates, 2 hits the J4 limit.
    assert batch.saturated[0] == 0 and batch.limit_hits[0] == 0
    assert batch.saturated[1] > 0 and batch.limit_hits[1] == 0
    assert batch.limit_hits[2] > 0 and batch.limit_hits_per_joint[2, 3] == batch.limit_hits[2]


@pytest.mark.parametrize("kwargs", [
    {},
    {"substeps": 3},
    {"integrator": "rk4"},
    {"integrator": "rk4", "substeps": 2, "viscous_friction": FRICTION},
    {"payload": 1.5, "viscous_friction": FRICTION, "velocity_noise_std": 1e-2},
    {"noise_std": 0.0},
], ids=["euler", "euler-3-substeps", "rk4", "rk4-2-substeps-friction", "euler-mismatch-velocity-noise",
        "euler-noise-free-exact-cancellation"])
@pytest.mark.parametrize("output", ["reference", "control"])
def test_batch_equals_successive_single_runs_bit_for_bit(wam, kwargs, output):
    # Rollout k of a batch gets the noise of the k-th of K successive single runs (same seed) and nothing else
    # of the batch leaks into it (limits and saturation of its neighbours included), so the results are equal.
    t, q, qd, qdd, q0 = three_rollouts(duration=0.5, ref_rate=500.0)
    kwargs = {"noise_std": 1e-3, "seed": 4, **kwargs}     # noise-free: the saturating neighbour calls aba alone
    batch = ComputedTorqueSim(wam, kp=KP, kd=KD, **kwargs).run(t, q, qd, qdd, q0=q0, output=output)
    one_by_one = ComputedTorqueSim(wam, kp=KP, kd=KD, **kwargs)
    singles = [one_by_one.run(t, q[k], qd[k], qdd[k], q0=q0[k], output=output) for k in range(3)]
    assert batch.q.shape == (3,) + singles[0].q.shape
    for k, single in enumerate(singles):
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(batch, name)[k], getattr(single, name), err_msg=name)
        for name in COUNTS:
            np.testing.assert_array_equal(getattr(batch, name)[k], getattr(single, name), err_msg=name)
    assert batch.limit_hits[2] > 0 and batch.saturated[1] > 0  # the neighbours really were clamped / saturated


def test_batch_rollouts_get_independent_noise(wam):
    t, q, qd, qdd, _ = three_rollouts(duration=0.5)
    batch = ComputedTorqueSim(wam, noise_std=2e-3, velocity_noise_std=1e-2, seed=8).run(t, q, qd, qdd)
    noise_q, noise_v = batch.q - batch.q_true, batch.qd - batch.qd_true
    for k in range(3):
        assert 0.9 * 2e-3 < noise_q[k].std() < 1.1 * 2e-3
        assert 0.9 * 1e-2 < noise_v[k].std() < 1.1 * 1e-2
    # Different streams per rollout (not one stream repeated), uncorrelated with each other.
    corr = np.corrcoef(noise_q.reshape(3, -1))
    assert np.abs(corr[np.triu_indices(3, 1)]).max() < 0.05


def test_euler_batches_converge_to_the_rk4_batch(wam):
    # With the torque held over each control period, Euler with more and more substeps converges (first order)
    # to the exact zero-order-hold solution, which RK4 with one substep matches to O(h^4): the Euler-RK4
    # difference of every rollout shrinks 4x per 4x substeps.  An RK4 that is only first-order accurate, or a
    # friction term held across substeps, stops that shrinking.  Friction makes qdd depend on qd within a step.
    t, q, qd, qdd, q0 = three_rollouts(duration=0.5)
    pair = slice(0, 2)  # the sinusoid and the saturating start: no limit clamping to interfere

    def run(**kwargs):
        sim = ComputedTorqueSim(wam, kp=KP, kd=KD, viscous_friction=FRICTION, payload=1.5, **kwargs)
        return sim.run(t, q[pair], qd[pair], qdd[pair], q0=q0[pair], output="control").q_true

    rk4 = run(integrator="rk4")
    gaps = [np.abs(run(substeps=sub) - rk4).max(axis=(1, 2)) for sub in (2, 8, 32)]
    for k in range(2):
        assert 3.0 < gaps[0][k] / gaps[1][k] < 5.0
        assert 3.0 < gaps[1][k] / gaps[2][k] < 5.0
    lag = KD / KP * 0.5e-3 * np.abs(qdd[0]).max()
    assert gaps[0][0] > 0.2 * lag / 2  # the first-order lag is really there at 2 substeps


def test_threads_do_not_change_the_results(wam):
    t, q, qd, qdd, q0 = three_rollouts(duration=0.3)
    one = ComputedTorqueSim(wam, noise_std=1e-3, seed=2).run(t, q, qd, qdd, q0=q0)
    two = ComputedTorqueSim(wam, noise_std=1e-3, seed=2, num_threads=2).run(t, q, qd, qdd, q0=q0)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)


def test_num_threads_is_validated(wam):
    with pytest.raises(ValueError, match="num_threads"):
        ComputedTorqueSim(wam, num_threads=0)


def test_friction_check_names_the_unstable_rollout(wam):
    # J5's inertia about its axis is smallest with J6 at 0: 7.6 N m s/rad on J5 gives h lambda = 2.11 there
    # (unstable for semi-implicit Euler at 1 kHz) and 1.87 with J6 at 1.5 rad.
    friction = np.zeros(7)
    friction[4] = 7.6
    t, q, qd, qdd, _ = three_rollouts(duration=0.2)
    q0 = np.stack([Q_C, Q_C, Q_C])
    q0[[0, 2], 5] = 1.5
    sim = ComputedTorqueSim(wam, viscous_friction=friction)
    with pytest.raises(ValueError, match="rollout 1") as info:
        sim.run(t, q, qd, qdd, q0=q0)
    assert "substeps >= 3" in str(info.value)
    q0[1, 5] = 1.5
    assert np.all(np.isfinite(sim.run(t, q, qd, qdd, q0=q0).q))


def test_a_batch_of_one_is_a_single_run(wam):
    t, q, qd, qdd, q0 = three_rollouts(duration=0.3)
    sim_a, sim_b = ComputedTorqueSim(wam, noise_std=1e-3, seed=3), ComputedTorqueSim(wam, noise_std=1e-3, seed=3)
    batch = sim_a.run(t, q[2:], qd[2:], qdd[2:], q0=q0[2:])
    single = sim_b.run(t, q[2], qd[2], qdd[2], q0=q0[2])
    assert batch.q.shape == (1,) + single.q.shape and batch.limit_hits.shape == (1,)
    assert isinstance(single.limit_hits, int) and single.limit_hits > 0
    np.testing.assert_array_equal(batch.q[0], single.q)
    assert batch.limit_hits[0] == single.limit_hits


@pytest.mark.parametrize("output", ["reference", "control"])
@pytest.mark.parametrize("rollouts", [None, slice(2, 3), slice(0, 3)], ids=["single", "batch-of-one", "batch"])
def test_result_arrays_are_separate(wam, output, rollouts):
    # Without noise q equals q_true, but they are two arrays: a caller that edits one must not change the other.
    t, q, qd, qdd, _ = three_rollouts(duration=0.2)
    pick = 0 if rollouts is None else rollouts
    result = ComputedTorqueSim(wam).run(t, q[pick], qd[pick], qdd[pick], output=output)
    np.testing.assert_array_equal(result.q, result.q_true)
    names = ("q", "qd", "qdd", "effort", "q_true", "qd_true", "q_ref", "qd_ref")
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            assert not np.shares_memory(getattr(result, first), getattr(result, second)), (first, second)


def test_rollouts_with_their_own_noise_streams_equal_their_own_runs(wam):
    # Two learning runs stepped as one batch: each rollout draws from the stream it is given, so the batch
    # equals each run's rollouts simulated alone by a simulator seeded with that run's seed.
    t, q, qd, qdd, q0 = three_rollouts(duration=0.5, ref_rate=500.0)
    seeds = [3, 11, 3]
    rngs = [np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])]
    batch = ComputedTorqueSim(wam, noise_std=1e-3, seed=99).run(t, q, qd, qdd, q0=q0,
                                                                  rngs=[rngs[0], rngs[1], rngs[0]])
    alone = {s: ComputedTorqueSim(wam, noise_std=1e-3, seed=s) for s in set(seeds)}
    singles = [alone[s].run(t, q[k], qd[k], qdd[k], q0=q0[k]) for k, s in enumerate(seeds)]
    for k, single in enumerate(singles):
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(batch, name)[k], getattr(single, name), err_msg=name)
    with pytest.raises(ValueError, match=r"rngs must hold one numpy Generator per rollout \(3\), got 2"):
        ComputedTorqueSim(wam).run(t, q, qd, qdd, rngs=rngs)


def count_aba_calls(monkeypatch):
    calls = []
    original = pin.abaInParallel

    def counted(*args):
        calls.append(args[2].shape[1])
        return original(*args)

    monkeypatch.setattr(pin, "abaInParallel", counted)
    return calls


def test_exact_cancellation_skips_the_plant_only_where_it_changes_nothing(wam, monkeypatch):
    # The perfect-model, noise-free plant: qdd = a_cmd where no torque saturates.  Against always calling aba:
    # equal to rounding, and aba still runs at every step with a saturated joint (rollout 1 starts 0.5 rad off).
    t, q, qd, qdd, q0 = three_rollouts(duration=0.5, ref_rate=500.0)
    calls = count_aba_calls(monkeypatch)
    full = ComputedTorqueSim(wam, kp=KP, kd=KD, exact_cancellation=False).run(t, q, qd, qdd, q0=q0, output="control")
    n = full.t.size
    assert len(calls) == n
    calls.clear()
    fast = ComputedTorqueSim(wam, kp=KP, kd=KD).run(t, q, qd, qdd, q0=q0, output="control")
    # a saturated torque is exactly +-tau_max: the steps at which some joint of some rollout is held there
    steps_with_saturation = int(np.count_nonzero((np.abs(full.effort) == wam.tau_max).any(axis=(0, 2))))
    assert 0 < len(calls) == steps_with_saturation < n
    assert all(c == 3 for c in calls)                      # the whole batch, when one of its rollouts saturates
    for name in FIELDS:
        np.testing.assert_allclose(getattr(fast, name), getattr(full, name), rtol=1e-9, atol=1e-10, err_msg=name)
    for name in COUNTS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name), err_msg=name)


@pytest.mark.parametrize("kwargs", [{"payload": 1.5}, {"viscous_friction": FRICTION}, {"noise_std": 1e-3},
                                    {"substeps": 2}, {"integrator": "rk4"}],
                         ids=["payload", "friction", "noise", "substeps", "rk4"])
def test_any_other_plant_always_runs_aba(wam, monkeypatch, kwargs):
    t, q, qd, qdd, q0 = three_rollouts(duration=0.2, ref_rate=500.0)
    calls = count_aba_calls(monkeypatch)
    result = ComputedTorqueSim(wam, kp=KP, kd=KD, **kwargs).run(t, q[:1], qd[:1], qdd[:1], output="control")
    per_step = 4 if kwargs.get("integrator") == "rk4" else kwargs.get("substeps", 1)
    assert len(calls) == (result.t.size - 1) * per_step + 1


def test_a_reference_on_the_control_grid_is_copied_and_one_off_it_interpolated():
    # The realtime mode simulates each tick on a control-rate grid built as k / rate, the simulator's control
    # grid is t0 + k dt: the same to rounding, so every sample is copied, as the interpolation would give it.
    # A grid of the same size off by a thousandth of a period is interpolated.
    from dmp_learning.robot._stepping import resample, same_grid

    rate = 1000.0
    t_src = 100.0 + np.arange(7) * (1.0 / rate)
    t_dst = 100.0 + np.arange(7) / rate
    y = np.random.default_rng(1).standard_normal((2, 7, 3))
    assert same_grid(t_src, t_dst)
    copied = resample(t_src, y, t_dst)
    np.testing.assert_array_equal(copied, resample(t_src, y, t_dst, same=False))
    np.testing.assert_array_equal(copied, y)
    assert copied.flags.c_contiguous and not np.shares_memory(copied, y)
    off = t_dst + np.r_[0.0, np.full(5, 1e-3 / rate), 0.0]
    assert not same_grid(t_src, off)
    expected = np.stack([np.stack([np.interp(off, t_src, y[k, :, j]) for j in range(3)], axis=1) for k in range(2)])
    np.testing.assert_allclose(resample(t_src, y, off), expected, rtol=0, atol=1e-12)
    assert not np.array_equal(resample(t_src, y, off), y)
