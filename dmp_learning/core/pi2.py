"""PI2 and PI2-CMA, the updater the paper learns with, with its rules written out below.

Sources:

- E. Theodorou, J. Buchli, S. Schaal, "A generalized path integral control approach to reinforcement
  learning", Journal of Machine Learning Research 11, 2010: PI2 (rules 1-4).
- F. Stulp, O. Sigaud, "Path integral policy improvement with covariance matrix adaptation", ICML 2012:
  PI2-CMA (rule 5).
- A. Colomé, C. Torras, "Dimensionality Reduction and Motion Coordination in Learning Trajectories with
  Dynamic Movement Primitives", the paper this package implements: its Appendix gives rules 1-2, Sec. IV
  the eliteness, the decay and the floor (rules 6-7).

The updater knows nothing of DMPs.  It sees K noise samples ``eps_k`` (r x P, one row per latent DoF, added
to the mean ``A``, also r x P), the immediate costs ``r_i^k`` of the rollouts at N timesteps (K x N), and
the basis ``B`` (N x P): its row ``b_i`` maps parameters to the policy's output at step i (the kernel
activations).  Each row of ``A`` has its own covariance ``Sigma`` (P x P), at first ``variance * I``.
One update, for every row alike (the probabilities are shared):

1. Cost-to-go: ``S_i^k = sum_{j >= i} r_j^k``.
2. Probabilities per timestep.  The costs-to-go are scaled to [0, 1] over the rollouts,
   ``S_hat_i^k = (S_i^k - min_k S_i^k) / (max_k S_i^k - min_k S_i^k)``, and
   ``P_i^k = exp(-h S_hat_i^k) / sum_l exp(-h S_hat_i^l)``, with the eliteness ``h = 10``.  At a timestep
   where every rollout has the same cost-to-go, each gets ``1/K``.  The paper writes
   ``exp(-S_hat / lambda)`` with lambda = 10.  Read literally, that gives almost uniform weights
   (``exp(-0.1)`` for the worst rollout).  Standard PI2 code multiplies by ``h = 10``, and so does this
   module: ``eliteness`` is ``h = 1 / lambda``.
3. Projected noise per timestep: ``delta_i = sum_k P_i^k b_i b_i^T eps_k / (b_i^T b_i)``.  This is PI2's
   ``M_i eps_k`` with R = I.  There is no control-cost term: the tasks here carry their own acceleration
   penalty.
4. Time average, weighted by the steps left and by each kernel's activation (i = 0..N-1):
   ``[delta]_j = sum_i (N - i) psi_ij [delta_i]_j / sum_i (N - i) psi_ij``, with ``psi_ij = |B_ij|``
   (for the standard strategy, the normalised kernel j times the phase x at step i).  Then
   ``A <- A + delta``.
5. Covariance adaptation (PI2-CMA, ``cma=True``): ``Sigma <- sum_k P_0^k eps_k eps_k^T``.  It uses the
   probabilities of the total cost (step 0), as PI2-CMAES does.
6. Decay: ``Sigma <- gamma_e Sigma`` after every update, with or without adaptation (gamma_e = 0.995,
   Sec. IV-A).
7. Floor: every diagonal entry of ``Sigma`` is raised to at least ``floor`` (default: 1 % of the initial
   variance).  The paper adds "a minimal value to the diagonal" so that exploration does not die out
   (Sec. IV); a lower bound does the same and keeps ``Sigma`` positive definite.

When CMU changes the coordination matrix (Eq. 11), :meth:`Pi2.remap` maps ``A`` to ``mix A`` and gives new
row j the covariance ``sum_l mix_jl^2 Sigma_l``, then applies the floor again.

Each ``eps_k`` is ``L z`` with ``L L^T = Sigma`` and ``z`` standard normal, drawn once per rollout and held
constant over it.  Earlier rollouts are not reused (no importance sampling).  All randomness comes from one
``numpy.random.Generator``: the same seed gives bit-identical results.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validation import count, finite_array, positive

ELITENESS = 10.0
DECAY = 0.995


def cost_to_go(costs):
    """Rule 1: ``S_i^k = sum_{j >= i} r_j^k`` for immediate costs of shape (K, N)."""
    costs = np.asarray(costs, dtype=float)
    return np.flip(np.cumsum(np.flip(costs, axis=-1), axis=-1), axis=-1)


def probabilities(costs_to_go, eliteness=ELITENESS):
    """Rollout probabilities per timestep (rule 2; the paper's Appendix), shape (K, N); each column sums to one.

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

    Implements rules 3-4 of the module docstring without forming the N x P x P projection matrices: the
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
    """Rule 5: the PI2-CMA covariance ``sum_k w_k eps_k eps_k^T`` per row, shape (r, P, P)."""
    return np.einsum("k,krp,krq->rpq", weights, eps, eps)


@dataclass
class Pi2:
    """PI2 / PI2-CMA state: the mean ``A`` (r x P) and one covariance per latent row (r x P x P).

    Parameters
    ----------
    mean : ndarray (r, P)
        Initial parameters (zero: the demonstration).
    variance : float
        Initial exploration variance ``sigma^2`` of every parameter (the paper's "exploration").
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
