"""PIBB: reward-weighted averaging over whole rollouts, the black-box simplification of PI2.

Sources:

- F. Stulp, O. Sigaud, "Policy improvement methods: between black-box optimization and episodic
  reinforcement learning", 2012 (HAL hal-00738463), and "Robot skill learning: from reinforcement learning to
  evolution strategies", Paladyn, Journal of Behavioral Robotics 4(1), 2013: PIBB (PI2 without its
  per-timestep machinery) and its covariance adaptation, beside PI2-CMA (Stulp & Sigaud, ICML 2012).
- dmpbbo (F. Stulp's library for black-box optimisation of DMPs): the same weighting, called ``PI-BB`` there,
  with eliteness 10 by default.

PI2 (:mod:`dmp_learning.core.pi2`) weights rollouts per timestep by their cost-to-go, projects each sample on
the basis and averages the projections over time.  PIBB drops all three: each rollout is one point, scored by
its *total* cost, and the new mean is the weighted average of the points.  With K noise samples ``eps_k``
(r x P, added to the mean ``A``) and immediate costs ``r_i^k`` (K x N), one update is:

1. Total cost ``J^k = sum_i r_i^k`` (PI2's cost-to-go at step 0).
2. Probabilities ``P^k = exp(-h J_hat^k) / sum_l exp(-h J_hat^l)`` with ``J_hat`` the total costs scaled to
   [0, 1] over the rollouts and the eliteness ``h = 10`` (the PI2 rule of the paper's Appendix applied to
   ``J``; dmpbbo's ``PI-BB`` weighting and its default ``h``).  Equal total costs give every rollout ``1/K``.
3. Mean: ``A <- sum_k P^k (A + eps_k) = A + sum_k P^k eps_k`` -- the basis plays no part.
4. Covariance adaptation (``cma=True``, "PIBB with CMA" in Stulp & Sigaud 2013, dmpbbo's
   ``UpdaterCovarAdaptation``): ``Sigma <- sum_k P^k eps_k eps_k^T`` per latent row, the samples taken
   about the *old* mean, as rank-mu CMA-ES does.  This is the rule PI2-CMA uses here too (:mod:`pi2`, rule 5,
   which already weights by the total cost), so PIBB and PI2 differ only in how the mean moves.
5. Decay ``Sigma <- gamma_e Sigma`` (gamma_e = 0.995) and the floor (every diagonal entry at least 1 % of the
   initial variance) exactly as for PI2, so that a comparison of the two changes one thing only.  dmpbbo's
   own decay is stronger (its ``UpdaterCovarDecay`` multiplies the covariance by 0.8**2 or 0.95**2 per
   update); the paper's gamma_e is kept here because the strategies' exploration levels were tuned with it.

For Algorithm 1 (CMU) the probabilities are returned per timestep like PI2's (K x N): every timestep gets
the same ``P^k``, so the excitation CMU weights (Eq. 10) is the weighted average of whole rollouts.
Sampling, :meth:`remap` after a coordination change, checkpoints (:meth:`state` / :meth:`restore`) and the
block-diagonal covariance (one P x P block per latent row) are PI2's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pi2 import Pi2, _floor_diagonal, cost_to_go, covariance_update, probabilities
from .validation import finite_array


def total_cost_probabilities(costs, eliteness):
    """Rules 1-2: one probability per rollout from its total cost, repeated over the N timesteps (K x N)."""
    costs = np.asarray(costs, dtype=float)
    p = probabilities(cost_to_go(costs)[:, :1], eliteness)          # (K, 1): the scaled total cost
    return np.repeat(p, costs.shape[1], axis=1)


@dataclass
class Pibb(Pi2):
    """PIBB state: the mean ``A`` (r x P) and one covariance per latent row (r x P x P).

    Takes PI2's parameters (:class:`~dmp_learning.core.pi2.Pi2`): ``variance``, ``eliteness`` (h = 10),
    ``cma`` (covariance adaptation, rule 4), ``decay`` (gamma_e = 0.995), ``floor`` (default 1 % of
    ``variance``) and ``rng``.
    """

    def update(self, eps, costs, basis):
        """One PIBB update from samples ``eps`` (K x r x P) and immediate costs (K x N).

        ``basis`` (N x P) only fixes N: the update does not project on it.  Returns the probabilities (K x N,
        equal along each row), which Algorithm 1 (CMU) reuses.
        """
        eps = finite_array(eps, "eps", shape=(None,) + self.mean.shape)
        costs = finite_array(costs, "costs", shape=(eps.shape[0], np.shape(basis)[0]))
        probs = total_cost_probabilities(costs, self.eliteness)
        weights = probs[:, 0]
        self.mean = self.mean + np.einsum("k,krp->rp", weights, eps)
        if self.cma:
            self.covariance = covariance_update(eps, weights)
        self.covariance = _floor_diagonal(self.decay * self.covariance, self.floor)
        self.n_updates += 1
        return probs
