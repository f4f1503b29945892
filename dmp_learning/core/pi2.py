"""PI2 with optional covariance adaptation (PI2-CMA), as used by Colome & Torras (Appendix; refs [15]-[17], [22]).

The updater is ignorant of DMPs: it sees parameter samples ``eps`` (K x r x P, noise added to the mean ``A``),
the per-timestep immediate costs of the rollouts (K x N), and the basis ``B`` (N x P) that maps parameters to
the policy's output at each timestep (the kernel activations).  The rules, written out in
``shared/reference/pi2.md``:

1. cost-to-go ``S_i^k = sum_{j >= i} r_j^k``;
2. per-timestep min-max normalisation and ``P_i^k = exp(-h S_hat_i^k) / sum_k exp(-h S_hat_i^k)``, with the
   *eliteness* ``h = 10``.  The seed writes ``exp(-S_hat / lambda)`` with lambda = 10, which read literally
   gives almost uniform weights (``exp(-0.1)`` for the worst rollout); the standard PI2 code multiplies by
   ``h = 10``.  This module uses the standard form: ``eliteness`` is ``h = 1 / lambda``.  A timestep where
   every rollout has the same cost-to-go gives ``1/K`` to each;
3. per-timestep projected noise ``delta_i = sum_k P_i^k g_i g_i^T eps_k / (g_i^T g_i)`` (R = I: no control
   cost term; the costs of the tasks here carry their own acceleration penalty instead);
4. time averaging weighted by the remaining steps and the kernel activation,
   ``[delta]_j = sum_i (N - i) psi_ij [delta_i]_j / sum_i (N - i) psi_ij``, with ``psi_ij = |B_ij|``, the
   magnitude of kernel j's contribution at step i (the normalised kernel times x for the standard strategy);
5. PI2-CMA: ``Sigma_new = sum_k P^k eps_k eps_k^T`` with the probabilities of the *total* cost (step 0),
   as in PI2-CMAES, for each latent DoF (row) separately; then the decay ``Sigma <- gamma_e Sigma``
   (applied to the fixed covariance when adaptation is off) and a floor on the diagonal,
   ``Sigma_jj >= floor``, which keeps the matrix positive definite and exploration alive (Sec. II).

Exploration noise is drawn once per rollout and held constant over it.  No importance sampling (reuse of
earlier rollouts) is done.  All randomness comes from one ``numpy.random.Generator``: the same seed gives
bit-identical results.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validation import count, finite_array, positive

ELITENESS = 10.0
DECAY = 0.995


def cost_to_go(costs):
    """``S_i^k = sum_{j >= i} r_j^k`` for immediate costs of shape (K, N)."""
    costs = np.asarray(costs, dtype=float)
    return np.flip(np.cumsum(np.flip(costs, axis=-1), axis=-1), axis=-1)


def probabilities(costs_to_go, eliteness=ELITENESS):
    """Rollout probabilities per timestep (seed's Appendix), shape (K, N); each column sums to one.

    Parameters
    ----------
    costs_to_go : ndarray, shape (K, N)
    eliteness : float
        ``h`` in ``exp(-h S_hat)``; larger values favour the best rollouts more.
    """
    s = finite_array(costs_to_go, "costs_to_go", ndim=2)
    lo, hi = s.min(axis=0), s.max(axis=0)
    span = hi - lo
    flat = span <= 1e-12 * np.maximum(np.abs(hi), 1e-300)
    s_hat = (s - lo) / np.where(flat, 1.0, span)
    e = np.exp(-eliteness * s_hat)
    p = e / e.sum(axis=0)
    p[:, flat] = 1.0 / s.shape[0]
    return p


def parameter_update(eps, probs, basis):
    """Time-averaged, activation-weighted PI2 update ``delta`` (r x P) from samples ``eps`` (K x r x P).

    Implements steps 3-4 of the module docstring without forming the N x P x P projection matrices: the
    projection of ``eps_k`` on ``b_i`` is the scalar ``(b_i . eps_k) / |b_i|^2`` times ``b_i``.
    """
    basis = np.asarray(basis, dtype=float)
    n = basis.shape[0]
    norm2 = np.einsum("np,np->n", basis, basis)
    inv = np.divide(1.0, norm2, out=np.zeros_like(norm2), where=norm2 > 0)
    coeff = (eps @ basis.T) * inv                          # (K, r, N)
    weighted = np.einsum("kn,krn->rn", probs, coeff)       # (r, N): sum_k P_i^k (b_i . eps_k) / |b_i|^2
    psi = np.abs(basis)
    remaining = (n - np.arange(n)).astype(float)
    num = (weighted * remaining) @ (psi * basis)           # (r, P)
    den = remaining @ psi                                  # (P,)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def covariance_update(eps, weights):
    """PI2-CMA covariance ``sum_k w_k eps_k eps_k^T`` per row, shape (r, P, P)."""
    return np.einsum("k,krp,krq->rpq", weights, eps, eps)


@dataclass
class Pi2:
    """PI2 / PI2-CMA state: the mean ``A`` (r x P) and one covariance per latent row (r x P x P).

    Parameters
    ----------
    mean : ndarray (r, P)
        Initial parameters (zero: the demonstration).
    variance : float
        Initial exploration variance ``sigma^2`` of every parameter (the seed's "exploration").
    eliteness : float
        ``h`` (see module docstring), default 10.
    cma : bool
        Adapt the covariance (PI2-CMA).
    decay : float
        ``gamma_e``, multiplies the covariance after each update (default 0.995).
    floor : float, optional
        Minimum variance on the diagonal; default 1 % of ``variance``.
    rng : numpy.random.Generator or int
    """

    mean: np.ndarray
    variance: float
    eliteness: float = ELITENESS
    cma: bool = False
    decay: float = DECAY
    floor: float = None
    rng: object = 0

    def __post_init__(self):
        self.mean = finite_array(self.mean, "mean", ndim=2).copy()
        self.variance = positive(self.variance, "variance")
        self.eliteness = positive(self.eliteness, "eliteness")
        self.decay = positive(self.decay, "decay")
        if self.decay > 1:
            raise ValueError(f"decay must be in (0, 1], got {self.decay}")
        self.floor = 0.01 * self.variance if self.floor is None else float(self.floor)
        if not (np.isfinite(self.floor) and self.floor >= 0):
            raise ValueError(f"floor must be a non-negative variance, got {self.floor!r}")
        if not isinstance(self.rng, np.random.Generator):
            self.rng = np.random.default_rng(self.rng)
        r, p = self.mean.shape
        self.covariance = np.broadcast_to(self.variance * np.eye(p), (r, p, p)).copy()
        self.n_updates = 0

    def sample(self, n_rollouts):
        """``n_rollouts`` noise samples ``eps`` (K x r x P), each held constant over its rollout."""
        n_rollouts = count(n_rollouts, "n_rollouts")
        z = self.rng.standard_normal((n_rollouts,) + self.mean.shape)
        return np.einsum("rpq,krq->krp", _sqrt_psd(self.covariance), z)

    def update(self, eps, costs, basis):
        """One PI2 update from samples ``eps`` (K x r x P) and immediate costs (K x N).

        Returns the per-timestep probabilities (K x N), which Algorithm 1 (CMU) reuses.
        """
        eps = finite_array(eps, "eps", shape=(None,) + self.mean.shape)
        costs = finite_array(costs, "costs", shape=(eps.shape[0], np.shape(basis)[0]))
        probs = probabilities(cost_to_go(costs), self.eliteness)
        self.mean = self.mean + parameter_update(eps, probs, basis)
        if self.cma:
            self.covariance = covariance_update(eps, probs[:, 0])
        self.covariance = _floor_diagonal(self.decay * self.covariance, self.floor)
        self.n_updates += 1
        return probs

    def remap(self, mix):
        """Map mean and covariance through ``A_new = mix A`` after a coordination-matrix update (Eq. 11).

        Latent rows explore independently, so row j of the new space gets covariance
        ``sum_l mix_jl^2 Sigma_l``; the floor is re-applied.
        """
        mix = np.asarray(mix, dtype=float)
        self.mean = mix @ self.mean
        self.covariance = _floor_diagonal(np.einsum("jl,lpq->jpq", mix**2, self.covariance), self.floor)

    def state(self):
        """Everything needed to resume: arrays and the generator's state (JSON-able except arrays)."""
        return {"mean": self.mean.copy(), "covariance": self.covariance.copy(), "n_updates": self.n_updates,
                "rng": self.rng.bit_generator.state}

    def restore(self, state):
        self.mean = np.array(state["mean"], dtype=float)
        self.covariance = np.array(state["covariance"], dtype=float)
        self.n_updates = int(state["n_updates"])
        self.rng.bit_generator.state = state["rng"]


def _floor_diagonal(cov, floor):
    """Raise every diagonal entry of a stack of covariances to at least ``floor`` (stays PSD)."""
    diag = np.einsum("rpp->rp", cov)          # a writeable view of the diagonals
    diag[...] = np.maximum(diag, floor)
    return cov


def _sqrt_psd(cov):
    """A square root ``L`` with ``L L^T = cov`` for each matrix of a stack (Cholesky, else eigen)."""
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(cov)
        return v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]
