from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import interp1d

from dmp_learning.core.dmp import Dmp, differentiate, integrate, minimum_jerk

Y0 = np.array([0.0, 0.5, -0.3])
GOAL = np.array([1.0, -0.5, 0.2])


def demo(t):
    """Smooth 3-DoF demonstration starting and ending at rest (min jerk plus a bump that vanishes at the ends)."""
    y, _, _ = minimum_jerk(Y0, GOAL, t)
    return y + 0.1 * np.sin(np.pi * t / t[-1])[:, None] ** 2 * np.array([1.0, -1.0, 0.5])


@pytest.fixture(scope="module")
def fitted():
    t = np.linspace(0, 2, 1001)
    return t, demo(t), Dmp.fit(t, demo(t), n_basis=30)


def test_fit_reproduces_demonstration(fitted):
    # Bound: the demonstration moves up to 1 rad; with 30 kernels over 2 s the least-squares forcing term leaves
    # a residual well below 0.1 % of that (the stable DMP dynamics filter it twice), and the Savitzky-Golay
    # derivatives are exact for cubic motion, so the reproduction error must stay under 1e-3 rad.
    t, y, dmp = fitted
    err = dmp.reproduction_error(t, y)
    assert err.shape == (3,)
    assert np.all(err < 1e-3)


def test_fit_error_falls_with_more_kernels():
    t = np.linspace(0, 2, 1001)
    errs = [Dmp.fit(t, demo(t), n_basis=n).reproduction_error(t, demo(t)).max() for n in (5, 10, 20)]
    assert errs[0] > 3 * errs[1] > 9 * errs[2]


def test_rollout_matches_fine_step_ode_solution(fitted):
    _, _, dmp = fitted
    theta = dmp.theta + np.random.default_rng(3).normal(scale=20.0, size=dmp.theta.shape)
    y, yd, ydd = dmp.rollout(theta)
    f = interp1d(dmp.times(), dmp.forcing(theta), axis=0)          # first-order hold, as the rollout assumes

    def rhs(t, s):
        pos, vel = s[:3], s[3:]
        acc = (dmp.alpha_z * (dmp.beta_z * (dmp.goal - pos) - dmp.tau * vel) + f(min(t, dmp.duration))) / dmp.tau**2
        return np.concatenate([vel, acc])

    sol = solve_ivp(rhs, (0, dmp.duration), np.concatenate([dmp.y0, dmp.yd0]), t_eval=dmp.times(),
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    assert np.max(np.abs(sol.y[:3].T - y)) < 1e-6
    assert np.max(np.abs(sol.y[3:].T - yd)) < 1e-5
    acc_ref = np.array([rhs(tt, s)[3:] for tt, s in zip(sol.t, sol.y.T)])
    assert np.max(np.abs(acc_ref - ydd)) < 1e-4


def test_batch_rollout_equals_individual_rollouts(fitted):
    _, _, dmp = fitted
    thetas = dmp.theta + np.random.default_rng(0).normal(scale=5.0, size=(4,) + dmp.theta.shape)
    batch = dmp.rollout(thetas)
    assert batch[0].shape == (4, dmp.n_steps, 3)
    for k in range(4):
        single = dmp.rollout(thetas[k])
        for b, s in zip(batch, single):
            # one matrix product either way; only BLAS's blocking may differ, so equal to rounding
            assert np.allclose(b[k], s, rtol=0, atol=1e-12)
        assert np.allclose(batch[0][k], integrate(dmp.forcing(thetas[k]), dmp.y0, dmp.goal, dmp.tau, dmp.dt,
                                                     dmp.yd0)[0],
                           rtol=0, atol=1e-10)


def test_goal_change_converges_to_new_goal(fitted):
    _, _, dmp = fitted
    new_goal = dmp.goal + np.array([0.3, -0.2, 0.1])
    y, _, _ = dmp.rollout(goal=new_goal, tau=dmp.tau)
    # f -> 0 as the phase decays, so the spring-damper settles on the goal; the remaining offset is what the
    # forcing term still pushes at t = tau (the same as for the original goal).
    y_orig, _, _ = dmp.rollout()
    assert np.allclose(y[-1] - new_goal, y_orig[-1] - dmp.goal, atol=0.05)
    assert np.linalg.norm(y[-1] - new_goal) < np.linalg.norm(y[-1] - dmp.goal)
    # The change is linear in the goal: the offset trajectory is the step response of the transformation
    # system (zero forcing) from the start's error.
    zero_f = np.zeros((dmp.n_steps, 3))
    step_new = integrate(zero_f, dmp.y0, new_goal, dmp.tau, dmp.dt)[0]
    step_old = integrate(zero_f, dmp.y0, dmp.goal, dmp.tau, dmp.dt)[0]
    assert np.allclose(y - y_orig, step_new - step_old, atol=1e-10)


def test_start_change_moves_initial_state(fitted):
    _, _, dmp = fitted
    y, yd, _ = dmp.rollout(y0=dmp.y0 + 0.1)
    assert np.allclose(y[0], dmp.y0 + 0.1) and np.array_equal(yd[0], dmp.yd0)


def test_tau_scaling_replays_the_same_path_slower(fitted):
    _, _, dmp = fitted
    y1, yd1, ydd1 = dmp.rollout()
    y2, yd2, ydd2 = dmp.rollout(tau=2 * dmp.tau)
    assert y2.shape[0] == 2 * (dmp.n_steps - 1) + 1
    # y_2(2 t) = y_1(t), y_2' = y_1' / 2, y_2'' = y_1'' / 4: the DMP equations are invariant under t -> 2t,
    # tau -> 2 tau (up to the first-order-hold interpolation of f, which differs on the finer grid).
    assert np.max(np.abs(y2[::2] - y1)) < 1e-4
    assert np.max(np.abs(yd2[::2] - yd1 / 2)) < 1e-3
    assert np.max(np.abs(ydd2[::2] - ydd1 / 4)) < 1e-2


def test_non_uniform_samples_are_resampled(fitted):
    t, y, dmp = fitted
    rng = np.random.default_rng(1)
    t_nu = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2, 999)]))
    dmp_nu = Dmp.fit(t_nu, demo(t_nu), n_basis=30)
    assert dmp_nu.n_steps == t_nu.size
    assert np.all(dmp_nu.reproduction_error(t, y) < 2e-3)


def test_differentiator_is_exact_for_cubics():
    t = np.linspace(0, 1, 201)
    y = (t**3 - 2 * t**2)[:, None]
    yd, ydd = differentiate(y, t[1] - t[0])
    assert np.allclose(yd[:, 0], 3 * t**2 - 4 * t, atol=1e-9)
    assert np.allclose(ydd[:, 0], 6 * t - 4, atol=1e-7)


def test_dual_layer_weights_start_at_zero_and_act(fitted):
    t, y, _ = fitted
    dmp = Dmp.fit(t, y, n_basis=30, n_exc=5)
    assert dmp.theta_e.shape == (3, 5) and not np.any(dmp.theta_e)
    y0, _, _ = dmp.rollout()
    y1, _, ydd1 = dmp.rollout(theta_e=np.full((3, 5), 50.0))
    assert not np.allclose(y0, y1)
    # g_e vanishes at x = 1, so the second layer adds no acceleration at the first sample
    assert np.allclose(ydd1[0], dmp.rollout()[2][0])



def test_with_dual_layer_adds_a_zero_layer_that_leaves_the_rollout_unchanged(fitted):
    # the one place a second layer (Eq. 5) is added: the dual strategy, the generator and the DMP executor use it
    _, _, dmp = fitted
    dual = dmp.with_dual_layer(4)
    assert (dmp.n_exc, dual.n_exc) == (0, 4) and dual.theta_e.shape == (3, 4) and not dual.theta_e.any()
    np.testing.assert_allclose(dual.rollout()[0], dmp.rollout()[0], atol=1e-12)
    np.testing.assert_array_equal(dual.theta, dmp.theta)
    assert dual.with_dual_layer(4) is dual and dmp.with_dual_layer(0) is dmp
    assert dual.with_dual_layer(2).n_exc == 2 and dual.with_dual_layer(0).n_exc == 0
    with pytest.raises(ValueError, match="n_exc must be an integer >= 0"):
        dmp.with_dual_layer(-1)
    # a learned layer is part of the movement: no other size (nor none) replaces it
    learned = replace(dual, theta_e=np.full((3, 4), 50.0))
    assert learned.with_dual_layer(4) is learned
    for n in (0, 2):
        with pytest.raises(ValueError, match="n_exc must be the model's own 4 second-layer kernels"):
            learned.with_dual_layer(n)

@pytest.mark.parametrize("suffix", [".yaml", ".npz"])
def test_save_and_load_round_trip(fitted, tmp_path, suffix):
    t, y, _ = fitted
    dmp = Dmp.fit(t, y, n_basis=12, n_exc=4, joint_names=["a", "b", "c"], metadata={"robot": "test"})
    dmp.theta_e[:] = 1.5
    back = Dmp.load(dmp.save(tmp_path / f"model{suffix}"))
    assert back.joint_names == ["a", "b", "c"] and back.metadata == {"robot": "test"}
    for name in ("theta", "theta_e", "y0", "goal"):
        assert np.array_equal(getattr(back, name), getattr(dmp, name))
    assert back.tau == dmp.tau and back.dt == dmp.dt and back.n_steps == dmp.n_steps
    assert np.array_equal(back.rollout()[0], dmp.rollout()[0])


def test_load_rejects_foreign_files(tmp_path):
    (tmp_path / "x.yaml").write_text("just: a mapping\n")
    with pytest.raises(ValueError, match="not a dmp_learning DMP model"):
        Dmp.load(tmp_path / "x.yaml")
    with pytest.raises(ValueError, match="not a readable file"):
        Dmp.load(tmp_path / "missing.yaml")
    (tmp_path / "m.txt").write_text("theta: []\n")
    with pytest.raises(ValueError, match=r"\.yaml, \.yml or \.npz"):
        Dmp.load(tmp_path / "m.txt")
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable .npz"):
        Dmp.load(tmp_path / "broken.npz")


T = np.linspace(0, 1, 50)
Y = np.zeros((50, 2))


@pytest.mark.parametrize("args, kwargs, message", [
    ((T, np.zeros((49, 2))), {}, "one row per time sample"),
    ((T, np.zeros(50)), {}, "y must have"),
    ((T[::-1], Y), {}, "strictly increasing"),
    ((np.r_[T[:10], T[9:49]], Y), {}, "strictly increasing"),
    ((T, np.where(np.arange(100).reshape(50, 2) == 7, np.nan, 0.0)), {}, "y must be finite"),
    ((np.r_[T[:-1], np.inf], Y), {}, "t must be finite"),
    ((T, Y), {"n_basis": 60}, "at least n_basis"),
    ((T, Y), {"n_basis": 0}, "n_basis"),
    ((T, Y), {"ridge": -1}, "ridge"),
])
def test_fit_rejects_bad_input(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        Dmp.fit(*args, **kwargs)


def test_rollout_rejects_bad_theta(fitted):
    _, _, dmp = fitted
    with pytest.raises(ValueError, match="theta must have shape"):
        dmp.rollout(np.zeros((3, 7)))
    bad = dmp.theta.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="theta must be finite"):
        dmp.rollout(bad)
    with pytest.raises(ValueError, match="no excitation layer"):
        dmp.rollout(theta_e=np.ones((3, 2)))


def test_equality_compares_every_field(fitted, tmp_path):
    """``==`` compares every field, numpy arrays included: values, arrays and metadata."""
    from dataclasses import replace
    t, y, _ = fitted
    dmp = Dmp.fit(t, y, n_basis=12, n_exc=3, joint_names=["a", "b", "c"], metadata={"robot": "test", "k": [1, 2]})
    same = Dmp.load(dmp.save(tmp_path / "m.yaml"))
    assert same == dmp and not (same != dmp)
    assert replace(dmp) == dmp
    theta = dmp.theta.copy()
    theta[1, 4] += 1e-12
    changed = [replace(dmp, theta=theta), replace(dmp, theta_e=dmp.theta_e + 1.0), replace(dmp, y0=dmp.y0 + 0.1),
               replace(dmp, yd0=dmp.yd0 + 0.1), replace(dmp, tau=2 * dmp.tau),
               replace(dmp, joint_names=["a", "b", "x"]),
               replace(dmp, metadata={"robot": "other", "k": [1, 2]}), replace(dmp, alpha_z=20.0)]
    for other in changed:
        assert other != dmp and not (other == dmp)
    assert dmp != "a model" and dmp != Dmp.fit(t, y, n_basis=13)


def _relative_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean((b - b.mean(axis=0)) ** 2)))


def test_demonstration_cut_mid_movement_is_reproduced_from_its_velocity(fitted):
    """Eq. 1 from the demonstrated state (y0, yd0): a recording that starts in motion is followed from its start."""
    t, y, whole = fitted
    rest_error = _relative_rms(whole.rollout()[0], y)
    cut = 300                                              # 0.6 s into the movement, where it is fast
    t_cut, y_cut = t[cut:] - t[cut], y[cut:]
    dmp = Dmp.fit(t_cut, y_cut, n_basis=30)
    assert np.max(np.abs(dmp.yd0)) > 0.3                   # it really starts in motion (rad/s)
    yd_true = np.gradient(y, t, axis=0)[cut]
    assert np.allclose(dmp.yd0, yd_true, atol=1e-3)
    err = _relative_rms(dmp.rollout()[0], y_cut)
    assert err < 1e-3 and err < 3 * rest_error + 1e-4, f"relative RMS error {err:.2e} (whole movement {rest_error:.2e})"
    y_rest, yd_rest, _ = dmp.rollout(from_rest=True)       # what a robot started at rest would be sent
    assert np.array_equal(yd_rest[0], np.zeros(3)) and _relative_rms(y_rest, y_cut) > 10 * err
    assert np.allclose(dmp.rollout(yd0=np.zeros(3))[0], y_rest)


@pytest.mark.parametrize("suffix", [".yaml", ".npz"])
def test_initial_velocity_is_saved_and_old_files_load_at_rest(fitted, tmp_path, suffix):
    t, y, _ = fitted
    dmp = Dmp.fit(t[300:] - t[300], y[300:], n_basis=20)
    back = Dmp.load(dmp.save(tmp_path / f"m{suffix}"))
    assert np.array_equal(back.yd0, dmp.yd0) and back == dmp
    data = dmp.to_dict()
    del data["yd0"]                                        # a model file written before yd0 existed
    old = Dmp.from_dict(data)
    assert np.array_equal(old.yd0, np.zeros(3))


@pytest.mark.parametrize("window", [5, 25, 101])
@pytest.mark.parametrize("shape", [(400,), (400, 3), (400, 2, 2)])
def test_differentiate_is_savitzky_golay_with_interp_ends(window, shape):
    """Both derivatives equal scipy's Savitzky-Golay filter (mode "interp"), inside and at both ends."""
    from scipy.signal import savgol_filter
    rng = np.random.default_rng(window)
    dt = 0.01
    y = np.cumsum(rng.standard_normal(shape), axis=0) * 0.01
    for deriv, est in zip((1, 2), differentiate(y, dt, window)):
        ref = savgol_filter(y, window, 3, deriv=deriv, delta=dt, axis=0, mode="interp")
        assert est.shape == y.shape
        assert np.allclose(est, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_differentiate_clamps_a_window_longer_than_the_samples():
    from scipy.signal import savgol_filter
    t = np.linspace(0.0, 1.0, 12)
    y = np.column_stack([np.sin(3 * t), t**4])
    yd, ydd = differentiate(y, t[1] - t[0], window=51)
    assert np.allclose(yd, savgol_filter(y, 11, 3, deriv=1, delta=t[1] - t[0], axis=0, mode="interp"), atol=1e-9)
    assert np.allclose(ydd, savgol_filter(y, 11, 3, deriv=2, delta=t[1] - t[0], axis=0, mode="interp"), atol=1e-7)
