"""Exploration strategies (Sec. II) composed with a coordination matrix (Sec. III), as one linear policy.

Every strategy writes the forcing term of the DMP, ``f(x_i) = Theta g(x_i) + Theta_e g_e(x_i)`` (Eqs. 1, 5),
through a coordination matrix ``K_co`` (d x r; the identity without coordination, Eq. 7), layer by layer:

    Theta = Theta_r + K_co (Theta_0 + Delta(A)),   Theta_e = Theta_e,r + K_co (Theta_e,0 + Delta_e(A))   (Eq. 7)

with ``Theta_0 = pinv(K_co) Theta`` and ``Theta_e,0 = pinv(K_co) Theta_e`` the latent weights of the model's
two layers (r x N_f and r x n_exc), ``A`` (r x P) the parameters that the learner explores and updates,
starting at zero, and ``Delta``, ``Delta_e`` what the strategy makes of them (zero for a layer it does not
explore: the first layer under the dual strategy, which Sec. II-B keeps at the demonstration's weights, and
the second layer under the other two, zero after a fit and non-zero for a model a dual run learned).
Exploration and learning stay in the span of ``K_co``.

What lies outside that span
    ``Theta_r`` and ``Theta_e,r``, the parts of the model's layers outside span(K_co), are set by ``off_span``
    (:data:`OFF_SPAN`; :class:`~dmp_learning.core.learning.LearnConfig` documents the choice):

    ``"project"``  Eq. 7 as the paper writes it, ``f_co = K_co Theta g``, for the whole forcing term: both
                   layers lie in span(K_co) and the fixed parts are zero, so a fixed r < d starts from the
                   model projected onto the span, and a CMU change (Eq. 11, :meth:`Policy.reassign`) loses
                   what leaves the new span.  With r = d the span is the whole space and the rounding residual
                   ``Theta - K_co Theta_0`` is kept, so ``A = 0`` reproduces the model exactly.
    ``"keep"``     ``K_co`` confines exploration only: the fixed parts are the model's weights outside the
                   span, so ``A = 0`` executes the whole model for every r, and at a CMU change whatever of
                   the current weights leaves the new span joins them (the policy is the same before and
                   after; only what is explored further changes).

A strategy is a small class (:class:`Strategy`): its basis ``B`` (N_t x P, ``b_i`` its rows) and what ``A``
adds to the latent weights of each layer, ``(Delta, Delta_e)`` (:meth:`Strategy.latent_change`; ``None``
for a layer that ``A`` does not move).  :data:`REGISTRY` maps the names that
:class:`~dmp_learning.core.learning.LearnConfig` takes to the classes:

``standard``   :class:`StandardStrategy`, B = W, P = N_f: noise on every weight.  Delta = A.
``relevant``   :class:`RelevantDirections`, B = W V_M, P = M: noise only along the M leading right singular
               vectors of W (Sec. II-A, Eq. 4), ``theta_e = theta + sum_s eps_s v_s``.  Delta = A V_M^T.
``dual``       :class:`DualLayer`, B = W_e, P = n_exc: noise only on the second layer of Eq. 5.
               Delta = None (the first layer is not learned), Delta_e = A.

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
    layer is not learned (a coordination matrix re-expresses it as ``off_span`` says, like any weights).  A model
    without a second layer gets one of ``n_explore`` kernels."""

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


#: What becomes of the model's weights outside span(K_co) (module docstring): Eq. 7 as written, or a fixed part.
OFF_SPAN = ("project", "keep")


@dataclass
class Policy:
    """The linear parametrisation above, around a fitted :class:`~dmp_learning.core.dmp.Dmp`.

    Build it with :func:`make_policy`.  ``k_co``, the latent weights and (with ``off_span="keep"``) the fixed
    parts change when the coordination matrix is updated (:meth:`reassign`); the learned parameters ``A``
    live with the optimiser.
    """

    strategy: Strategy
    k_co: np.ndarray          # (d, r)
    theta0: np.ndarray        # Theta_0 (r, n_basis): latent weights of the main layer
    theta0_e: np.ndarray      # Theta_e,0 (r, n_exc): latent weights of the second layer
    offset: np.ndarray        # Theta_r (d, n_basis): the main layer's fixed part
    offset_e: np.ndarray      # Theta_e,r (d, n_exc): the second layer's fixed part
    off_span: str = "project"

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
        """The initial ``A`` (r x P): zero, i.e. the model's policy (its projection, ``off_span="project"``)."""
        return np.zeros((self.r, self.n_params))

    def check_parameters(self, a, name="parameters"):
        a = np.asarray(a, dtype=float)
        if a.shape[-2:] != (self.r, self.n_params):
            raise ValueError(f"{name} must have shape (K, {self.r}, {self.n_params}) or ({self.r}, "
                             f"{self.n_params}) for strategy {self.strategy.name!r} with r = {self.r}, "
                             f"got {a.shape}")
        return a

    def _layers(self, a):
        """Both layers' weights ``(theta, theta_e)`` for parameters ``a`` (..., r, P), and whether ``a`` moves
        the second layer."""
        a = self.check_parameters(a)
        batch = a.shape[:-2]
        delta, delta_e = self.strategy.latent_change(a)
        layers = []
        for fixed, latent, change in ((self.offset, self.theta0, delta), (self.offset_e, self.theta0_e, delta_e)):
            if change is None:                     # a layer the strategy does not explore
                layers.append(np.broadcast_to(fixed + self.k_co @ latent, batch + fixed.shape))
            else:
                layers.append(fixed + self.k_co @ (latent + change))
        return layers[0], layers[1], delta_e is not None

    def weights(self, a):
        """Full-space DMP weights ``(theta, theta_e)`` for parameters ``a`` of shape (..., r, P).

        ``theta`` has shape (..., d, n_basis), ``theta_e`` (..., d, n_exc).  ``theta_e`` is ``None`` when the
        strategy does not move the second layer and it is exactly the model's own (always so for a model
        without a learned one): every executor runs the model's own layer for a weight set without one.
        These are what a trajectory generator needs to execute a rollout.
        """
        theta, theta_e, moved = self._layers(a)
        if not moved and np.array_equal(self.offset_e + self.k_co @ self.theta0_e, self.dmp.theta_e):
            theta_e = None
        return theta, theta_e

    def rollout(self, a):
        """Positions, velocities, accelerations (each (..., N, d)) of the DMP for parameters ``a``."""
        theta, theta_e, _ = self._layers(a)
        return self.dmp.rollout(theta, theta_e)

    def forcing(self, a):
        """The excitation function ``f`` (..., N, d) of parameters ``a`` (the input of Eq. 10)."""
        theta, theta_e, _ = self._layers(a)
        return self.dmp.forcing(theta, theta_e)

    def reassign(self, k_co_new, a=None):
        """Change the coordination matrix keeping ``K_co Theta`` as close as possible (Eq. 11).

        The latent weights of both layers become ``R Theta_0`` with ``R = pinv(K_new) K_old`` (r_new x r_old).
        With ``off_span="project"`` the fixed parts are not touched: what leaves span(K_new) is lost, as
        Eq. 11 has it.  With ``off_span="keep"`` it joins the fixed parts instead, so both layers' weights for
        the current parameters ``a`` (r_old x P, default zero; the learner passes its mean) are the same
        before and after.

        Returns ``R``: the caller maps the learned parameters and their covariance with it (``A_new = R A``).
        """
        k_new = finite_array(k_co_new, "k_co", shape=(self.dmp.n_dof, None))
        a = self.zero_parameters() if a is None else self.check_parameters(a, "a")
        mix = np.linalg.pinv(k_new) @ self.k_co
        before = self._layers(a) if self.off_span == "keep" else None
        self.theta0 = mix @ self.theta0
        self.theta0_e = mix @ self.theta0_e
        self.k_co = k_new
        if before is not None:
            after = self._layers(mix @ a)
            self.offset = self.offset + (before[0] - after[0])
            self.offset_e = self.offset_e + (before[1] - after[1])
        return mix

    def to_dmp(self, a):
        """A standalone DMP whose weights are those of parameters ``a`` (r x P)."""
        theta, theta_e, _ = self._layers(a)
        meta = dict(self.dmp.metadata, strategy=self.strategy.name, r=int(self.r), k_co=self.k_co.tolist(),
                    off_span=self.off_span)
        return replace(self.dmp, theta=np.array(theta), theta_e=np.array(theta_e), metadata=meta)


def make_policy(dmp, strategy="standard", n_explore=5, k_co=None, off_span="project"):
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
        The latent weights are the least-squares latent fit ``pinv(K_co) Theta`` of each layer of the model.
    off_span : {"project", "keep"}
        What becomes of the model's weights outside span(K_co) (module docstring): dropped (Eq. 7) or kept
        as a fixed part.
    """
    cls = strategy_class(strategy)
    off_span = choice(off_span, "off_span", OFF_SPAN)
    d = dmp.n_dof
    if k_co is None:
        k_co = np.eye(d)
    k_co = finite_array(k_co, "k_co", ndim=2)
    if k_co.shape[0] != d or not 1 <= k_co.shape[1] <= d:
        raise ValueError(f"k_co must have shape ({d}, r) with 1 <= r <= {d} (the DMP's DoF), got {k_co.shape}")
    explorer = cls(dmp, n_explore)
    theta0, theta0_e, offset, offset_e = split_layers(explorer.dmp, k_co, off_span)
    return Policy(strategy=explorer, k_co=k_co, theta0=theta0, theta0_e=theta0_e, offset=offset,
                  offset_e=offset_e, off_span=off_span)


def split_layers(model, k_co, off_span):
    """``(Theta_0, Theta_e,0, Theta_r, Theta_e,r)`` of ``model``'s two layers for ``k_co`` (module docstring):
    the latent weights ``pinv(K_co) Theta`` and the fixed parts that ``off_span`` gives."""
    pinv = np.linalg.pinv(k_co)
    whole = np.linalg.matrix_rank(k_co) == k_co.shape[0]   # span(K_co) is the whole space: residual is rounding
    latents, fixed = [], []
    for weights in (model.theta, model.theta_e):
        latent = pinv @ weights
        residual = weights - k_co @ latent
        latents.append(latent)
        fixed.append(residual if off_span == "keep" or whole else np.zeros_like(residual))
    return latents[0], latents[1], fixed[0], fixed[1]
