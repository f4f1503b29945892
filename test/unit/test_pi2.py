import numpy as np
import pytest

from dmp_learning.core import pi2


def test_cost_to_go_is_reversed_cumulative_sum():
    costs = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 5.0]])
    assert np.array_equal(pi2.cost_to_go(costs), [[6, 5, 3], [5, 5, 5]])


def test_probabilities_sum_to_one_per_timestep_and_favour_low_cost():
    rng = np.random.default_rng(0)
    s = rng.random((10, 40))
    s[:, 7] = 2.0                                    # a timestep where all rollouts tie
    p = pi2.probabilities(s, eliteness=10.0)
    assert np.allclose(p.sum(axis=0), 1.0)
    assert np.allclose(p[:, 7], 0.1)
    best, worst = np.argmin(s[:, 0]), np.argmax(s[:, 0])
    # the paper's Appendix (Colome & Torras): costs-to-go scaled to [0, 1] over the rollouts, then exp(-h S_hat),
    # so the best gets exp(0) and the worst exp(-h), relative to each other
    assert p[best, 0] / p[worst, 0] == pytest.approx(np.exp(10.0))


def reference_update(eps, probs, basis):
    """PI2's update written literally, with loops and explicit projection matrices (Theodorou, Buchli & Schaal,
    "A generalized path integral control approach to reinforcement learning", JMLR 11, 2010, with R = I):
    per timestep i the probability-weighted noise projected onto the basis row g_i,
    delta_i = sum_k P_i^k (g_i g_i^T / g_i^T g_i) eps_k; then per parameter j the average over the timesteps
    weighted by the steps left and the kernel's activation, sum_i (N - i) |g_ij| [delta_i]_j / sum_i (N - i) |g_ij|.
    """
    k, r, p = eps.shape
    n = basis.shape[0]
    delta = np.zeros((r, p))
    for row in range(r):
        num, den = np.zeros(p), np.zeros(p)
        for i in range(n):
            g = basis[i]
            m = np.outer(g, g) / (g @ g)
            d_i = sum(probs[kk, i] * m @ eps[kk, row] for kk in range(k))
            w = (n - i) * np.abs(g)
            num += w * d_i
            den += w
        delta[row] = num / den
    return delta


def test_parameter_update_matches_literal_definition():
    rng = np.random.default_rng(1)
    eps = rng.normal(size=(6, 2, 4))
    basis = np.abs(rng.normal(size=(15, 4))) + 0.01
    probs = pi2.probabilities(rng.random((6, 15)))
    assert np.allclose(pi2.parameter_update(eps, probs, basis), reference_update(eps, probs, basis))


def test_parameter_update_ignores_timesteps_without_activation():
    rng = np.random.default_rng(2)
    eps = rng.normal(size=(5, 1, 3))
    basis = np.abs(rng.normal(size=(10, 3)))
    basis[0] = 0.0                                   # e.g. the dual layer at x = 1, where g_e = 0
    probs = pi2.probabilities(rng.random((5, 10)))
    out = pi2.parameter_update(eps, probs, basis)
    assert np.all(np.isfinite(out))
    # Without step 0 the remaining steps keep their weights (N - i), so the update is that of steps 1..N-1.
    assert np.allclose(out, reference_update(eps, probs[:, 1:], basis[1:]))


def quadratic_costs(params, target, n=20):
    """A terminal cost |params - target|^2 on the last of n steps (zero before)."""
    costs = np.zeros(np.shape(params)[:-2] + (n,))
    costs[..., -1] = np.sum((params - target) ** 2, axis=(-1, -2))
    return costs


def kernel_basis(n=20, p=3):
    """Normalised Gaussians over n steps: each parameter acts mostly on its own stretch of time."""
    centres = np.linspace(0, n - 1, p)
    phi = np.exp(-0.5 * ((np.arange(n)[:, None] - centres) / (n / (2 * p))) ** 2)
    return phi / phi.sum(axis=1, keepdims=True)


@pytest.mark.parametrize("cma", [False, True])
def test_pi2_lowers_the_cost_of_a_quadratic(cma):
    target = np.array([[1.0, -2.0, 0.5]])
    opt = pi2.Pi2(np.zeros((1, 3)), variance=1.0, cma=cma, rng=5)
    start = quadratic_costs(opt.mean, target).sum()
    for _ in range(60):
        eps = opt.sample(10)
        opt.update(eps, quadratic_costs(opt.mean + eps, target), kernel_basis())
    assert quadratic_costs(opt.mean, target).sum() < 0.05 * start


def test_cma_shrinks_covariance_and_floor_holds():
    target = np.zeros((1, 3))
    opt = pi2.Pi2(np.zeros((1, 3)), variance=1.0, cma=True, floor=0.05, rng=0)
    for _ in range(40):
        eps = opt.sample(10)
        opt.update(eps, quadratic_costs(opt.mean + eps, target), kernel_basis())
    diag = np.diagonal(opt.covariance, axis1=1, axis2=2)
    assert np.all(diag >= 0.05 - 1e-15)
    assert np.all(diag < 0.5)
    assert np.all(np.linalg.eigvalsh(opt.covariance) > 0)


def test_decay_without_cma():
    opt = pi2.Pi2(np.zeros((2, 3)), variance=4.0, decay=0.9, floor=0.0, rng=0)
    eps = opt.sample(5)
    opt.update(eps, np.ones((5, 8)), np.ones((8, 3)))
    assert np.allclose(opt.covariance, 0.9 * 4.0 * np.eye(3))


def test_same_seed_gives_identical_results_and_state_resumes():
    def run(opt, n):
        for _ in range(n):
            eps = opt.sample(8)
            opt.update(eps, quadratic_costs(opt.mean + eps, np.ones((2, 4))), kernel_basis(p=4))
        return opt.mean

    a = run(pi2.Pi2(np.zeros((2, 4)), 1.0, cma=True, rng=11), 10)
    b = run(pi2.Pi2(np.zeros((2, 4)), 1.0, cma=True, rng=11), 10)
    c = run(pi2.Pi2(np.zeros((2, 4)), 1.0, cma=True, rng=12), 10)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    first = pi2.Pi2(np.zeros((2, 4)), 1.0, cma=True, rng=11)
    run(first, 4)
    resumed = pi2.Pi2(np.zeros((2, 4)), 1.0, cma=True, rng=999)
    resumed.restore(first.state())
    assert np.array_equal(run(resumed, 6), a)


def test_remap_mixes_rows():
    opt = pi2.Pi2(np.arange(6.0).reshape(2, 3), 1.0, floor=0.0, rng=0)
    opt.covariance[1] *= 4
    opt.remap(np.array([[0.6, 0.8]]))
    assert np.allclose(opt.mean, [[0.6 * 0 + 0.8 * 3, 0.6 + 0.8 * 4, 1.2 + 0.8 * 5]])
    assert np.allclose(opt.covariance[0], (0.36 + 0.64 * 4) * np.eye(3))


def test_bad_arguments():
    with pytest.raises(ValueError, match="variance"):
        pi2.Pi2(np.zeros((1, 2)), variance=0)
    with pytest.raises(ValueError, match="decay"):
        pi2.Pi2(np.zeros((1, 2)), variance=1, decay=1.5)
    opt = pi2.Pi2(np.zeros((1, 2)), variance=1)
    with pytest.raises(ValueError, match="costs"):
        opt.update(opt.sample(3), np.ones((4, 5)), np.ones((5, 2)))
    with pytest.raises(ValueError, match="costs_to_go must be finite"):
        pi2.probabilities(np.array([[1.0, np.nan], [0.0, 1.0]]))
