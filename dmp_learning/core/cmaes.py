"""CMA-ES: the (mu/mu_w, lambda) evolution strategy with rank-one and rank-mu covariance updates and cumulative
step-size adaptation, as a black-box updater of the learner.

Source: N. Hansen, "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772 (2016): sampling, selection
and recombination, cumulative step-size adaptation and the rank-one + rank-mu covariance update as its
Appendix A summarises them, with the default strategy parameters of its Table 1.  Symbols below are the
tutorial's.

The search space is the learner's parameters ``A`` (r x P) flattened row by row, ``x = vec(A)`` of
dimension ``n = r P``; the search distribution is ``N(m, sigma^2 C)`` with ``m = vec(A)``, and the noise
``eps_k = x_k - m`` the learner executes is ``sigma y_k`` with ``y_k ~ N(0, C)``.  At the start
``sigma^2 = variance`` and ``C = I``: the same initial exploration as PI2's ``variance * I``.

Strategy parameters (Table 1), with lambda = K the rollouts of the update (not the tutorial's default
population size ``4 + floor(3 ln n)``: the learner's ``n_rollouts`` sets it, as for PI2):

- ``mu = floor(lambda / 2)``, weights ``w_i`` proportional to ``ln((lambda + 1) / 2) - ln i`` for the mu best
  rollouts, summing to one, zero for the others (the tutorial's negative weights of active CMA are not used:
  this is the classic (mu/mu_w, lambda)-CMA-ES), ``mu_eff = 1 / sum w_i^2``;
- ``c_m = 1``;
- ``c_sigma = (mu_eff + 2) / (n + mu_eff + 5)``, ``d_sigma = 1 + 2 max(0, sqrt((mu_eff - 1) / (n + 1)) - 1)
  + c_sigma``;
- ``c_c = (4 + mu_eff / n) / (n + 4 + 2 mu_eff / n)``;
- ``c_1 = alpha_cov / ((n + 1.3)^2 + mu_eff)``, ``c_mu = min(1 - c_1, alpha_cov (mu_eff - 2 + 1 / mu_eff) /
  ((n + 2)^2 + alpha_cov mu_eff / 2))`` with ``alpha_cov = 2``;
- ``E||N(0, I)|| ~ sqrt(n) (1 - 1 / (4 n) + 1 / (21 n^2))``.

One update (generation g = the number of updates before it), the rollouts ranked by their total cost
``sum_i r_i^k``:

1. ``y_w = sum_i w_i y_(i:lambda)``; ``m <- m + c_m sigma y_w``.
2. ``p_sigma <- (1 - c_sigma) p_sigma + sqrt(c_sigma (2 - c_sigma) mu_eff) C^(-1/2) y_w``.
3. ``h_sigma = 1`` if ``||p_sigma|| / sqrt(1 - (1 - c_sigma)^(2 (g + 1))) < (1.4 + 2 / (n + 1)) E||N(0, I)||``,
   else 0; ``p_c <- (1 - c_c) p_c + h_sigma sqrt(c_c (2 - c_c) mu_eff) y_w``.
4. ``C <- (1 + c_1 delta(h_sigma) - c_1 - c_mu) C + c_1 p_c p_c^T + c_mu sum_i w_i y_(i:lambda) y_(i:lambda)^T``
   with ``delta(h_sigma) = (1 - h_sigma) c_c (2 - c_c)`` (the weights sum to one).
5. ``sigma <- sigma exp((c_sigma / d_sigma) (||p_sigma|| / E||N(0, I)|| - 1))``.

Beyond the tutorial, for the learner:

- **Floor** (the paper's "minimal value to the diagonal", Sec. IV, as PI2's rule 7): after every update
  and every remap, each diagonal entry of the search covariance ``sigma^2 C`` is raised to at least
  ``floor`` (default 1 % of the initial variance) by adding to the diagonal of ``C``, which keeps ``C``
  positive definite.  With ``floor = 0`` this is the tutorial's algorithm.
- **No decay.**  The step size is CMA-ES's own (rule 5): the learner's ``decay`` (gamma_e) and ``cma``
  settings are PI2's and do not apply here, nor does the eliteness ``h`` (the weights are rank-based).
- **Probabilities for CMU.**  :meth:`CmaEs.update` returns each rollout's recombination weight ``w`` (zero
  for the worse half), repeated over the N timesteps (K x N), as the weights of the excitation that
  Algorithm 1 filters (Eq. 10).
- **Remap** (a coordination change, Eq. 11, ``A_new = R A`` with R r_new x r_old): ``x_new = T x`` with
  ``T = R (x) I_P`` (Kronecker), so the distribution maps exactly: ``m <- T m``, ``C <- T C T^T`` (when CMU
  drops a row this is the marginal of the remaining directions); the evolution path ``p_c`` lives in
  ``x``'s coordinates and maps as ``T p_c``; the conjugate path ``p_sigma`` lives in the whitened
  coordinates ``C^(-1/2) y`` and maps as ``C_new^(-1/2) T C^(1/2) p_sigma`` (an isometry when R is
  orthogonal); ``sigma`` and g are kept, and the strategy parameters follow the new n.  The floor is then
  applied.
- :attr:`CmaEs.covariance` is the r diagonal blocks (P x P) of ``sigma^2 C``, the per-row covariances the
  run records; checkpoints (:meth:`CmaEs.state`) hold the whole ``C``, ``sigma``, both paths and g.

All randomness comes from one ``numpy.random.Generator`` (``z ~ N(0, I)``, ``y = B D z`` with ``C = B D^2
B^T``): the same seed gives bit-identical results.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .validation import count, finite_array, positive

ALPHA_COV = 2.0


class Constants(NamedTuple):
    """The strategy parameters of Table 1 for dimension ``n`` and population ``lam`` (module docstring)."""

    weights: np.ndarray     # (lam,) by rank, best first; zero past mu
    mu_eff: float
    c_sigma: float
    d_sigma: float
    c_c: float
    c_1: float
    c_mu: float
    chi_n: float            # E||N(0, I)||


def constants(n, lam):
    """Table 1's defaults for search dimension ``n`` and ``lam`` samples per update (module docstring)."""
    n, lam = count(n, "n"), count(lam, "lambda", low=2)
    mu = lam // 2
    raw = np.log((lam + 1) / 2.0) - np.log(np.arange(1, lam + 1))
    w = np.where(np.arange(lam) < mu, raw, 0.0)
    w = w / w.sum()
    mu_eff = 1.0 / np.sum(w**2)
    c_sigma = (mu_eff + 2.0) / (n + mu_eff + 5.0)
    d_sigma = 1.0 + 2.0 * max(0.0, np.sqrt((mu_eff - 1.0) / (n + 1.0)) - 1.0) + c_sigma
    c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n)
    c_1 = ALPHA_COV / ((n + 1.3) ** 2 + mu_eff)
    c_mu = min(1.0 - c_1, ALPHA_COV * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0) ** 2 + ALPHA_COV * mu_eff / 2.0))
    chi_n = np.sqrt(n) * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n**2))
    return Constants(w, float(mu_eff), float(c_sigma), float(d_sigma), float(c_c), float(c_1), float(c_mu),
                     float(chi_n))


@dataclass
class CmaEs:
    """CMA-ES state: the mean ``A`` (r x P), step size ``sigma``, covariance shape ``C`` (rP x rP), both paths.

    Parameters
    ----------
    mean : ndarray (r, P)
        Initial parameters (zero: the demonstration).
    variance : float
        Initial exploration variance of every parameter: ``sigma_0^2``, with ``C_0 = I``.
    floor : float, optional
        Minimum of every diagonal entry of ``sigma^2 C``; default 1 % of ``variance``; 0 switches it off.
    rng : numpy.random.Generator or int
    """

    mean: np.ndarray
    variance: float
    floor: float = None
    rng: object = 0

    def __post_init__(self):
        self.mean = finite_array(self.mean, "mean", ndim=2).copy()
        self.variance = positive(self.variance, "variance")
        self.floor = 0.01 * self.variance if self.floor is None else float(self.floor)
        if not (np.isfinite(self.floor) and self.floor >= 0):
            raise ValueError(f"floor must be a non-negative variance, got {self.floor!r}")
        if not isinstance(self.rng, np.random.Generator):
            self.rng = np.random.default_rng(self.rng)
        n = self.mean.size
        self.sigma = float(np.sqrt(self.variance))
        self.shape = np.eye(n)
        self.p_sigma = np.zeros(n)
        self.p_c = np.zeros(n)
        self.n_updates = 0
        self._decompose()

    @property
    def n(self):
        """The search dimension r P."""
        return self.mean.size

    @property
    def covariance(self):
        """The per-row covariances (r, P, P): the diagonal blocks of ``sigma^2 C``."""
        r, p = self.mean.shape
        blocks = np.einsum("ipiq->ipq", self.shape.reshape(r, p, r, p))
        return self.sigma**2 * blocks

    def _decompose(self):
        """``C = B D^2 B^T`` (eigen), kept for sampling and for ``C^(-1/2)``."""
        self.shape = 0.5 * (self.shape + self.shape.T)
        d2, b = np.linalg.eigh(self.shape)
        self._b, self._d = b, np.sqrt(np.clip(d2, 1e-300, None))

    def _inv_sqrt(self):
        return (self._b / self._d) @ self._b.T

    def _sqrt(self):
        return (self._b * self._d) @ self._b.T

    def _apply_floor(self):
        diag = np.diagonal(self.shape)
        need = np.maximum(self.floor / self.sigma**2 - diag, 0.0)
        if np.any(need > 0):
            self.shape = self.shape + np.diag(need)

    def sample(self, n_rollouts):
        """``n_rollouts`` noise samples ``eps = sigma B D z`` (K x r x P), each held constant over its rollout."""
        n_rollouts = count(n_rollouts, "n_rollouts")
        z = self.rng.standard_normal((n_rollouts, self.n))
        y = z @ (self._b * self._d).T
        return (self.sigma * y).reshape((n_rollouts,) + self.mean.shape)

    def update(self, eps, costs, basis):
        """One CMA-ES generation from samples ``eps`` (K x r x P) and immediate costs (K x N).

        The rollouts are ranked by total cost (ties: the earlier sample first).  ``basis`` (N x P) only fixes
        N.  Returns the recombination weights per rollout repeated over the timesteps (K x N), which
        Algorithm 1 (CMU) reuses.
        """
        eps = finite_array(eps, "eps", shape=(None,) + self.mean.shape)
        costs = finite_array(costs, "costs", shape=(eps.shape[0], np.shape(basis)[0]))
        k = eps.shape[0]
        if k < 2:
            raise ValueError(f"eps must hold at least 2 rollouts for CMA-ES to rank, got {k}")
        c = constants(self.n, k)
        order = np.argsort(costs.sum(axis=1), kind="stable")
        w = np.empty(k)
        w[order] = c.weights                           # each rollout's weight by its rank
        y = eps.reshape(k, self.n) / self.sigma
        y_w = w @ y
        self.mean = self.mean + (self.sigma * y_w).reshape(self.mean.shape)          # c_m = 1
        self.p_sigma = ((1.0 - c.c_sigma) * self.p_sigma
                        + np.sqrt(c.c_sigma * (2.0 - c.c_sigma) * c.mu_eff) * (self._inv_sqrt() @ y_w))
        norm = float(np.linalg.norm(self.p_sigma))
        g = self.n_updates
        h_sigma = float(norm / np.sqrt(1.0 - (1.0 - c.c_sigma) ** (2 * (g + 1)))
                        < (1.4 + 2.0 / (self.n + 1.0)) * c.chi_n)
        self.p_c = (1.0 - c.c_c) * self.p_c + h_sigma * np.sqrt(c.c_c * (2.0 - c.c_c) * c.mu_eff) * y_w
        delta_h = (1.0 - h_sigma) * c.c_c * (2.0 - c.c_c)
        rank_mu = np.einsum("k,kp,kq->pq", w, y, y)
        self.shape = ((1.0 + c.c_1 * delta_h - c.c_1 - c.c_mu * w.sum()) * self.shape
                      + c.c_1 * np.outer(self.p_c, self.p_c) + c.c_mu * rank_mu)
        self.sigma = float(self.sigma * np.exp((c.c_sigma / c.d_sigma) * (norm / c.chi_n - 1.0)))
        self._apply_floor()
        self._decompose()
        self.n_updates += 1
        return np.repeat(w[:, None], costs.shape[1], axis=1)

    def remap(self, mix):
        """Map the distribution through ``A_new = mix A`` (Eq. 11; mix r_new x r_old), as the module docstring
        says: mean, ``C`` and ``p_c`` exactly, ``p_sigma`` through the whitening of the old and new ``C``."""
        mix = finite_array(mix, "mix", shape=(None, self.mean.shape[0]))
        t = np.kron(mix, np.eye(self.mean.shape[1]))
        whitened_to_x = t @ self._sqrt()
        self.mean = mix @ self.mean
        self.shape = t @ self.shape @ t.T
        self.p_c = t @ self.p_c
        self._apply_floor()
        self._decompose()
        self.p_sigma = self._inv_sqrt() @ (whitened_to_x @ self.p_sigma)

    def state(self):
        """Everything needed to resume: arrays, ``sigma``, g and the generator's state."""
        return {"mean": self.mean.copy(), "covariance": self.covariance, "shape": self.shape.copy(),
                "p_sigma": self.p_sigma.copy(), "p_c": self.p_c.copy(), "sigma": self.sigma,
                "n_updates": self.n_updates, "rng": self.rng.bit_generator.state}

    def restore(self, state):
        mean = np.array(state["mean"], dtype=float)
        n = mean.size
        shape = finite_array(state["shape"], "shape", shape=(n, n))
        self.mean = mean
        self.shape = np.array(shape, dtype=float)
        self.p_sigma = np.array(finite_array(state["p_sigma"], "p_sigma", shape=(n,)), dtype=float)
        self.p_c = np.array(finite_array(state["p_c"], "p_c", shape=(n,)), dtype=float)
        self.sigma = positive(state["sigma"], "sigma")
        self.n_updates = int(state["n_updates"])
        self.rng.bit_generator.state = state["rng"]
        self._decompose()
