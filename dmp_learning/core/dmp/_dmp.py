"""The :class:`Dmp`: a fitted multi-DoF DMP (Colome & Torras, Eqs. 1-5), tying its parts together.

Its fields are the model (weights, start, goal, time constant, grid, gains, joint names, metadata); the
maths is in the sibling modules: the forcing term of Eqs. 2 and 5 (``_forcing_term``), the exact response of
Eq. 1 (``_response``), the least squares of Eq. 3 (``_fit``) and the model file (``_files``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from .. import kernels
from ..validation import count, finite_array, increasing_times, joint_difference, positive
from . import _files
from ._fit import demonstration_on_grid, fit_weights, forcing_target
from ._forcing_term import ForcingTerm
from ._response import ALPHA_Z, GridCache, superpose


def _same(a, b):
    """Equality of field values: arrays element by element (shape included), containers item by item."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b)


@dataclass(eq=False)
class Dmp:
    """A fitted multi-DoF DMP.  Build it with :meth:`Dmp.fit` or :meth:`Dmp.load`.

    Transformation system (Eq. 1, ``tau`` a time constant in seconds)::

        tau^2 y'' = alpha_z (beta_z (g - y) - tau y') + f(x),      f(x) = Theta g(x) [+ Theta_e g_e(x)]

    The forcing term is *not* scaled by ``g - y0`` (as in the paper's Eq. 1); a goal change moves the attractor
    only.  The system starts from the demonstrated state ``(y0, yd0)``: a recording cut mid-movement keeps its
    initial velocity (``rollout(from_rest=True)`` starts at rest instead, as a robot standing still does).

    Attributes
    ----------
    theta : ndarray, shape (d, n_basis)
        Weights of the main kernel layer (Eq. 2); row j drives joint j.
    theta_e : ndarray, shape (d, n_exc)
        Weights of the dual-layer excitation (Eq. 5); zeros after a fit, empty when ``n_exc == 0``.
    y0, goal : ndarray, shape (d,)
    yd0 : ndarray, shape (d,)
        Initial velocity of the transformation system (Eq. 1 is started from ``(y0, yd0)``): the
        demonstration's first velocity after a fit, zero for model files written before it was stored.
    tau : float
        Time constant (s); the fitted movement lasts ``tau``.
    dt : float
        Sample period of the rollout grid (s); a rollout has ``n_steps`` samples.
    """

    theta: np.ndarray
    y0: np.ndarray
    goal: np.ndarray
    tau: float
    dt: float
    n_steps: int
    theta_e: np.ndarray = None
    alpha_z: float = ALPHA_Z
    beta_z: float = None
    alpha_x: float = kernels.ALPHA_X
    overlap: float = kernels.OVERLAP
    joint_names: list = None
    metadata: dict = field(default_factory=dict)
    yd0: np.ndarray = None

    def __post_init__(self):
        self.theta = finite_array(self.theta, "theta", ndim=2)
        d = self.theta.shape[0]
        self.y0 = finite_array(self.y0, "y0", shape=(d,))
        self.goal = finite_array(self.goal, "goal", shape=(d,))
        self.yd0 = np.zeros(d) if self.yd0 is None else finite_array(self.yd0, "yd0", shape=(d,))
        self.theta_e = (np.zeros((d, 0)) if self.theta_e is None
                        else finite_array(self.theta_e, "theta_e", shape=(d, None)))
        self.tau = positive(self.tau, "tau")
        self.dt = positive(self.dt, "dt")
        self.n_steps = count(self.n_steps, "n_steps", low=2)
        self.alpha_z = positive(self.alpha_z, "alpha_z")
        self.beta_z = self.alpha_z / 4.0 if self.beta_z is None else positive(self.beta_z, "beta_z")
        self.alpha_x = positive(self.alpha_x, "alpha_x")
        self.joint_names = [f"joint{j + 1}" for j in range(d)] if self.joint_names is None \
            else [str(n) for n in self.joint_names]
        if len(self.joint_names) != d:
            raise ValueError(f"joint_names must name the {d} DoF of theta, got {len(self.joint_names)} names")
        self.forcing_term = ForcingTerm(d, self.n_basis, self.n_exc, self.alpha_x, self.overlap)

    def __eq__(self, other):
        """Every field equal: arrays by value and shape (``numpy.array_equal``), metadata item by item."""
        if not isinstance(other, Dmp):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    __hash__ = None                               # mutable: no hash, as a dataclass with eq

    # ----------------------------------------------------------------------------------------------------------
    @property
    def n_dof(self):
        return self.theta.shape[0]

    @property
    def n_basis(self):
        return self.theta.shape[1]

    @property
    def n_exc(self):
        return self.theta_e.shape[1]

    @property
    def duration(self):
        return (self.n_steps - 1) * self.dt

    def times(self, tau=None):
        """Sample times of a rollout with time constant ``tau``: the same ``dt``, ``tau / self.tau`` as long."""
        return np.arange(self._steps_for(tau)) * self.dt

    def _steps_for(self, tau):
        if tau is None or tau == self.tau:
            return self.n_steps
        return int(round((self.n_steps - 1) * positive(tau, "tau") / self.tau)) + 1

    def phase(self, tau=None):
        tau = self.tau if tau is None else tau
        return kernels.phase(self.times(tau), tau, self.alpha_x)

    def kernel_matrix(self, tau=None):
        """W of Eq. 4 on the rollout grid, shape (n_steps, n_basis)."""
        return self.forcing_term.kernel_matrix(self.phase(tau))

    def excitation_matrix(self, tau=None):
        """Second-layer kernel matrix (Eq. 5) on the rollout grid, shape (n_steps, n_exc)."""
        return self.forcing_term.excitation_matrix(self.phase(tau))

    # ----------------------------------------------------------------------------------------------------------
    @classmethod
    def fit(cls, t, y, n_basis=30, *, yd=None, ydd=None, ridge=0.0, n_exc=0, alpha_z=ALPHA_Z, beta_z=None,
            alpha_x=kernels.ALPHA_X, overlap=kernels.OVERLAP, savgol_window=None, joint_names=None, metadata=None):
        """Fit a DMP to a demonstration ``y`` (N, d) sampled at times ``t`` (N,) by least squares on Eq. 3.

        Non-uniform samples are first resampled onto a uniform grid of the same length with a cubic spline.
        ``y0`` and ``goal`` are the first and last samples, ``yd0`` the first velocity (given, or estimated
        with the others by a Savitzky-Golay differentiator of ``savgol_window`` samples), ``tau`` the
        duration.  With ``yd0`` the rollout starts in the demonstrated state, so the Eq. 3 target (computed
        from the demonstration's own velocities) is followed from its first sample even when the recording
        starts in motion.  ``n_exc > 0`` adds a zeroed dual-layer excitation (Eq. 5) of that many kernels.
        """
        demo = demonstration_on_grid(t, y, n_basis, yd=yd, ydd=ydd, ridge=ridge, n_exc=n_exc,
                                     savgol_window=savgol_window)
        d = demo.y.shape[1]
        dmp = cls(theta=np.zeros((d, demo.n_basis)), y0=demo.y[0], goal=demo.y[-1], tau=demo.tau, dt=demo.dt,
                  n_steps=demo.n, theta_e=np.zeros((d, demo.n_exc)), alpha_z=alpha_z, beta_z=beta_z,
                  alpha_x=alpha_x, overlap=overlap, joint_names=joint_names, metadata=dict(metadata or {}),
                  yd0=demo.yd[0])
        target = dmp.forcing_target(demo.y, demo.yd, demo.ydd)
        dmp.theta = fit_weights(dmp._kernels(None)[0], target, demo.ridge)
        return dmp

    def forcing_target(self, y, yd, ydd, goal=None, tau=None):
        """Eq. 3: the forcing term that makes the DMP follow ``(y, yd, ydd)`` exactly, shape (N, d).

        ``goal`` and ``tau`` default to the DMP's; another demonstration passes its own end and duration.
        """
        goal = self.goal if goal is None else goal
        tau = self.tau if tau is None else tau
        return forcing_target(y, yd, ydd, goal, tau, self.alpha_z, self.beta_z)

    # ----------------------------------------------------------------------------------------------------------
    def forcing(self, theta=None, theta_e=None, tau=None):
        """Forcing term ``Theta g(x) + Theta_e g_e(x)`` on the rollout grid, shape (..., n_steps, d)."""
        theta, theta_e = self._weights(theta, theta_e)
        return np.swapaxes(ForcingTerm.evaluate(theta, theta_e, *self._kernels(tau)), -1, -2)

    def _weights(self, theta, theta_e):
        """Validated ``(theta, theta_e)``: defaults (the model's own), shapes (single or batch), finiteness."""
        return self.forcing_term.check_weights(self.theta if theta is None else theta,
                                               self.theta_e if theta_e is None else theta_e)

    def _grids(self):
        """The kernel matrices and exact responses of this DMP's rollout grids, made on first use."""
        cache = self.__dict__.get("_grid_cache")
        if cache is None:
            cache = self.__dict__["_grid_cache"] = GridCache()
        return cache

    def _grid_key(self, tau):
        return self.tau if tau is None else float(tau)

    def _kernels(self, tau):
        """(W, W_e) on the grid of ``tau``, cached: rollouts of one DMP reuse the same kernel matrices."""
        return self._grids().kernels(self._grid_key(tau), lambda: (self.kernel_matrix(tau),
                                                                   self.excitation_matrix(tau)))

    def _responses(self, tau):
        """The stacked exact responses R of Eq. 1 on the grid of ``tau`` (``_response.response_matrix``)."""
        return self._grids().responses(self._grid_key(tau), lambda: (self.kernel_matrix(tau),
                                                                     self.excitation_matrix(tau)),
                                       self.dt, self.alpha_z, self.beta_z)

    def rollout(self, theta=None, theta_e=None, *, y0=None, goal=None, tau=None, yd0=None, from_rest=False):
        """Positions, velocities and accelerations of the DMP, each (N, d), or (K, N, d) for a batch.

        Parameters
        ----------
        theta : ndarray, shape (d, n_basis) or (K, d, n_basis), optional
            Weights to roll out (default: the fitted ``self.theta``).
        theta_e : ndarray, shape (d, n_exc) or (K, d, n_exc), optional
            Second-layer weights (default: ``self.theta_e``).
        y0, goal : ndarray (d,), optional
            New start and goal (default: the demonstration's).
        tau : float, optional
            Time constant; the motion is replayed ``tau / self.tau`` times as long on the same ``dt``.
        yd0 : ndarray (d,), optional
            Initial velocity ``dy/dt`` at ``y0`` (default: the model's ``self.yd0``, the demonstrated one).
        from_rest : bool
            Start at rest (``yd0 = 0``) whatever the model's ``yd0``: what a robot standing still executes.

        The result equals :func:`integrate` of :meth:`forcing` to rounding: it superposes the exact responses
        of Eq. 1 to each kernel, to the start and to the goal (``_response.superpose``).
        """
        y0 = self.y0 if y0 is None else finite_array(y0, "y0", shape=(self.n_dof,))
        goal = self.goal if goal is None else finite_array(goal, "goal", shape=(self.n_dof,))
        if tau is not None:
            positive(tau, "tau")
        if from_rest and yd0 is not None:
            raise ValueError("yd0 and from_rest=True contradict each other: pass one of them")
        if from_rest:
            yd0 = np.zeros(self.n_dof)
        else:
            yd0 = self.yd0 if yd0 is None else finite_array(yd0, "yd0", shape=(self.n_dof,))
        theta, theta_e = self._weights(theta, theta_e)
        return superpose(self._responses(tau), theta, theta_e, self.n_exc, y0, goal, yd0)

    def reproduction_error(self, t, y):
        """RMS error per joint between the fitted rollout and a demonstration (resampled onto the grid)."""
        from scipy.interpolate import CubicSpline

        t = increasing_times(t)
        y = finite_array(y, "y", shape=(t.size, self.n_dof))
        grid = t[0] + self.times()
        y_ref = CubicSpline(t, y, axis=0)(np.clip(grid, t[0], t[-1]))
        y_dmp, _, _ = self.rollout()
        return np.sqrt(np.mean((y_dmp - y_ref) ** 2, axis=0))

    def with_dual_layer(self, n_exc):
        """The same movement with a second kernel layer of ``n_exc`` kernels per joint (Eq. 5), zero-weighted,
        so its rollout is unchanged; ``self`` when it has that many already (``n_exc = 0``: no layer).

        The dual exploration strategy explores that layer; a model fitted without one (``fit``'s model files)
        gets it here.  Its kernels depend only on their number, so any model can take one.  A layer with
        non-zero weights (learned by a dual run) is part of the movement: replacing it by another size would
        change the rollout, so that raises ``ValueError``.
        """
        n_exc = count(n_exc, "n_exc", low=0)
        if n_exc == self.n_exc:
            return self
        if np.any(self.theta_e):
            raise ValueError(f"n_exc must be the model's own {self.n_exc} second-layer kernels per joint: its "
                             f"layer has learned weights, which a layer of {n_exc} would discard")
        return replace(self, theta_e=np.zeros((self.n_dof, n_exc)))

    def reordered(self, joint_names):
        """The same movement with its joints in the order of ``joint_names`` (e.g. a robot's).

        Every per-joint quantity is permuted consistently: the rows of ``theta`` and ``theta_e``, ``y0``,
        ``goal``, ``yd0`` and the rows of the coordination matrix ``metadata["k_co"]`` (d x r, Sec. III-B), so
        the rollout of the result is the rollout of this DMP with its columns permuted.  Returns ``self`` when
        the order is already that one.

        Raises
        ------
        ValueError
            If ``joint_names`` is not a permutation of :attr:`joint_names` (the message lists both).
        """
        names = [str(n) for n in joint_names] if not isinstance(joint_names, str) else [joint_names]
        if names == list(self.joint_names):
            return self
        if sorted(names) != sorted(self.joint_names) or len(set(names)) != len(names):
            raise ValueError(f"joint_names must be a permutation of the model's joints {list(self.joint_names)}, "
                             f"got {names} ({joint_difference(self.joint_names, names)})")
        perm = [self.joint_names.index(n) for n in names]
        metadata = dict(self.metadata)
        if "k_co" in metadata:
            k_co = np.asarray(metadata["k_co"], dtype=float)
            if k_co.ndim != 2 or k_co.shape[0] != self.n_dof:
                raise ValueError(f"metadata k_co must have one row per joint ({self.n_dof}), got shape {k_co.shape}")
            metadata["k_co"] = k_co[perm].tolist()
        return replace(self, theta=self.theta[perm], theta_e=self.theta_e[perm], y0=self.y0[perm],
                       goal=self.goal[perm], yd0=self.yd0[perm], joint_names=names, metadata=metadata)

    # ----------------------------------------------------------------------------------------------------------
    def to_dict(self):
        """The model as plain values (the file format of ``_files``)."""
        return _files.to_dict(self)

    @classmethod
    def from_dict(cls, data, source="model"):
        """A DMP from :meth:`to_dict`'s dict; ``source`` names it in error messages."""
        return _files.from_dict(cls, data, source)

    def save(self, path):
        """Write the DMP to ``path``: YAML for ``.yaml``/``.yml``, NumPy archive for ``.npz``."""
        return _files.save(self, path)

    @classmethod
    def load(cls, path):
        """Read a DMP written by :meth:`save` (YAML or npz)."""
        return _files.load(cls, path)
