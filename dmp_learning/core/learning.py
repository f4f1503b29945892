"""The learning loop: PI2 on a DMP policy with an exploration strategy and optional coordination / CMU.

:class:`Learner` is an ask/tell object: ``ask`` draws exploration noise, the caller executes the rollouts
anywhere (in-process here, on simulator workers over ROS in ``dmp_learning.nodes``) and turns each into
per-timestep costs with a task, and ``tell`` updates the parameters (and the coordination matrix when
``coordination == "cmu"``).  The loop around it is :class:`dmp_learning.runtime.run.LearningRun`, the same for the
node and in-process; :func:`dmp_learning.runtime.run.learn` drives it with a
:class:`~dmp_learning.runtime.executors.DmpExecutor` for a task that scores DMP rollouts.

Defaults
    :class:`LearnConfig` holds every learner default, and the ``learner`` node declares its parameters from
    it: they are those a ROS user of the node expects, the WAM circle task of Sec. IV-B (PI2-CMA with CMU,
    variance 1.0, 200 updates of 10 rollouts).  The via-point benchmark passes the paper's settings for its
    task explicitly (no CMA, variance per strategy, 100 updates).

Optimiser
    PI2 (PI2-CMA with ``cma``), the paper's, unless ``LearnConfig.optimizer`` names another updater of
    :mod:`dmp_learning.core.updaters` (``pibb``, ``cmaes``); strategies and coordination work with each.

Coordination
    ``"none"``: ``K_co = I``.  An integer ``r``: the PCA coordination matrix of the demonstration's forcing
    term (Sec. III-B; the DMP's fitted forcing ``Theta g`` stands for the demonstrated one).  ``"cmu"``: start
    from the full-rank PCA matrix (r = d) and run Algorithm 1 after every update.  An explicit matrix
    (for example from coaching, :func:`dmp_learning.core.coordination.coordination_matrix`) can be passed as
    ``k_co``.

What lies outside the span of ``K_co`` (``off_span``)
    The paper's Eq. 7 confines the forcing term to span(K_co); Eq. 11 accordingly loses, at a CMU drop, what
    leaves the new span.  ``"project"`` (the default) follows it for both: a fixed r < d starts from the
    model's weights projected onto the r leading PCA directions, and a CMU run loses the same part when it
    drops to r: at zero parameters, a CMU run reduced to r and a fixed r with that K_co are the same policy.
    ``"keep"`` uses K_co to confine exploration only: the part of the model outside the span is a fixed
    offset, so every r starts from the whole demonstrated motion, and at a CMU drop what leaves the span
    joins that offset instead of being lost.  Both layers of the forcing term are treated alike, whichever the
    strategy explores: under ``cmu`` with the dual strategy PI2 never moves the first layer, and Eq. 11
    re-expresses it like the learned second layer (projected with ``"project"``, unchanged with ``"keep"``).
    Coordinating only the explored layer was rejected: Eq. 10's PCA sees the whole forcing term, so with a
    full first layer outside the span, K_co turned at every update and each turn projected away part of what
    the second layer had learned.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from . import coordination as coord
from .exploration import OFF_SPAN, make_policy, split_layers, strategy_class
from .pi2 import DECAY, ELITENESS
from .updaters import OPTIMIZERS, make_updater
from .validation import choice, count, positive

CMU_ETA = 20.0
CMU_ALPHA = 0.5


@dataclass
class LearnConfig:
    """Settings of one learning run; the defaults are the ``learner`` node's (the circle task, Sec. IV-B)."""

    strategy: str = "standard"
    n_explore: int = 5            # relevant directions M, or second-layer kernels, per DoF
    coordination: object = "cmu"  # "none", an int r, or "cmu" (Algorithm 1)
    off_span: str = "project"     # the weights outside span(K_co): "project" (Eq. 7, lost) or "keep" (an offset)
    variance: float = 1.0         # initial exploration variance (the paper gives none for the circle task)
    eliteness: float = ELITENESS
    cma: bool = True              # PI2-CMA, as the paper uses for the circle task
    decay: float = DECAY
    floor: float = None           # minimum exploration variance; None: 1 % of the initial one
    eta: float = CMU_ETA          # CMU threshold on sigma_1 / sigma_r
    alpha: float = CMU_ALPHA      # CMU filter weight
    r_min: int = 1                # CMU never goes below this dimension
    n_updates: int = 200          # the paper's Fig. 5
    n_rollouts: int = 10
    seed: object = 0             # int or sequence of ints, as numpy.random.default_rng takes
    optimizer: str = "pi2"        # pi2 (with cma: PI2-CMA) | pibb | cmaes (dmp_learning.core.updaters)

    def __post_init__(self):
        strategy_class(self.strategy)            # a name of exploration.REGISTRY
        self.optimizer = choice(self.optimizer, "optimizer", OPTIMIZERS)
        if not (self.coordination in ("none", "cmu") or _is_int(self.coordination)):
            raise ValueError(f"coordination must be 'none', 'cmu' or an integer r, got {self.coordination!r}")
        choice(self.off_span, "off_span", OFF_SPAN)
        self.variance = positive(self.variance, "variance")
        self.n_updates = count(self.n_updates, "n_updates", low=0)
        self.n_rollouts = count(self.n_rollouts, "n_rollouts", low=2)
        self.eliteness = positive(self.eliteness, "eliteness")
        self.decay = positive(self.decay, "decay")
        if self.decay > 1:
            raise ValueError(f"decay must be in (0, 1], got {self.decay}")
        self.eta = positive(self.eta, "eta")
        if not 0 < float(self.alpha) <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha!r}")
        self.r_min = count(self.r_min, "r_min")

    def to_dict(self):
        return asdict(self)


def _is_int(value):
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


class Learner:
    """PI2 / PI2-CMA with CMU, as an ask/tell loop.

    Parameters
    ----------
    dmp : Dmp
        The fitted demonstration.
    config : LearnConfig
    k_co : ndarray (d, r), optional
        Explicit coordination matrix (e.g. from coaching); overrides an integer ``config.coordination``.
    """

    def __init__(self, dmp, config=None, k_co=None):
        self.config = config or LearnConfig()
        cfg = self.config
        d = dmp.n_dof
        demo_forcing = dmp.forcing().T                        # (d, N): Theta g of the demonstration
        self.cmu = cfg.coordination == "cmu"
        if k_co is None and cfg.coordination != "none":
            r = d if self.cmu else count(cfg.coordination, "coordination", high=d)
            k_co, _ = coord.pca(demo_forcing, r)
        self.policy = make_policy(dmp, cfg.strategy, cfg.n_explore, k_co, off_span=cfg.off_span)
        self.f_co = demo_forcing
        self.updater = make_updater(cfg.optimizer, self.policy.zero_parameters(), cfg.variance, cfg.eliteness,
                                    cfg.cma, cfg.decay, cfg.floor, np.random.default_rng(cfg.seed))
        self.last_cmu = None

    @property
    def r(self):
        return self.policy.r

    @property
    def mean(self):
        return self.updater.mean

    def ask(self, n_rollouts=None):
        """Exploration noise ``eps`` (K x r x P); rollout k executes ``mean + eps[k]``."""
        return self.updater.sample(self.config.n_rollouts if n_rollouts is None else n_rollouts)

    def tell(self, eps, costs):
        """Update from the noise ``eps`` of the last :meth:`ask` and the rollouts' immediate costs (K x N).

        Returns the updater's per-timestep rollout probabilities (K x N).
        """
        executed = self.mean + eps
        probs = self.updater.update(eps, costs, self.policy.basis)
        if self.cmu:
            res = coord.cmu_step(probs, self.policy.forcing(executed), self.f_co, self.r, self.config.eta,
                                 self.config.alpha, self.config.r_min)
            self.f_co = res.f_co
            self.updater.remap(self.policy.reassign(res.k_co, self.mean))
            self.last_cmu = res
        return probs

    def state(self):
        """Everything :meth:`restore` needs to continue this learner where it is, as a dict (copies).

        ``optimizer`` names the updater and ``updater`` holds its own state (mean, covariance, update count, the
        random generator's state, and what else it keeps: CMA-ES's paths and step size).  ``k_co`` is the
        coordination matrix, ``theta0`` / ``theta0_e`` the latent weights of the two layers and ``offset`` /
        ``offset_e`` their fixed parts outside span(K_co); ``f_co`` is the filtered excitation CMU carries from
        one update to the next (Algorithm 1).
        """
        p = self.policy
        return {"optimizer": self.config.optimizer, "updater": self.updater.state(), "k_co": p.k_co.copy(),
                "theta0": p.theta0.copy(), "theta0_e": p.theta0_e.copy(), "offset": p.offset.copy(),
                "offset_e": p.offset_e.copy(), "f_co": self.f_co.copy()}

    def restore(self, state):
        """Continue from a :meth:`state` of a learner of the same model, strategy and optimiser.

        A state without the fixed parts (``theta0_e``, ``offset``, ``offset_e``) keeps its ``theta0`` and takes
        the main layer's fixed part as :func:`make_policy` builds it for the saved K_co, and the model's own
        second layer.  ``ValueError`` (nothing changed) for a state of another model, strategy or optimiser.
        """
        mean, k_co = np.asarray(state["updater"]["mean"]), np.asarray(state["k_co"])
        if k_co.shape[0] != self.policy.k_co.shape[0] or mean.ndim != 2 or mean.shape[1] != self.mean.shape[1]:
            raise ValueError(f"the saved state belongs to a run with another model or strategy: its parameters "
                             f"have shape {mean.shape}, this run's {self.mean.shape}")
        saved = state.get("optimizer", "pi2")          # a state that names no optimiser is PI2's
        if saved != self.config.optimizer:
            raise ValueError(f"optimizer: the checkpoint was written by a {saved!r} run, this run uses "
                             f"{self.config.optimizer!r}")
        policy = self.policy
        policy.k_co = np.array(k_co)
        if "offset" in state:
            for name in ("theta0", "theta0_e", "offset", "offset_e"):
                setattr(policy, name, np.array(state[name]))
        else:
            policy.theta0 = np.array(state["theta0"])
            policy.offset = split_layers(policy.dmp, policy.k_co, policy.off_span)[2]
            policy.theta0_e = np.zeros((policy.r, policy.dmp.n_exc))
            policy.offset_e = policy.dmp.theta_e
        self.f_co = np.array(state["f_co"])
        self.updater.restore(state["updater"])

    def weights(self, parameters=None):
        """Full-space DMP weights ``(theta, theta_e)`` of ``parameters`` (default: the current mean)."""
        return self.policy.weights(self.mean if parameters is None else parameters)

    def to_dmp(self):
        """The learned policy as a standalone DMP."""
        return self.policy.to_dmp(self.mean)
