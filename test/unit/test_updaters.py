"""The learner's optimisers behind one interface (dmp_learning.core.updaters): PI2, PIBB and CMA-ES.

CMA-ES is checked against the behaviour Hansen's tutorial (arXiv:1604.00772) describes and against a literal
transcription of its Appendix A written here, in the tutorial's own terms (samples x, not the learner's noise).
"""
import math

import numpy as np
import pytest

from dmp_learning.core import pibb
from dmp_learning.core.cmaes import CmaEs
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.core.pi2 import Pi2
from dmp_learning.core.pibb import Pibb
from dmp_learning.core.updaters import OPTIMIZERS, make_updater
from dmp_learning.runtime.checkpoint import load_checkpoint, save_checkpoint
from dmp_learning.runtime.run import DmpExecutor, LearningRun, learn
from samples import ViaCosts, three_joint_dmp

BASIS_1 = np.ones((1, 4))          # one timestep: the costs are each rollout's total


def one_step(values):
    """Costs of shape (K, 1) from a total per rollout."""
    return np.asarray(values, dtype=float)[:, None]


def quadratic_costs(params, target, n=20):
    costs = np.zeros(np.shape(params)[:-2] + (n,))
    costs[..., -1] = np.sum((params - target) ** 2, axis=(-1, -2))
    return costs


def kernel_basis(n=20, p=3):
    centres = np.linspace(0, n - 1, p)
    phi = np.exp(-0.5 * ((np.arange(n)[:, None] - centres) / (n / (2 * p))) ** 2)
    return phi / phi.sum(axis=1, keepdims=True)


def updater(name, mean, variance=1.0, **kw):
    args = dict(eliteness=10.0, cma=False, decay=0.995, floor=None, rng=5)
    args.update(kw)
    return make_updater(name, mean, variance, **args)


# ------------------------------------------------------------------------------------------ every updater
@pytest.mark.parametrize("name, cma", [("pi2", False), ("pi2", True), ("pibb", False), ("pibb", True),
                                       ("cmaes", False)])
def test_each_updater_lowers_the_cost_of_a_quadratic(name, cma):
    """Without covariance adaptation the exploration stays near its initial size and the mean settles at a
    distance of that order; with adaptation (CMA-ES always adapts) it closes in."""
    target = np.array([[1.0, -2.0, 0.5], [0.3, 0.0, -1.0]])
    opt = updater(name, np.zeros((2, 3)), variance=0.3, cma=cma)
    start = quadratic_costs(opt.mean, target).sum()
    for _ in range(60):
        eps = opt.sample(10)
        probs = opt.update(eps, quadratic_costs(opt.mean + eps, target), kernel_basis())
        assert probs.shape == (10, 20) and np.allclose(probs.sum(axis=0), 1.0)
    adapts = cma or name == "cmaes"
    assert quadratic_costs(opt.mean, target).sum() < (0.01 if adapts else 0.2) * start
    assert opt.n_updates == 60 and opt.covariance.shape == (2, 3, 3)


def test_the_factory_names_the_three_and_refuses_others():
    assert OPTIMIZERS == ("pi2", "pibb", "cmaes")
    kinds = {name: type(updater(name, np.zeros((1, 2)))) for name in OPTIMIZERS}
    assert kinds == {"pi2": Pi2, "pibb": Pibb, "cmaes": CmaEs}
    with pytest.raises(ValueError, match="optimizer must be one of 'pi2', 'pibb', 'cmaes'; got 'adam'"):
        updater("adam", np.zeros((1, 2)))


def test_learn_config_validates_the_optimizer_in_one_line():
    assert LearnConfig().optimizer == "pi2"                      # the paper's stays the default
    with pytest.raises(ValueError) as info:
        LearnConfig(optimizer="cma-es")
    assert "optimizer must be one of" in str(info.value) and "\n" not in str(info.value)


# ---------------------------------------------------------------------------------------------------- PIBB
def test_pibb_moves_the_mean_to_the_weighted_average_of_whole_rollouts():
    """Hand-worked: three rollouts with totals 0, 1, 2 (over two timesteps, the earlier one cheap for the worst
    rollout, so PI2's per-timestep weights would differ) get exp(0), exp(-h/2), exp(-h) over their sum."""
    opt = Pibb(np.zeros((1, 2)), variance=1.0, eliteness=2.0, decay=1.0, floor=0.0, rng=0)
    eps = np.array([[[1.0, 0.0]], [[0.0, 1.0]], [[-1.0, -1.0]]])
    costs = np.array([[0.0, 0.0], [0.0, 1.0], [-3.0, 5.0]])           # totals 0, 1, 2
    e = np.array([1.0, math.exp(-1.0), math.exp(-2.0)])
    p = e / e.sum()
    probs = opt.update(eps, costs, np.ones((2, 2)))
    assert np.allclose(probs, np.repeat(p[:, None], 2, axis=1))
    assert np.allclose(opt.mean, [[p[0] - p[2], p[1] - p[2]]])
    assert np.array_equal(opt.covariance, np.eye(2)[None])              # no adaptation, no decay, no floor


def test_pibb_covariance_adaptation_decay_and_floor():
    opt = Pibb(np.zeros((1, 2)), variance=1.0, eliteness=2.0, cma=True, decay=0.5, floor=0.1, rng=0)
    eps = np.array([[[2.0, 0.0]], [[0.0, 0.4]]])
    opt.update(eps, one_step([0.0, 1.0]), np.ones((1, 2)))
    w = np.array([1.0, math.exp(-2.0)]) / (1.0 + math.exp(-2.0))
    sigma = w[0] * np.outer([2.0, 0.0], [2.0, 0.0]) + w[1] * np.outer([0.0, 0.4], [0.0, 0.4])
    sigma = 0.5 * sigma
    sigma[1, 1] = max(sigma[1, 1], 0.1)
    assert np.allclose(opt.covariance[0], sigma)


def test_pibb_probabilities_are_those_of_the_total_cost_at_every_timestep():
    rng = np.random.default_rng(3)
    costs = rng.random((6, 9))
    p = pibb.total_cost_probabilities(costs, 10.0)
    total = costs.sum(axis=1)
    best, worst = np.argmin(total), np.argmax(total)
    assert p.shape == (6, 9) and np.allclose(p, p[:, :1]) and np.allclose(p.sum(axis=0), 1.0)
    assert p[best, 4] / p[worst, 4] == pytest.approx(math.exp(10.0))


# -------------------------------------------------------------------------------------------------- CMA-ES
class TutorialCmaEs:
    """The tutorial's Appendix A with its Table 1 defaults, written out with its symbols, one generation per
    :meth:`tell`: samples ``x_k``, mean ``m``, step size ``sigma``, ``C``, paths ``p_sigma`` and ``p_c``."""

    def __init__(self, m, sigma, lam):
        self.N = N = len(m)
        self.m, self.sigma, self.lam = np.array(m, dtype=float), float(sigma), lam
        self.C, self.p_sigma, self.p_c, self.g = np.eye(N), np.zeros(N), np.zeros(N), 0
        self.mu = lam // 2
        w_prime = [math.log((lam + 1) / 2) - math.log(i) for i in range(1, self.mu + 1)]
        self.w = [wi / sum(w_prime) for wi in w_prime]
        self.mu_eff = sum(self.w) ** 2 / sum(wi * wi for wi in self.w)
        self.c_sigma = (self.mu_eff + 2) / (N + self.mu_eff + 5)
        self.d_sigma = 1 + 2 * max(0.0, math.sqrt((self.mu_eff - 1) / (N + 1)) - 1) + self.c_sigma
        self.c_c = (4 + self.mu_eff / N) / (N + 4 + 2 * self.mu_eff / N)
        self.c_1 = 2 / ((N + 1.3) ** 2 + self.mu_eff)
        self.c_mu = min(1 - self.c_1, 2 * (self.mu_eff - 2 + 1 / self.mu_eff) / ((N + 2) ** 2 + 2 * self.mu_eff / 2))
        self.chi_N = math.sqrt(N) * (1 - 1 / (4 * N) + 1 / (21 * N * N))

    def tell(self, xs, fs):
        ranked = sorted(range(self.lam), key=lambda k: fs[k])            # best first
        ys = [(xs[k] - self.m) / self.sigma for k in ranked[: self.mu]]
        y_w = sum(wi * yi for wi, yi in zip(self.w, ys))
        self.m = self.m + 1.0 * self.sigma * y_w                           # c_m = 1
        eigenvalues, B = np.linalg.eigh(self.C)
        C_inv_half = B @ np.diag(1 / np.sqrt(eigenvalues)) @ B.T
        self.p_sigma = ((1 - self.c_sigma) * self.p_sigma
                        + math.sqrt(self.c_sigma * (2 - self.c_sigma) * self.mu_eff) * C_inv_half @ y_w)
        length = np.linalg.norm(self.p_sigma)
        h_sigma = 1.0 if (length / math.sqrt(1 - (1 - self.c_sigma) ** (2 * (self.g + 1)))
                          < (1.4 + 2 / (self.N + 1)) * self.chi_N) else 0.0
        self.p_c = (1 - self.c_c) * self.p_c + h_sigma * math.sqrt(self.c_c * (2 - self.c_c) * self.mu_eff) * y_w
        delta = (1 - h_sigma) * self.c_c * (2 - self.c_c)
        rank_mu = sum(wi * np.outer(yi, yi) for wi, yi in zip(self.w, ys))
        self.C = ((1 + self.c_1 * delta - self.c_1 - self.c_mu * sum(self.w)) * self.C
                  + self.c_1 * np.outer(self.p_c, self.p_c) + self.c_mu * rank_mu)
        self.sigma = self.sigma * math.exp(self.c_sigma / self.d_sigma * (length / self.chi_N - 1))
        self.g += 1


def ellipsoid(x, scales=(1.0, 10.0, 100.0, 1000.0, 3.0, 30.0)):
    x = np.atleast_2d(x)
    return np.sum(np.asarray(scales[: x.shape[-1]]) * x**2, axis=-1)


@pytest.mark.parametrize("lam", [10, 7])
def test_cmaes_follows_the_tutorials_equations(lam):
    """Six parameters as two latent rows of three; each generation's samples are the module's, the rest is
    the tutorial's transcription above.  Includes generations in which h_sigma stalls the rank-one update
    (a linear slope makes p_sigma long) and then resumes."""
    opt = CmaEs(np.full((2, 3), 0.5), variance=0.04, floor=0.0, rng=2)
    ref = TutorialCmaEs(np.full(6, 0.5), 0.2, lam)
    stalls = 0
    for g in range(25):
        f = (lambda x: 1000.0 * x[:, 0] + ellipsoid(x)) if g < 6 else ellipsoid
        eps = opt.sample(lam)
        xs = (opt.mean + eps).reshape(lam, 6)
        fs = f(xs)
        opt.update(eps, one_step(fs), np.ones((1, 3)))
        ref.tell(list(xs), list(fs))
        length = np.linalg.norm(ref.p_sigma) / math.sqrt(1 - (1 - ref.c_sigma) ** (2 * ref.g))
        stalls += length >= (1.4 + 2 / 7) * ref.chi_N
        np.testing.assert_allclose(opt.mean.ravel(), ref.m, rtol=1e-9, atol=1e-12)
        assert opt.sigma == pytest.approx(ref.sigma, rel=1e-9)
        np.testing.assert_allclose(opt.shape, ref.C, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(opt.p_sigma, ref.p_sigma, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(opt.p_c, ref.p_c, rtol=1e-8, atol=1e-12)
    assert 0 < stalls < 25


def test_cmaes_samples_have_the_covariance_sigma2_c_and_records_its_row_blocks():
    opt = CmaEs(np.zeros((2, 2)), variance=1.0, floor=0.0, rng=0)
    a = np.array([[2.0, 0.3, 0.0, 0.5], [0.3, 1.0, 0.2, 0.0], [0.0, 0.2, 0.5, 0.1], [0.5, 0.0, 0.1, 1.5]])
    opt.restore(dict(opt.state(), shape=a, sigma=0.5))
    eps = opt.sample(40000).reshape(40000, 4)
    np.testing.assert_allclose(np.cov(eps.T), 0.25 * a, atol=0.02)
    np.testing.assert_allclose(opt.covariance, 0.25 * np.array([a[:2, :2], a[2:, 2:]]))


def run_cma(f, m0, sigma0, generations, seed, lam=10, floor=0.0):
    opt = CmaEs(np.atleast_2d(m0).astype(float), variance=sigma0**2, floor=floor, rng=seed)
    sigmas, values = [opt.sigma], [float(f(opt.mean.reshape(1, -1))[0])]
    for _ in range(generations):
        eps = opt.sample(lam)
        opt.update(eps, one_step(f((opt.mean + eps).reshape(lam, -1))), np.ones((1, opt.mean.shape[1])))
        sigmas.append(opt.sigma)
        values.append(float(f(opt.mean.reshape(1, -1))[0]))
    return opt, np.array(sigmas), np.array(values)


@pytest.mark.parametrize("seed", [0, 1])
def test_cmaes_step_size_grows_on_a_slope_and_converges_linearly_on_the_sphere(seed):
    """The tutorial's step-size control: a step size far too small for the landscape grows (consecutive steps
    point the same way, the path is long), and on the sphere CMA-ES then converges log-linearly with C staying
    near isotropic."""
    sphere = lambda x: np.sum(x**2, axis=-1)                         # noqa: E731
    _, sigmas, _ = run_cma(lambda x: x[:, 0], np.zeros((1, 4)), 1e-3, 30, seed)
    assert sigmas[-1] > 100 * sigmas[0]
    opt, sigmas, values = run_cma(sphere, np.ones((1, 4)), 1e-4, 200, seed)
    assert sigmas.max() > 100 * sigmas[0]                           # first it learns the scale ...
    assert values[-1] < 1e-20 * values[0]                           # ... then converges
    late = np.log10(values[100:])
    slope = np.polyfit(np.arange(late.size), late, 1)[0]
    assert slope < -0.05                                            # log-linear: a steady factor per generation
    ev = np.linalg.eigvalsh(opt.shape)
    assert ev.max() / ev.min() < 5                                  # the sphere needs no shape


@pytest.mark.parametrize("seed", [0, 1])
def test_cmaes_learns_the_inverse_hessian_of_an_ellipsoid(seed):
    """On a convex quadratic, C approaches the inverse Hessian up to a scale (the tutorial's motivation for
    CMA): the Hessian's condition number 1000 disappears from H^(1/2) C H^(1/2)."""
    h = np.diag([1.0, 10.0, 100.0, 1000.0])
    opt, _, values = run_cma(lambda x: ellipsoid(x), np.ones((1, 4)), 0.5, 400, seed)
    m = np.sqrt(h) @ opt.shape @ np.sqrt(h)
    ev = np.linalg.eigvalsh(m)
    assert ev.max() / ev.min() < 10
    assert values[-1] < 1e-30 * values[0]


def test_cmaes_floor_keeps_every_variance_on_the_diagonal():
    opt, sigmas, _ = run_cma(lambda x: ellipsoid(x), np.ones((1, 4)), 1.0, 150, 0, floor=1e-3)
    diag = np.einsum("rpp->rp", opt.covariance)
    assert np.all(diag >= 1e-3 * (1 - 1e-12))
    assert np.all(np.linalg.eigvalsh(opt.shape) > 0)
    free, _, _ = run_cma(lambda x: ellipsoid(x), np.ones((1, 4)), 1.0, 150, 0)
    assert np.einsum("rpp->rp", free.covariance).min() < 1e-4      # without it the search shrinks below


# --------------------------------------------------------------------------------------- remap, state/restore
def trained(name, r=3, p=4, updates=6, **kw):
    opt = updater(name, np.zeros((r, p)), cma=True, floor=0.0, **kw)
    target = np.arange(r * p, dtype=float).reshape(r, p) / 10
    for _ in range(updates):
        eps = opt.sample(8)
        opt.update(eps, quadratic_costs(opt.mean + eps, target, n=5), kernel_basis(5, p))
    return opt


def orthogonal(k, seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(k, k)))
    return q


@pytest.mark.parametrize("name", OPTIMIZERS)
@pytest.mark.parametrize("rows", [3, 2])
def test_remap_keeps_the_mapped_mean(name, rows):
    """A rotation of the latent space (CMU keeping r) and one that drops a row (CMU lowering r): the new mean is
    mix @ the old one, the covariances are those of the new rows, and sampling and updating go on."""
    opt = trained(name)
    mix = orthogonal(3, 4)[:rows]
    before = opt.mean.copy()
    opt.remap(mix)
    np.testing.assert_allclose(opt.mean, mix @ before, atol=1e-12)
    assert opt.covariance.shape == (rows, 4, 4)
    assert np.all(np.linalg.eigvalsh(opt.covariance) > 0)
    eps = opt.sample(8)
    assert eps.shape == (8, rows, 4)
    opt.update(eps, quadratic_costs(opt.mean + eps, 0.0, n=5), kernel_basis(5, 4))


def test_cmaes_remap_maps_the_distribution_exactly_and_whitened_path_isometrically():
    opt = trained("cmaes")
    c_old, sigma, p_c, p_s = opt.shape.copy(), opt.sigma, opt.p_c.copy(), opt.p_sigma.copy()
    mix = orthogonal(3, 7)
    t = np.kron(mix, np.eye(4))
    opt.remap(mix)
    np.testing.assert_allclose(opt.shape, t @ c_old @ t.T, atol=1e-12)
    np.testing.assert_allclose(opt.p_c, t @ p_c, atol=1e-12)
    assert np.linalg.norm(opt.p_sigma) == pytest.approx(np.linalg.norm(p_s), rel=1e-9)
    assert opt.sigma == sigma
    # swapping two rows only relabels the parameters: both paths are relabelled the same way
    opt3 = trained("cmaes")
    p_c, p_s = opt3.p_c.copy(), opt3.p_sigma.copy()
    swap = np.eye(3)[[2, 0, 1]]
    opt3.remap(swap)
    order = np.kron(swap, np.eye(4)).argmax(axis=1)
    np.testing.assert_allclose(opt3.p_sigma, p_s[order], atol=1e-12)
    np.testing.assert_allclose(opt3.p_c, p_c[order], atol=1e-12)
    # dropping the last row: the marginal of the first two rows' parameters
    opt2 = trained("cmaes")
    c_old = opt2.shape.copy()
    opt2.remap(np.eye(3)[:2])
    np.testing.assert_allclose(opt2.shape, c_old[:8, :8], atol=1e-12)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_state_and_restore_continue_bit_identically(name):
    def go(opt, n):
        for _ in range(n):
            eps = opt.sample(8)
            opt.update(eps, quadratic_costs(opt.mean + eps, 1.0, n=5), kernel_basis(5, 4))
        return opt.mean.copy()

    straight = trained(name, updates=0)
    go(straight, 4)
    straight.remap(orthogonal(3, 1)[:2])
    want = go(straight, 5)
    first = trained(name, updates=0)
    go(first, 4)
    first.remap(orthogonal(3, 1)[:2])
    resumed = trained(name, r=2, updates=0, rng=999)
    resumed.restore(first.state())
    assert np.array_equal(go(resumed, 5), want)
    assert np.array_equal(resumed.covariance, straight.covariance)


# ------------------------------------------------------------------------------------------- in the learner
@pytest.fixture(scope="module")
def dmp():
    return three_joint_dmp()


ViaTask = ViaCosts


def config(optimizer, strategy="standard", coordination="none", **kw):
    base = dict(optimizer=optimizer, strategy=strategy, coordination=coordination, n_explore=4, variance=200.0,
                cma=True, n_updates=25, n_rollouts=8, seed=[3, 1])
    base.update(kw)
    return LearnConfig(**base)


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
@pytest.mark.parametrize("strategy", ["standard", "relevant", "dual"])
@pytest.mark.parametrize("coordination", ["none", 2, "cmu"])
def test_every_optimizer_learns_with_every_strategy_and_coordination(dmp, optimizer, strategy, coordination):
    learner = Learner(dmp, config(optimizer, strategy, coordination, variance=2000.0 if strategy == "dual" else 200.0,
                                  eta=3.0))
    assert learner.updater.n_updates == 0 and type(learner.updater) is type(updater(optimizer, np.zeros((1, 1))))
    records = []
    run = LearningRun(learner, ViaTask(dmp))
    run.drive(DmpExecutor(dmp), records.append)
    cost = np.array(run.noise_free_costs)
    # the weakest: PI2 with relevant directions under CMU, which drops to r = 1 (0.61 of its initial cost)
    assert cost[-1] < 0.7 * cost[0]
    for rec in records[:-1]:
        assert rec.updated and rec.covariance_diag.shape == (rec.r, learner.policy.n_params)
    if coordination == "cmu":
        assert run.dims[-1] < run.dims[0] == 3                    # CMU dropped rows and the updater followed


def step(run, executor):
    """One update of a run, as the learner node makes it (jobs out, outcomes back, then the update)."""
    jobs = run.start_update()
    run.record_many([(j.id, o) for j, o in zip(jobs, executor.execute(jobs))])
    return run.finish_update()


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_a_checkpointed_cmu_run_resumes_bit_identically(dmp, optimizer, tmp_path):
    """A run interrupted after 5 of 12 updates (CMU has lowered r by then) and resumed from its checkpoint file
    in a new learner gives the uninterrupted run's costs, dimensions and parameters exactly."""
    cfg = config(optimizer, coordination="cmu", n_updates=12, eta=3.0)
    straight = LearningRun(Learner(dmp, cfg), ViaTask(dmp), run_id="a").drive(DmpExecutor(dmp))
    first = LearningRun(Learner(dmp, cfg), ViaTask(dmp), run_id="a")
    for _ in range(5):
        step(first, DmpExecutor(dmp))
    assert first.learner.r < 3                                     # the checkpoint holds a remapped updater
    save_checkpoint(tmp_path / "checkpoint.npz", first)
    resumed = LearningRun(Learner(dmp, cfg), ViaTask(dmp), run_id="b")
    load_checkpoint(tmp_path / "checkpoint.npz", resumed)
    resumed.drive(DmpExecutor(dmp))
    assert resumed.update == straight.update == 13
    assert np.array_equal(resumed.noise_free_costs, straight.noise_free_costs)
    assert resumed.dims == straight.dims
    assert np.array_equal(resumed.learner.mean, straight.learner.mean)


def test_a_checkpoint_of_another_optimizer_is_refused(dmp, tmp_path):
    cfg = config("cmaes", n_updates=2)
    save_checkpoint(tmp_path / "c.npz", LearningRun(Learner(dmp, cfg), ViaTask(dmp)).drive(DmpExecutor(dmp)))
    with pytest.raises(ValueError, match="optimizer: the checkpoint was written by a 'cmaes' run, this run uses 'pi2'"):
        load_checkpoint(tmp_path / "c.npz", LearningRun(Learner(dmp, config("pi2")), ViaTask(dmp)))


def test_learn_runs_each_optimizer_to_its_own_result(dmp):
    costs = {name: learn(Learner(dmp, config(name, n_updates=5)), ViaTask(dmp)).cost for name in OPTIMIZERS}
    assert not np.array_equal(costs["pi2"], costs["pibb"]) and not np.array_equal(costs["pibb"], costs["cmaes"])


def test_the_learner_node_takes_the_optimizer_as_a_checked_start_parameter():
    """The node's table declares ``optimizer`` with LearnConfig's default and the same names; a bad value is
    refused in one line naming the parameter, and the parameter is read-only (a run keeps its optimiser)."""
    pytest.importorskip("rclpy")
    from dmp_learning.nodes.common import ParameterError
    from dmp_learning.nodes.learner import LearnerNode

    param = {p.name: p for p in LearnerNode.PARAMETERS}["optimizer"]
    assert param.default == LearnConfig().optimizer == "pi2" and not param.dynamic
    assert [param.validate(name) for name in OPTIMIZERS] == list(OPTIMIZERS)
    with pytest.raises(ParameterError) as info:
        param.validate("adam")
    assert str(info.value) == "optimizer must be one of 'pi2', 'pibb', 'cmaes'; got 'adam'"
