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

A strategy is a small class (:class:`Strategy`): its basis ``B`` and what ``A`` adds to the latent weights of
each layer, ``Theta = Theta_r + K_co (Theta_0 + Delta(A))`` and ``Theta_e = Theta_e0 + K_co Delta_e(A)``
(:meth:`Strategy.latent_change`; a layer that ``A`` does not move keeps the model's weights).
:data:`REGISTRY` maps the names that :class:`~dmp_learning.core.learning.LearnConfig` takes to the classes:

``standard``   :class:`StandardStrategy`, B = W, P = N_f: noise on every weight.  Delta = A.
``relevant``   :class:`RelevantDirections`, B = W V_M, P = M: noise only along the M leading right singular
               vectors of W (Sec. II-A, Eq. 4), ``theta_e = theta + sum_s eps_s v_s``.  Delta = A V_M^T.
``dual``       :class:`DualLayer`, B = W_e, P = n_exc: noise only on the second layer of Eq. 5.
               Delta = 0 (the model's Theta), Delta_e = A.

The optimiser (``dmp_learning.core.pi2``) sees only ``B`` and the samples of ``A``: it knows nothing of DMPs.
Exploration happens in the r-dimensional latent space, so a coordination matrix reduces the number of
explored parameters from ``d P`` to ``r P``.  PI2's projection and time averaging are applied in that
subspace with the mapped kernels ``B`` (:class:`dmp_learning.core.pi2.Pi2`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from . import kernels
from .dmp import Dmp
from .validation import choice, count, finite_array



class Strategy(ABC):
    """One exploration strategy around one DMP: the basis ``B`` it explores and what its parameters do.

    Build it with the DMP and ``n_explore`` (what that number means is the strategy's own); afterwards
    :attr:`dmp` is the model explored (the dual strategy's has a second layer) and :attr:`basis` is ``B``.
    """

    #: The name that :data:`REGISTRY` and :class:`~dmp_learning.core.learning.LearnConfig` know it by.
    name: ClassVar[str]
    #: The explored directions V_M (n_basis, M) of :class:`RelevantDirections`; ``None`` for the others.
    directions = None

    def __init__(self, dmp: Dmp, n_explore=5):
        self.dmp = dmp
        self.basis = self._basis(dmp, n_explore)

    @abstractmethod
    def _basis(self, dmp, n_explore):
        """``B`` (N_t, P) on the model's grid; may replace :attr:`dmp` first (the dual strategy does)."""

    @property
    def n_params(self):
        """P, the number of explored parameters per latent DoF."""
        return self.basis.shape[1]

    @abstractmethod
    def latent_change(self, a):
        """``(Delta, Delta_e)``: what parameters ``a`` (..., r, P) add to the latent weights of the main layer
        (..., r, n_basis) and of the second layer (..., r, n_exc); ``None`` for a layer they do not move."""


class StandardStrategy(Strategy):
    """Noise on every weight of the main layer: ``B = W`` (Eq. 2 on the grid), P = N_f, ``Delta = A``."""

    name = "standard"

    def _basis(self, dmp, n_explore):
        return dmp.kernel_matrix()

    def latent_change(self, a):
        return a, None


class RelevantDirections(Strategy):
    """Noise along the ``M = n_explore`` leading right singular vectors ``V_M`` of ``W`` only (Sec. II-A,
    Eq. 4): ``B = W V_M``, P = M, ``Delta = A V_M^T``."""

    name = "relevant"

    def _basis(self, dmp, n_explore):
        n_explore = count(n_explore, "n_explore", high=dmp.n_basis)
        w = dmp.kernel_matrix()
        self.directions, _ = kernels.relevant_directions(w, n_explore)
        return w @ self.directions

    def latent_change(self, a):
        return a @ self.directions.T, None


class DualLayer(Strategy):
    """Noise on the second kernel layer of Eq. 5 only: ``B = W_e``, P = n_exc, ``Delta_e = A``; the main
    layer keeps the model's weights.  A model without a second layer gets one of ``n_explore`` kernels."""

    name = "dual"

    def _basis(self, dmp, n_explore):
        if dmp.n_exc == 0:
            self.dmp = dmp.with_dual_layer(count(n_explore, "n_explore"))
        return self.dmp.excitation_matrix()

    def latent_change(self, a):
        return None, a


#: The strategies by name, in the order the paper presents them.
REGISTRY = {cls.name: cls for cls in (StandardStrategy, RelevantDirections, DualLayer)}
STRATEGIES = tuple(REGISTRY)


def strategy_class(name):
    """The :class:`Strategy` subclass registered as ``name``; ``ValueError`` listing the names otherwise."""
    return REGISTRY[choice(name, "strategy", tuple(REGISTRY))]


@dataclass
class Policy:
    """The linear parametrisation above, around a fitted :class:`~dmp_learning.core.dmp.Dmp`.

    Build it with :func:`make_policy`.  ``k_co`` and ``theta0`` change when the coordination matrix is
    updated (:meth:`reassign`); the learned parameters ``A`` live with the optimiser.
    """

    strategy: Strategy
    k_co: np.ndarray          # (d, r)
    theta0: np.ndarray        # (r, n_basis)
    offset: np.ndarray = None    # Theta_r (d, n_basis): the model's weights outside the span of K_co
    offset_e: np.ndarray = None  # Theta_e0 (d, n_exc): the model's second layer

    def __post_init__(self):
        if self.offset is None:
            self.offset = self.dmp.theta - self.k_co @ self.theta0
        if self.offset_e is None:
            self.offset_e = self.dmp.theta_e

    @property
    def dmp(self):
        """The model explored (with the second layer the dual strategy explores)."""
        return self.strategy.dmp

    @property
    def basis(self):
        """The exploration basis ``B`` (N_t, P) that the optimiser projects and averages with."""
        return self.strategy.basis

    @property
    def directions(self):
        """``V_M`` (n_basis, M) of the relevant-directions strategy, else ``None``."""
        return self.strategy.directions

    @property
    def r(self):
        return self.k_co.shape[1]

    @property
    def n_params(self):
        """P, the number of explored parameters per latent DoF."""
        return self.strategy.n_params

    def zero_parameters(self):
        """The initial ``A`` (r x P): zero, i.e. the demonstration's policy."""
        return np.zeros((self.r, self.n_params))

    def check_parameters(self, a, name="parameters"):
        a = np.asarray(a, dtype=float)
        if a.shape[-2:] != (self.r, self.n_params):
            raise ValueError(f"{name} must have shape (K, {self.r}, {self.n_params}) or ({self.r}, "
                             f"{self.n_params}) for strategy {self.strategy.name!r} with r = {self.r}, "
                             f"got {a.shape}")
        return a

    def weights(self, a):
        """Full-space DMP weights ``(theta, theta_e)`` for parameters ``a`` of shape (..., r, P).

        ``theta`` has shape (..., d, n_basis); ``theta_e`` has shape (..., d, n_exc) when the strategy moves
        the second layer and is ``None`` otherwise (the model's own).  These are what a trajectory generator
        needs to execute a rollout.
        """
        a = self.check_parameters(a)
        delta, delta_e = self.strategy.latent_change(a)
        if delta is None:
            theta = np.broadcast_to(self.offset + self.k_co @ self.theta0,
                                    a.shape[:-2] + (self.dmp.n_dof, self.dmp.n_basis))
        else:
            theta = self.offset + self.k_co @ (self.theta0 + delta)
        theta_e = None if delta_e is None else self.offset_e + self.k_co @ delta_e
        return theta, theta_e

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
        meta = dict(self.dmp.metadata, strategy=self.strategy.name, r=int(self.r), k_co=self.k_co.tolist())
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
        A name of :data:`REGISTRY`.
    n_explore : int
        ``M`` leading directions for ``relevant``; the number of second-layer kernels for ``dual`` (used when
        the DMP has no excitation layer yet).  Ignored by ``standard``.
    k_co : ndarray (d, r), optional
        Coordination matrix with orthonormal columns (:mod:`dmp_learning.core.coordination`); identity if omitted.
        ``Theta_0`` is the least-squares latent fit ``pinv(K_co) Theta`` of the model; what it leaves out,
        and the model's own second layer, are kept as fixed terms, so ``A = 0`` reproduces the model.
    """
    cls = strategy_class(strategy)
    d = dmp.n_dof
    if k_co is None:
        k_co = np.eye(d)
    k_co = finite_array(k_co, "k_co", ndim=2)
    if k_co.shape[0] != d or not 1 <= k_co.shape[1] <= d:
        raise ValueError(f"k_co must have shape ({d}, r) with 1 <= r <= {d} (the DMP's DoF), got {k_co.shape}")
    explorer = cls(dmp, n_explore)
    theta0 = np.linalg.pinv(k_co) @ explorer.dmp.theta
    return Policy(strategy=explorer, k_co=k_co, theta0=theta0)
