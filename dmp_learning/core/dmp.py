"""Multi-DoF Dynamic Movement Primitive (Colome & Torras, Eqs. 1-3), fitted by least squares.

Transformation system (Eq. 1 written with ``tau`` as a time constant in seconds, ``z = tau * dy/dt``)::

    tau^2 y'' = alpha_z (beta_z (g - y) - tau y') + f(x),      f(x) = Theta g(x) [+ Theta_e g_e(x)]

The forcing term is *not* scaled by ``g - y0`` (as in the seed); a goal change moves the attractor only.
The system starts from the demonstrated state ``(y0, yd0)``: a recording cut mid-movement keeps its initial
velocity (``rollout(from_rest=True)`` starts at rest instead, as a robot standing still does).

Rollout
    Given the samples ``f_n`` of the forcing term on a uniform grid of step ``h``, the system is linear and
    time-invariant in the error ``e = y - g``.  Interpolating ``f`` linearly between samples (first-order hold)
    the solution is computed *exactly* at the samples with the discretisation of
    ``scipy.signal.cont2discrete(method="foh")``, and the resulting second-order recursion is run by
    ``scipy.signal.lfilter`` along time, for every rollout and DoF at once.  There is no Python loop.
Fit
    Demonstration velocities and accelerations come from a Savitzky-Golay differentiator
    (``scipy.signal.savgol_filter``, cubic, window of ``savgol_window`` samples, by default the odd number of
    samples nearest 0.05 s and at least 5) unless given.  Eq. 3 gives the target forcing term and
    ``Theta`` solves ``min ||W Theta^T - F||^2 + ridge ||Theta||^2`` through the N_f x N_f normal equations
    (Cholesky; ``numpy.linalg.lstsq`` on the stacked system if they are ill-conditioned): memory O(N N_f),
    never an N x N matrix.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import linalg, signal
from scipy.interpolate import CubicSpline

from . import kernels
from .validation import count, finite_array, increasing_times, joint_difference, positive

ALPHA_Z = 25.0
FORMAT_VERSION = 1


def minimum_jerk(y0, goal, t):
    """Minimum-jerk trajectory from ``y0`` to ``goal`` over the times ``t`` (positions, velocities, accelerations).

    ``s = (t - t0) / T``, ``y = y0 + (goal - y0) (10 s^3 - 15 s^4 + 6 s^5)``.  Shapes ``(N, d)``.
    """
    t = increasing_times(t)
    y0 = np.atleast_1d(np.asarray(y0, dtype=float))
    goal = np.atleast_1d(np.asarray(goal, dtype=float))
    duration = t[-1] - t[0]
    s = ((t - t[0]) / duration)[:, None]
    delta = goal - y0
    y = y0 + delta * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = delta * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ydd = delta * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return y, yd, ydd


def differentiate(y, dt, window=None, order=3):
    """Velocity and acceleration of uniformly sampled positions by a Savitzky-Golay differentiator.

    Parameters
    ----------
    y : ndarray, shape (N, d)
    dt : float
        Sample period (s).
    window : int, optional
        Odd window length in samples; default: the odd number of samples nearest 0.05 s, at least
        ``order + 2`` and at most N.
    order : int
        Polynomial order of the local fit (3: exact for cubic motion).
    """
    n = y.shape[0]
    if window is None:
        window = int(round(0.05 / dt)) | 1
    window = max(int(window) | 1, (order + 2) | 1)
    if window > n:
        window = n if n % 2 else n - 1
    if window <= order:
        raise ValueError(f"y must have more than {order + 1} samples to differentiate, got {n}")
    yd = signal.savgol_filter(y, window, order, deriv=1, delta=dt, axis=0, mode="interp")
    ydd = signal.savgol_filter(y, window, order, deriv=2, delta=dt, axis=0, mode="interp")
    return yd, ydd


@lru_cache(maxsize=64)
def _foh_filter(tau, dt, alpha_z, beta_z):
    """Exact first-order-hold discretisation of ``e'' = (-az bz e - az tau e' + f) / tau^2``.

    Returns ``(phi, b_tilde, d_tilde, num, den)``: the discrete state map, the input vector, the direct term
    (equal to the hold correction Gamma_2, since C = I) and the transfer functions of ``(e, e')`` from ``f``.
    """
    a = np.array([[0.0, 1.0], [-alpha_z * beta_z / tau**2, -alpha_z / tau]])
    b = np.array([[0.0], [1.0 / tau**2]])
    phi, b_t, _, d_t, _ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method="foh")
    num, den = signal.ss2tf(phi, b_t, np.eye(2), d_t)
    return phi, b_t[:, 0], d_t[:, 0], num, den


def integrate(forcing, y0, goal, tau, dt, yd0=None, alpha_z=ALPHA_Z, beta_z=None):
    """Integrate the transformation system for a batch of forcing terms.

    Parameters
    ----------
    forcing : ndarray, shape (..., N, d)
        Samples ``f(x(t_n))`` on a uniform grid of step ``dt``.
    y0, goal, yd0 : ndarray, shape (d,) or broadcastable to (..., d)
    tau, dt : float

    Returns
    -------
    y, yd, ydd : ndarray, each of shape (..., N, d)
    """
    f = np.swapaxes(np.asarray(forcing, dtype=float), -1, -2)
    return tuple(np.swapaxes(a, -1, -2) for a in _integrate_time_last(f, y0, goal, tau, dt, yd0, alpha_z, beta_z))


def _integrate_time_last(f, y0, goal, tau, dt, yd0, alpha_z, beta_z):
    """:func:`integrate` on arrays laid out (..., d, N), time last and contiguous for ``lfilter``."""
    beta_z = alpha_z / 4.0 if beta_z is None else beta_z
    phi, b_t, d_t, num, den = _foh_filter(float(tau), float(dt), float(alpha_z), float(beta_z))
    goal = np.asarray(goal, dtype=float)
    e0 = np.broadcast_to(np.asarray(y0, dtype=float) - goal, f.shape[:-1])
    v0 = np.broadcast_to(0.0 if yd0 is None else np.asarray(yd0, dtype=float), f.shape[:-1])
    n = f.shape[-1]
    s0 = np.stack([e0, v0])                   # state (e, e') at sample 0, shape (2, ..., d)
    if n == 1:
        e, yd = s0[0][..., None].copy(), s0[1][..., None].copy()
    else:
        # One exact step of the hold-corrected state w = s - Gamma_2 f gives sample 1.
        col = (2,) + (1,) * (f.ndim - 1)      # broadcasts a 2-vector over the state axis of (2, ..., d)
        w0 = s0 - d_t.reshape(col) * f[..., 0]
        s1 = np.einsum("ij,j...->i...", phi, w0) + b_t.reshape(col) * f[..., 0] + d_t.reshape(col) * f[..., 1]
        # From there the transfer function's recursion gives every sample.  lfilter's transposed direct form
        # II state zi is chosen so that its first two outputs are exactly samples 0 and 1.
        outputs = []
        for row in range(2):
            b0, b1, _ = num[row]
            y0_, y1_, u0, u1 = s0[row], s1[row], f[..., 0], f[..., 1]
            zi = np.stack([y0_ - b0 * u0, y1_ - b0 * u1 - b1 * u0 + den[1] * y0_], axis=-1)
            outputs.append(signal.lfilter(num[row], den, f, axis=-1, zi=zi)[0])
        e, yd = outputs
    # y'' from the transformation system itself, computed in place: (f - az bz e - az tau e') / tau^2
    ydd = np.multiply(e, -alpha_z * beta_z / tau**2)
    ydd += (-alpha_z / tau) * yd
    ydd += f / tau**2
    e += goal[..., None]                      # e is our own buffer: it becomes y
    return e, yd, ydd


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

    Attributes
    ----------
    theta : ndarray, shape (d, n_basis)
        Weights of the main kernel layer (Eq. 1); row j drives joint j.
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
        self.centres, self.widths = kernels.kernel_centres_widths(self.n_basis, self.alpha_x, self.overlap)
        if self.n_exc:
            self.exc_centres, self.exc_widths = kernels.kernel_centres_widths(self.n_exc, self.alpha_x,
                                                                              self.overlap)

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
        return kernels.kernel_matrix(self.phase(tau), self.centres, self.widths)

    def excitation_matrix(self, tau=None):
        """Second-layer kernel matrix (Eq. 5) on the rollout grid, shape (n_steps, n_exc)."""
        if not self.n_exc:
            return np.zeros((self._steps_for(tau), 0))
        return kernels.excitation_basis(self.phase(tau), self.exc_centres, self.exc_widths)

    # ----------------------------------------------------------------------------------------------------------
    @classmethod
    def fit(cls, t, y, n_basis=30, *, yd=None, ydd=None, ridge=0.0, n_exc=0, alpha_z=ALPHA_Z, beta_z=None,
            alpha_x=kernels.ALPHA_X, overlap=kernels.OVERLAP, savgol_window=None, joint_names=None, metadata=None):
        """Fit a DMP to a demonstration ``y`` (N, d) sampled at times ``t`` (N,) by least squares on Eq. 3.

        Non-uniform samples are first resampled onto a uniform grid of the same length with a cubic spline.
        ``y0`` and ``goal`` are the first and last samples, ``yd0`` the first velocity (given, or estimated
        with the others), ``tau`` the duration.  With ``yd0`` the rollout starts in the demonstrated state, so
        the Eq. 3 target (computed from the demonstration's own velocities) is followed from its first sample
        even when the recording starts in motion.  ``n_exc > 0`` adds a zeroed dual-layer excitation (Eq. 5)
        of that many kernels.
        """
        t = increasing_times(t, "t")
        y = finite_array(y, "y", ndim=2)
        if y.shape[0] != t.size:
            raise ValueError(f"y must have one row per time sample: t has {t.size} samples, y has shape {y.shape}")
        n_basis = count(n_basis, "n_basis")
        n_exc = count(n_exc, "n_exc", low=0)
        if t.size < n_basis:
            raise ValueError(f"y must hold at least n_basis = {n_basis} samples to fit, got {t.size}")
        ridge = float(ridge)
        if not (np.isfinite(ridge) and ridge >= 0):
            raise ValueError(f"ridge must be a non-negative number, got {ridge!r}")
        derivs = [finite_array(v, name, shape=y.shape) if v is not None else None
                  for v, name in ((yd, "yd"), (ydd, "ydd"))]
        n = t.size
        dt = (t[-1] - t[0]) / (n - 1)
        if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
            grid = t[0] + np.arange(n) * dt
            y, derivs = (CubicSpline(t, y, axis=0)(grid),
                         [None if v is None else CubicSpline(t, v, axis=0)(grid) for v in derivs])
        yd, ydd = derivs
        if yd is None or ydd is None:
            yd_est, ydd_est = differentiate(y, dt, savgol_window)
            yd = yd_est if yd is None else yd
            ydd = ydd_est if ydd is None else ydd
        tau = (n - 1) * dt
        dmp = cls(theta=np.zeros((y.shape[1], n_basis)), y0=y[0], goal=y[-1], tau=tau, dt=dt, n_steps=n,
                  theta_e=np.zeros((y.shape[1], n_exc)), alpha_z=alpha_z, beta_z=beta_z, alpha_x=alpha_x,
                  overlap=overlap, joint_names=joint_names, metadata=dict(metadata or {}), yd0=yd[0])
        target = dmp.forcing_target(y, yd, ydd)
        dmp.theta = fit_weights(dmp._kernels(None)[0], target, ridge)
        return dmp

    def forcing_target(self, y, yd, ydd, goal=None, tau=None):
        """Eq. 3: the forcing term that makes the DMP follow ``(y, yd, ydd)`` exactly, shape (N, d).

        ``goal`` and ``tau`` default to the DMP's; another demonstration passes its own end and duration.
        """
        goal = self.goal if goal is None else goal
        tau = self.tau if tau is None else tau
        return tau**2 * ydd + self.alpha_z * tau * yd - self.alpha_z * self.beta_z * (goal - y)

    # ----------------------------------------------------------------------------------------------------------
    def forcing(self, theta=None, theta_e=None, tau=None):
        """Forcing term ``Theta g(x) + Theta_e g_e(x)`` on the rollout grid, shape (..., n_steps, d)."""
        return np.swapaxes(self._forcing_time_last(theta, theta_e, tau), -1, -2)

    def _weights(self, theta, theta_e):
        """Validated ``(theta, theta_e)``: defaults, shapes (single or batch) and finiteness."""
        theta = self.theta if theta is None else np.asarray(theta, dtype=float)
        if theta.shape[-2:] != self.theta.shape or theta.ndim > 3:
            raise ValueError(f"theta must have shape {self.theta.shape} or (K, {self.n_dof}, {self.n_basis}), "
                             f"got {theta.shape}")
        if self.n_exc:
            theta_e = self.theta_e if theta_e is None else np.asarray(theta_e, dtype=float)
            if theta_e.shape[-2:] != self.theta_e.shape:
                raise ValueError(f"theta_e must have shape {self.theta_e.shape} or (K, {self.n_dof}, "
                                 f"{self.n_exc}), got {theta_e.shape}")
        elif theta_e is not None and np.size(theta_e):
            raise ValueError("theta_e was given but this DMP has no excitation layer (n_exc = 0)")
        else:
            theta_e = None
        for name, w in (("theta", theta), ("theta_e", theta_e)):
            if w is not None and not np.all(np.isfinite(w)):
                raise ValueError(f"{name} must be finite: NaN or infinite weights found")
        return theta, theta_e

    def _forcing_time_last(self, theta, theta_e, tau):
        theta, theta_e = self._weights(theta, theta_e)
        w, w_e = self._kernels(tau)
        f = theta @ w.T
        if theta_e is not None:
            f = f + theta_e @ w_e.T
        return f

    def _kernels(self, tau):
        """(W, W_e) on the grid of ``tau``, cached: rollouts of one DMP reuse the same kernel matrices."""
        return self._grid_cache(tau)["kernels"]

    def _grid_cache(self, tau):
        key = self.tau if tau is None else float(tau)
        cache = self.__dict__.setdefault("_cache", {})
        if key not in cache:
            if len(cache) > 8:
                cache.clear()
            cache[key] = {"kernels": (self.kernel_matrix(tau), self.excitation_matrix(tau))}
        return cache[key]

    def _responses(self, tau):
        """Exact responses of the transformation system, stacked so that a rollout is one matrix product.

        The DMP is linear in its weights, in the initial state and in the goal, and every DoF shares the same
        dynamics.  So ``[y | y' | y''] = [theta, theta_e, e0, yd0, goal] @ R`` with ``R`` of shape
        (n_basis + n_exc + 3, 3 N): its rows are the integration (:func:`integrate`) of each kernel column as a
        forcing term, the zero-forcing responses to a unit initial error and a unit initial velocity, and the
        constant goal (which adds to y only).  ``R`` is computed once per time grid.
        """
        entry = self._grid_cache(tau)
        if "responses" not in entry:
            w, w_e = entry["kernels"]
            tau_r = self.tau if tau is None else float(tau)
            n = w.shape[0]

            def run(f, e0=0.0, v0=None):        # (rows, N) forcing -> (rows, 3 N): y | y' | y''
                return np.concatenate(_integrate_time_last(f, e0, 0.0, tau_r, self.dt, v0, self.alpha_z,
                                                           self.beta_z), axis=-1)

            goal_row = np.concatenate([np.ones(n), np.zeros(2 * n)])[None]
            entry["responses"] = np.vstack([run(w.T), run(w_e.T) if w_e.size else np.zeros((0, 3 * n)),
                                            run(np.zeros((2, n)), np.array([1.0, 0.0]), np.array([0.0, 1.0])),
                                            goal_row])
        return entry["responses"]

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

        The result equals :func:`integrate` of :meth:`forcing` to rounding (see :meth:`_responses`).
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
        batch = theta.shape[:-2]
        state = np.broadcast_to(np.stack([y0 - goal, yd0, goal], axis=-1), batch + (self.n_dof, 3))
        parts = [theta] + ([np.broadcast_to(theta_e, batch + theta_e.shape[-2:])] if theta_e is not None else [])
        if theta_e is None and self.n_exc:
            parts.append(np.zeros(batch + (self.n_dof, self.n_exc)))
        out = np.concatenate(parts + [state], axis=-1) @ self._responses(tau)      # (..., d, 3 N)
        n = out.shape[-1] // 3
        return tuple(np.swapaxes(out[..., i * n:(i + 1) * n], -1, -2) for i in range(3))

    def reproduction_error(self, t, y):
        """RMS error per joint between the fitted rollout and a demonstration (resampled onto the grid)."""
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
        gets it here.  Its kernels depend only on their number, so any model can take one.
        """
        n_exc = count(n_exc, "n_exc", low=0)
        if n_exc == self.n_exc:
            return self
        from dataclasses import replace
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
        from dataclasses import replace
        return replace(self, theta=self.theta[perm], theta_e=self.theta_e[perm], y0=self.y0[perm],
                       goal=self.goal[perm], yd0=self.yd0[perm], joint_names=names, metadata=metadata)

    # ----------------------------------------------------------------------------------------------------------
    def to_dict(self):
        return {
            "format": "dmp_learning.Dmp", "version": FORMAT_VERSION,
            "theta": self.theta.tolist(), "theta_e": self.theta_e.tolist(),
            "y0": self.y0.tolist(), "yd0": self.yd0.tolist(), "goal": self.goal.tolist(), "tau": self.tau,
            "dt": self.dt,
            "n_steps": self.n_steps, "alpha_z": self.alpha_z, "beta_z": self.beta_z, "alpha_x": self.alpha_x,
            "overlap": self.overlap, "joint_names": list(self.joint_names), "metadata": self.metadata,
        }

    @classmethod
    def from_dict(cls, data, source="model"):
        if not isinstance(data, dict) or data.get("format") != "dmp_learning.Dmp":
            raise ValueError(f"{source} is not a dmp_learning DMP model (missing format: dmp_learning.Dmp)")
        if data.get("version") != FORMAT_VERSION:
            raise ValueError(f"{source} has model version {data.get('version')!r}; this code reads "
                             f"version {FORMAT_VERSION}")
        required = ("theta", "y0", "goal", "tau", "dt", "n_steps")
        missing = [k for k in required if k not in data]
        if missing:
            raise ValueError(f"{source} lacks the field(s) {', '.join(missing)}")
        theta = np.asarray(data["theta"], dtype=float)
        theta_e = np.asarray(data.get("theta_e") or np.zeros((theta.shape[0], 0)), dtype=float)
        if theta_e.size == 0:
            theta_e = np.zeros((theta.shape[0], 0))
        return cls(theta=theta, theta_e=theta_e, y0=data["y0"], goal=data["goal"], tau=data["tau"],
                   dt=data["dt"], n_steps=data["n_steps"], alpha_z=data.get("alpha_z", ALPHA_Z),
                   beta_z=data.get("beta_z"), alpha_x=data.get("alpha_x", kernels.ALPHA_X),
                   overlap=data.get("overlap", kernels.OVERLAP), joint_names=data.get("joint_names"),
                   metadata=dict(data.get("metadata") or {}), yd0=data.get("yd0"))

    def save(self, path):
        """Write the DMP to ``path``: YAML for ``.yaml``/``.yml``, NumPy archive for ``.npz``."""
        path = Path(path)
        data = self.to_dict()
        if path.suffix in (".yaml", ".yml"):
            import yaml
            path.write_text(yaml.safe_dump(data, sort_keys=False))
        elif path.suffix == ".npz":
            arrays = {k: np.asarray(v) for k, v in data.items() if k not in ("metadata", "joint_names", "format")}
            np.savez(path, format="dmp_learning.Dmp", joint_names=np.array(self.joint_names),
                     metadata=json.dumps(self.metadata), **arrays)
        else:
            raise ValueError(f"path must end in .yaml, .yml or .npz, got {path.name!r}")
        return path

    @classmethod
    def load(cls, path):
        """Read a DMP written by :meth:`save` (YAML or npz)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"path {str(path)!r} is not a readable file")
        if path.suffix in (".yaml", ".yml"):
            import yaml
            try:
                data = yaml.safe_load(path.read_text())
            except yaml.YAMLError as exc:
                raise ValueError(f"{path} is not valid YAML: {exc}") from exc
        elif path.suffix == ".npz":
            try:
                with np.load(path, allow_pickle=False) as z:
                    data = {k: z[k] for k in z.files}
            except (OSError, ValueError) as exc:
                raise ValueError(f"{path} is not a readable .npz archive: {exc}") from exc
            data = {k: (v.item() if v.ndim == 0 else v) for k, v in data.items()}
            data["metadata"] = json.loads(data.get("metadata", "{}"))
            data["joint_names"] = [str(n) for n in data.get("joint_names", [])] or None
            data["theta_e"] = data.get("theta_e")
            if data["theta_e"] is not None:
                data["theta_e"] = np.asarray(data["theta_e"]).tolist()
        else:
            raise ValueError(f"path must end in .yaml, .yml or .npz, got {path.name!r}")
        return cls.from_dict(data, source=str(path))


def fit_weights(W, target, ridge=0.0):
    """Least-squares weights ``Theta`` (d, N_f) with ``W Theta^T ~ target`` (N, d), optional ridge.

    Solves the normal equations ``(W^T W + ridge I) Theta^T = W^T target`` by Cholesky: ``W^T W`` is only
    N_f x N_f, so memory stays O(N N_f).  If they are numerically singular (kernels far narrower than the
    sampling, say), falls back to ``numpy.linalg.lstsq`` on the stacked system, which is slower but robust.
    """
    n_f = W.shape[1]
    gram = W.T @ W
    gram[np.diag_indices(n_f)] += ridge
    rhs = W.T @ target
    try:
        factor = linalg.cho_factor(gram, check_finite=False)
        if np.linalg.cond(gram) < 1e12:
            return linalg.cho_solve(factor, rhs, check_finite=False).T
    except linalg.LinAlgError:
        pass
    if ridge > 0:
        W = np.vstack([W, np.sqrt(ridge) * np.eye(n_f)])
        target = np.vstack([target, np.zeros((n_f, target.shape[1]))])
    sol, *_ = np.linalg.lstsq(W, target, rcond=None)
    return sol.T
