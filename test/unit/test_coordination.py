import numpy as np
import pytest

from dmp_learning.core import coordination as coord
from dmp_learning.core.dmp import Dmp, minimum_jerk


def low_rank_forcing(sigmas, n=400, seed=0):
    """A (d x n) centred matrix with prescribed singular values and random orthonormal directions."""
    rng = np.random.default_rng(seed)
    d = len(sigmas)
    u, _ = np.linalg.qr(rng.normal(size=(d, d)))
    v, _ = np.linalg.qr(rng.normal(size=(n, d)))
    v = v - v.mean(axis=0)                 # centred rows
    v, _ = np.linalg.qr(v)
    return u @ np.diag(sigmas) @ v.T + rng.normal(size=(d, 1))   # plus a per-DoF mean, which PCA removes


def test_pca_orthonormal_and_reconstruction_error_is_discarded_energy():
    sig = np.array([10.0, 6.0, 3.0, 1.0, 0.5])
    f = low_rank_forcing(sig)
    for r in range(1, 6):
        k, sigma = coord.pca(f, r)
        assert k.shape == (5, r)
        assert np.allclose(k.T @ k, np.eye(r), atol=1e-12)
        assert np.allclose(sigma, sig)
        assert coord.reconstruction_error(f, k) == pytest.approx(np.sum(sig[r:] ** 2), rel=1e-9, abs=1e-12)


def test_rank_one_demonstration_is_completed_deterministically():
    # the via-point demonstration: every joint moves identically, so the centred forcing has rank 1
    f = np.tile(np.sin(np.linspace(0, 3, 200)), (10, 1))
    k, sigma = coord.pca(f, 5)
    assert np.allclose(k.T @ k, np.eye(5), atol=1e-12)
    assert np.allclose(k[:, 0], np.full(10, 1 / np.sqrt(10)))
    assert np.count_nonzero(sigma > 1e-9 * sigma[0]) == 1
    k2, _ = coord.pca(f.copy(), 5)
    assert np.array_equal(k, k2)
    # completion takes whole joints first: column 2 lies in span(u1, e1)
    e1 = np.eye(10)[:, 0]
    resid = k[:, 1] - np.outer(k[:, :1], k[:, :1]) @ k[:, 1]
    assert np.allclose(resid / np.linalg.norm(resid), (e1 - k[:, 0] * k[0, 0]) / np.linalg.norm(e1 - k[:, 0] * k[0, 0]))


def test_r_larger_than_d_is_rejected():
    with pytest.raises(ValueError, match=r"r must be an integer in \[1, 3\]"):
        coord.pca(np.random.default_rng(0).random((3, 50)), 4)


def forcing_from_latent(sigmas, k_rollouts=6, seed=1):
    f = low_rank_forcing(sigmas, seed=seed)
    rng = np.random.default_rng(seed)
    forcing = np.stack([f.T * (1 + 0.01 * rng.normal()) for _ in range(k_rollouts)])   # (K, N, d)
    probs = np.full((k_rollouts, f.shape[1]), 1.0 / k_rollouts)
    return probs, forcing, f


@pytest.mark.parametrize("eta, expect_drop", [(10.0, True), (30.0, False)])
def test_cmu_drops_a_column_exactly_when_ratio_exceeds_eta(eta, expect_drop):
    sig = np.array([20.0, 8.0, 1.0])               # sigma_1 / sigma_3 = 20
    probs, forcing, f = forcing_from_latent(sig)
    res = coord.cmu_step(probs, forcing, f, r=3, eta=eta, alpha=1.0)
    ratio = res.sigma[0] / res.sigma[2]
    assert (ratio > eta) == expect_drop == res.dropped
    assert res.r == (2 if expect_drop else 3)
    assert np.allclose(res.k_co.T @ res.k_co, np.eye(res.r), atol=1e-12)


def test_cmu_filter_and_weighting():
    probs, forcing, f = forcing_from_latent(np.array([5.0, 2.0]))
    weighted = coord.weighted_excitation(probs, forcing)
    assert np.allclose(weighted, forcing.mean(axis=0).T)
    res = coord.cmu_step(probs, forcing, np.zeros_like(f), r=2, eta=1e9, alpha=0.25)
    assert np.allclose(res.f_co, 0.25 * weighted)


def test_reassigned_weights_stay_in_retained_subspace():
    from dmp_learning.core.exploration import make_policy
    t = np.linspace(0, 1, 200)
    y, yd, ydd = minimum_jerk(np.zeros(4), np.array([1.0, 0.5, -0.5, 0.01]), t)
    dmp = Dmp.fit(t, y, n_basis=8, yd=yd, ydd=ydd)
    policy = make_policy(dmp, "standard", k_co=np.eye(4))
    before = policy.k_co @ policy.theta0
    k_new, _ = coord.pca(dmp.forcing().T, 2)
    mix = policy.reassign(k_new)
    after = policy.k_co @ policy.theta0
    assert mix.shape == (2, 4)
    # K_new Theta_new is the orthogonal projection of K Theta onto span(K_new) (Eq. 11 with orthonormal K)
    assert np.allclose(after, k_new @ k_new.T @ before)
    assert np.allclose((np.eye(4) - k_new @ k_new.T) @ after, 0, atol=1e-10)


def test_coaching_adds_the_taught_direction():
    t = np.linspace(0, 2, 400)
    y, yd, ydd = minimum_jerk(np.zeros(3), np.array([1.0, 1.0, 0.0]), t)
    dmp = Dmp.fit(t, y, n_basis=15, yd=yd, ydd=ydd)
    # joints 1 and 2 move together; joint 3 does not move at all in the first demonstration
    k_initial = coord.coordination_matrix(dmp, [(y, yd, ydd)], 1)
    assert abs(k_initial[2, 0]) < 1e-9
    # the teacher also moves joint 3 (a bump that starts and ends at rest)
    bump = np.sin(np.pi * t / 2) ** 2
    y2 = y.copy()
    y2[:, 2] = 0.3 * bump
    yd2, ydd2 = yd.copy(), ydd.copy()
    yd2[:, 2] = 0.3 * np.pi / 2 * np.sin(np.pi * t)
    ydd2[:, 2] = 0.3 * np.pi**2 / 2 * np.cos(np.pi * t)
    k_coached = coord.coordination_matrix(dmp, [(y, yd, ydd), (y2, yd2, ydd2)], 2)
    e3 = np.array([0.0, 0.0, 1.0])
    assert np.linalg.norm(k_coached.T @ e3) > 0.99          # joint 3 is now inside the explored subspace
    with pytest.raises(ValueError, match="demonstrations"):
        coord.coordination_matrix(dmp, [(y[:, :2], yd[:, :2], ydd[:, :2])], 1)


# ---------------------------------------------------------------- what lies outside span(K_co): off_span
def four_dof_dmp():
    """A 4-DoF demonstration whose forcing term has four significant directions, so r = 2 leaves some out."""
    t = np.linspace(0, 1, 201)
    y, _, _ = minimum_jerk(np.zeros(4), np.array([1.0, 0.5, -0.5, 0.01]), t)
    y = y + 0.1 * np.sin(2 * np.pi * t)[:, None] * np.array([0.0, 1.0, 0.0, -1.0]) \
        + 0.05 * np.sin(3 * np.pi * t)[:, None] ** 2 * np.array([1.0, 0.0, 1.0, 0.0])
    return Dmp.fit(t, y, n_basis=8)


class FinalPoint:
    """Acceleration penalty and a point at the last step (a via-point-like toy task)."""

    def costs(self, y, yd, ydd):
        c = 1e-6 * np.sum(ydd**2, axis=-1)
        c[..., -1] += 10 * np.sum((y[..., -1, :] - [1.1, 0.4, -0.4, 0.1]) ** 2, axis=-1)
        return c


@pytest.mark.parametrize("off_span", ["project", "keep"])
@pytest.mark.parametrize("strategy", ["standard", "relevant"])
def test_fixed_r_and_cmu_reduced_to_r_are_the_same_zero_parameter_policy(strategy, off_span):
    from dmp_learning.core.learning import LearnConfig, Learner
    dmp = four_dof_dmp()
    fixed = Learner(dmp, LearnConfig(strategy=strategy, coordination=2, off_span=off_span)).policy
    cmu = Learner(dmp, LearnConfig(strategy=strategy, coordination="cmu", off_span=off_span)).policy
    k_full = cmu.k_co.copy()
    for r in (3, 2):                                 # Algorithm 1 drops one column per update
        cmu.reassign(k_full[:, :r])
    np.testing.assert_allclose(cmu.k_co, fixed.k_co, rtol=0, atol=1e-12)
    zero = fixed.zero_parameters()
    theta_fixed, theta_cmu = fixed.weights(zero)[0], cmu.weights(zero)[0]
    np.testing.assert_allclose(theta_cmu, theta_fixed, rtol=0, atol=1e-9)
    # and what that policy is, with K_2 the two leading PCA directions of the demonstration's forcing term
    k2 = k_full[:, :2]
    want = dmp.theta if off_span == "keep" else k2 @ k2.T @ dmp.theta
    np.testing.assert_allclose(theta_fixed, want, rtol=0, atol=1e-9)
    off = np.max(np.abs(dmp.rollout(theta_fixed)[0] - dmp.rollout()[0]))
    assert off < 1e-12 if off_span == "keep" else off > 1e-3, off


@pytest.mark.parametrize("off_span", ["project", "keep"])
@pytest.mark.parametrize("strategy", ["standard", "relevant", "dual"])
def test_a_cmu_drop_loses_or_keeps_what_leaves_the_span(strategy, off_span):
    """Eq. 11 at a drop, for both layers: with project each becomes its projection onto span(K_new), with keep
    it is unchanged (here a model with a learned second layer, so both layers have something to lose)."""
    from dataclasses import replace
    from dmp_learning.core.exploration import make_policy
    dmp = four_dof_dmp()
    dmp = replace(dmp, theta_e=np.random.default_rng(5).normal(scale=40.0, size=(4, 5)))
    k_full, _ = coord.pca(dmp.forcing().T, 4)
    policy = make_policy(dmp, strategy, n_explore=5, k_co=k_full, off_span=off_span)
    a = np.random.default_rng(4).normal(scale=30.0, size=policy.zero_parameters().shape)
    before = policy.to_dmp(a)
    mix = policy.reassign(k_full[:, :2], a)
    after = policy.to_dmp(mix @ a)
    p2 = k_full[:, :2] @ k_full[:, :2].T
    for layer in ("theta", "theta_e"):
        w = getattr(before, layer)
        assert np.max(np.abs(w - p2 @ w)) > 1.0                   # the drop has something to lose in each layer
        want = w if off_span == "keep" else p2 @ w
        np.testing.assert_allclose(getattr(after, layer), want, rtol=0, atol=1e-9, err_msg=layer)


@pytest.mark.parametrize("off_span", ["project", "keep"])
def test_cmu_with_dual_layer_treats_the_fixed_first_layer_as_off_span_says(off_span):
    """cmu+dual: PI2 never moves the first layer; CMU re-expresses it like any weights (Eq. 11): with keep it
    stays the model's, with project it is the model's projected onto each update's span in turn and lies in
    the last one, as the learned second layer does."""
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.runtime.run import DmpExecutor, LearningRun
    dmp = four_dof_dmp()
    learner = Learner(dmp, LearnConfig(strategy="dual", coordination="cmu", off_span=off_span, eta=1.0, r_min=2,
                                       variance=1e4, cma=False, n_updates=4, n_rollouts=5, seed=3))
    records = []
    LearningRun(learner, FinalPoint()).drive(DmpExecutor(learner.policy.dmp), records.append)
    assert [rec.r for rec in records] == [3, 2, 2, 2, 2]        # eta = 1 drops a column at each update to r_min
    theta, theta_e = learner.weights()
    k = learner.policy.k_co
    outside = np.max(np.abs(theta_e - k @ k.T @ theta_e))
    assert np.max(np.abs(theta_e)) > 1.0
    if off_span == "keep":
        np.testing.assert_allclose(theta, dmp.theta, rtol=0, atol=1e-9)
        assert outside > 1e-3, outside                          # learned there before a drop, and kept
    else:
        want = dmp.theta
        for rec in records[:-1]:                                # the last step only rolls the policy out
            want = rec.k_co @ rec.k_co.T @ want
        np.testing.assert_allclose(theta, want, rtol=0, atol=1e-9)
        assert np.max(np.abs(theta - dmp.theta)) > 1e-3
        assert outside < 1e-9, outside
