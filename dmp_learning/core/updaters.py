"""The optimisers the learner can update its parameters with, behind one interface.

An updater holds the mean ``A`` (r x P) of the exploration distribution and answers:

``sample(K)``                 K noise samples ``eps`` (K x r x P); rollout k executes ``A + eps[k]``
``update(eps, costs, basis)`` one update from the rollouts' immediate costs (K x N) and the basis ``B``
                              (N x P); returns per-timestep rollout probabilities (K x N) for Algorithm 1 (CMU)
``remap(mix)``                map the distribution through ``A_new = mix A`` after a coordination change
                              (Eq. 11; mix is r_new x r_old, CMU drops rows)
``state()`` / ``restore(s)``  everything needed to continue bit-identically (``mean``, ``covariance``,
                              ``n_updates``, ``rng`` and whatever else the updater keeps)
``covariance``                per-latent-row covariances (r x P x P), which the run records
``n_updates``                 updates done

:data:`OPTIMIZERS` names them for :class:`~dmp_learning.core.learning.LearnConfig` (``optimizer``):

``pi2``    :class:`~dmp_learning.core.pi2.Pi2`: PI2, with ``cma`` PI2-CMA (the paper's; the default)
``pibb``   :class:`~dmp_learning.core.pibb.Pibb`: reward-weighted averaging of whole rollouts (PIBB)
``cmaes``  :class:`~dmp_learning.core.cmaes.CmaEs`: (mu/mu_w, lambda)-CMA-ES on all r P parameters
"""
from __future__ import annotations

from .cmaes import CmaEs
from .pi2 import Pi2
from .pibb import Pibb
from .validation import choice

OPTIMIZERS = ("pi2", "pibb", "cmaes")


def make_updater(optimizer, mean, variance, eliteness, cma, decay, floor, rng):
    """The updater named ``optimizer`` around the initial ``mean`` with the learner's settings.

    ``eliteness``, ``cma`` and ``decay`` are PI2's and PIBB's; CMA-ES ranks its rollouts, always adapts its
    covariance and controls its own step size, so it takes only ``variance``, ``floor`` and ``rng``.
    """
    optimizer = choice(optimizer, "optimizer", OPTIMIZERS)
    if optimizer == "cmaes":
        return CmaEs(mean, variance, floor=floor, rng=rng)
    cls = Pi2 if optimizer == "pi2" else Pibb
    return cls(mean, variance, eliteness=eliteness, cma=cma, decay=decay, floor=floor, rng=rng)
