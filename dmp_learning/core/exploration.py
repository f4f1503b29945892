"""Exploration strategies (Sec. II) composed with a coordination matrix (Sec. III), as one linear policy.

Every strategy writes the forcing term of the DMP as

    f(x_i) = Theta_r g(x_i) + K_co (Theta_0 g(x_i) + A b_i) [+ Theta_e0 g_e(x_i)],   i = 1..N_t   (Eqs. 1, 5, 7)

with ``K_co`` (d x r) the coordination matrix (the identity without coordination), ``Theta_0 = pinv(K_co)
Theta`` (r x N_f) the latent weights of the model, ``A`` (r x P) the parameters that the learner explores and
updates, starting at zero, and ``b_i`` a row of the *exploration basis* ``B`` (N_t x P).  Two fixed terms
make ``A = 0`` reproduce the model exactly under every strategy and coordination matrix:
``Theta_r = Theta - K_co Theta_0``, the part of the model's weights outside the span of ``K_co`` (zero for
an orthonormal ``K_co`` with r = d), and ``Theta_e0``, the model's own second layer (zero after a fit,
non-zero for a model that a dual run learned).  Exploration and learning stay in the span of ``K_co``.

``standard``   B = W, P = N_f: noise on every weight.  Theta = Theta_r + K_co (Theta_0 + A).
``relevant``   B = W V_M, P = M: noise only along the M leading right singular vectors of W (Sec. II-A,
               Eq. 4), ``theta_e = theta + sum_s eps_s v_s``.  Theta = Theta_r + K_co (Theta_0 + A V_M^T).
``dual``       B = W_e, P = n_exc: noise only on the second layer of Eq. 5.
               Theta = Theta_r + K_co Theta_0 (the model's), Theta_e = Theta_e0 + K_co A.

The optimiser (``dmp_learning.core.pi2``) sees only ``B`` and the samples of ``A``: it knows nothing of DMPs.
Exploration happens in the r-dimensional latent space, so a coordination matrix reduces the number of
explored parameters from ``d P`` to ``r P``.  PI2's projection and time averaging are applied in that
subspace with the mapped kernels ``B`` (pi2.md, "exploration in a subspace").
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import kernels
from .dmp import Dmp
from .validation import choice, count, finite_array

STRATEGIES = ("standard", "relevant", "dual")


@dataclass
class Policy:
    """The linear parametrisation above, around a fitted :class:`~dmp_learning.core.dmp.Dmp`.

    Build it with :func:`make_policy`.  ``k_co`` and ``theta0`` change when the coordination matrix is
    updated (:meth:`reassign`); the learned parameters ``A`` live with the optimiser.
    """

    dmp: Dmp
    strategy: str
    k_co: np.ndarray          # (d, r)
    theta0: np.ndarray        # (r, n_basis)
    directions: np.ndarray    # (n_basis, M) for "relevant", else None
    basis: np.ndarray         # B, (N_t, P)
    offset: np.ndarray = None    # Theta_r (d, n_basis): the model's weights outside the span of K_co
    offset_e: np.ndarray = None  # Theta_e0 (d, n_exc): the model's second layer

    def __post_init__(self):
        if self.offset is None:
            self.offset = self.dmp.theta - self.k_co @ self.theta0
        if self.offset_e is None:
            self.offset_e = self.dmp.theta_e

    @property
    def r(self):
        return self.k_co.shape[1]

    @property
    def n_params(self):
        """P, the number of explored parameters per latent DoF."""
        return self.basis.shape[1]

    def zero_parameters(self):
        """The initial ``A`` (r x P): zero, i.e. the demonstration's policy."""
        return np.zeros((self.r, self.n_params))

    def check_parameters(self, a, name="parameters"):
        a = np.asarray(a, dtype=float)
        if a.shape[-2:] != (self.r, self.n_params):
            raise ValueError(f"{name} must have shape (K, {self.r}, {self.n_params}) or ({self.r}, "
                             f"{self.n_params}) for strategy {self.strategy!r} with r = {self.r}, got {a.shape}")
        return a

    def weights(self, a):
        """Full-space DMP weights ``(theta, theta_e)`` for parameters ``a`` of shape (..., r, P).

        ``theta`` has shape (..., d, n_basis); ``theta_e`` has shape (..., d, n_exc) for ``dual`` and is
        ``None`` otherwise.  These are what a trajectory generator needs to execute a rollout.
        """
        a = self.check_parameters(a)
        if self.strategy == "standard":
            return self.offset + self.k_co @ (self.theta0 + a), None
        if self.strategy == "relevant":
            return self.offset + self.k_co @ (self.theta0 + a @ self.directions.T), None
        theta = np.broadcast_to(self.offset + self.k_co @ self.theta0,
                                a.shape[:-2] + (self.dmp.n_dof, self.dmp.n_basis))
        return theta, self.offset_e + self.k_co @ a

    def rollout(self, a):
        """Positions, velocities, accelerations (each (..., N, d)) of the DMP for parameters ``a``."""
        theta, theta_e = self.weights(a)
        return self.dmp.rollout(theta, theta_e)

    def forcing(self, a):
        """The excitation function ``f`` (..., N, d) of parameters ``a`` (the input of Eq. 10)."""
        theta, theta_e = self.weights(a)
        return self.dmp.forcing(theta, theta_e)

    def reassign(self, k_co_new):
        """Change the coordination matrix keeping ``K_co Theta`` as close as possible (Eq. 11).

        The fixed terms ``Theta_r`` and ``Theta_e0`` of the model are not touched.

        Returns ``R = pinv(K_new) K_old`` (r_new x r_old): the caller maps the learned parameters and their
        covariance with it (``A_new = R A``).
        """
        k_new = finite_array(k_co_new, "k_co", shape=(self.dmp.n_dof, None))
        mix = np.linalg.pinv(k_new) @ self.k_co
        self.theta0 = mix @ self.theta0
        self.k_co = k_new
        return mix

    def to_dmp(self, a):
        """A standalone DMP whose weights are those of parameters ``a`` (r x P)."""
        theta, theta_e = self.weights(a)
        meta = dict(self.dmp.metadata, strategy=self.strategy, r=int(self.r), k_co=self.k_co.tolist())
        out = replace(self.dmp, theta=np.array(theta), metadata=meta,
                      theta_e=self.dmp.theta_e if theta_e is None else np.array(theta_e))
        return out


def make_policy(dmp, strategy="standard", n_explore=5, k_co=None):
    """Build the exploration :class:`Policy` of ``strategy`` around a fitted DMP.

    Parameters
    ----------
    dmp : Dmp
        The fitted demonstration.
    strategy : {"standard", "relevant", "dual"}
    n_explore : int
        ``M`` leading directions for ``relevant``; the number of second-layer kernels for ``dual`` (used when
        the DMP has no excitation layer yet).  Ignored by ``standard``.
    k_co : ndarray (d, r), optional
        Coordination matrix with orthonormal columns (:mod:`dmp_learning.core.coordination`); identity if omitted.
        ``Theta_0`` is the least-squares latent fit ``pinv(K_co) Theta`` of the model; what it leaves out,
        and the model's own second layer, are kept as fixed terms, so ``A = 0`` reproduces the model.
    """
    choice(strategy, "strategy", STRATEGIES)
    d = dmp.n_dof
    if k_co is None:
        k_co = np.eye(d)
    k_co = finite_array(k_co, "k_co", ndim=2)
    if k_co.shape[0] != d or not 1 <= k_co.shape[1] <= d:
        raise ValueError(f"k_co must have shape ({d}, r) with 1 <= r <= {d} (the DMP's DoF), got {k_co.shape}")
    directions = None
    if strategy == "standard":
        basis = dmp.kernel_matrix()
    elif strategy == "relevant":
        n_explore = count(n_explore, "n_explore", high=dmp.n_basis)
        w = dmp.kernel_matrix()
        directions, _ = kernels.relevant_directions(w, n_explore)
        basis = w @ directions
    else:
        if dmp.n_exc == 0:
            dmp = dmp.with_dual_layer(count(n_explore, "n_explore"))
        basis = dmp.excitation_matrix()
    theta0 = np.linalg.pinv(k_co) @ dmp.theta
    return Policy(dmp=dmp, strategy=strategy, k_co=k_co, theta0=theta0, directions=directions, basis=basis)
