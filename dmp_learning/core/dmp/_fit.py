"""Fitting a DMP to a demonstration by least squares (Colome & Torras, Eq. 3).

Eq. 3 is Eq. 1 solved for the forcing term: the target ``F = tau^2 y'' + alpha_z tau y' - alpha_z beta_z
(g - y)`` makes the transformation system follow the demonstration exactly, and ``Theta`` solves
``min ||W Theta^T - F||^2 + ridge ||Theta||^2`` (``W`` the kernel matrix of Eq. 4) through the N_f x N_f normal
equations (Cholesky; ``numpy.linalg.lstsq`` on the stacked system if they are ill-conditioned): memory
O(N N_f), never an N x N matrix.

The demonstration is first brought onto a uniform grid (:func:`demonstration_on_grid`): non-uniform samples are
resampled with a cubic spline, and the velocities and accelerations that are not given come from a
Savitzky-Golay differentiator (cubic, window of ``savgol_window`` samples, by default the odd number of samples
nearest 0.05 s and at least 5).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..validation import count, finite_array, increasing_times
from ._trajectory import differentiate


class Demonstration(NamedTuple):
    """A demonstration on a uniform grid of ``n`` samples of step ``dt``, with the fit's checked settings."""

    dt: float
    y: np.ndarray            # (n, d)
    yd: np.ndarray           # (n, d)
    ydd: np.ndarray          # (n, d)
    n_basis: int
    n_exc: int
    ridge: float

    @property
    def n(self):
        return self.y.shape[0]

    @property
    def tau(self):
        """The duration, which the fitted DMP takes as its time constant."""
        return (self.n - 1) * self.dt


def demonstration_on_grid(t, y, n_basis, *, yd=None, ydd=None, ridge=0.0, n_exc=0, savgol_window=None):
    """Check the arguments of :meth:`Dmp.fit` and put the demonstration on a uniform grid of the same length.

    Raises ``ValueError`` naming the argument at fault.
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
        from scipy.interpolate import CubicSpline      # here: a node that only loads models never needs it

        grid = t[0] + np.arange(n) * dt
        y, derivs = (CubicSpline(t, y, axis=0)(grid),
                     [None if v is None else CubicSpline(t, v, axis=0)(grid) for v in derivs])
    yd, ydd = derivs
    if yd is None or ydd is None:
        yd_est, ydd_est = differentiate(y, dt, savgol_window)
        yd = yd_est if yd is None else yd
        ydd = ydd_est if ydd is None else ydd
    return Demonstration(dt, y, yd, ydd, n_basis, n_exc, ridge)


def forcing_target(y, yd, ydd, goal, tau, alpha_z, beta_z):
    """Eq. 3: the forcing term that makes Eq. 1 follow ``(y, yd, ydd)`` (N, d) exactly, shape (N, d)."""
    return tau**2 * ydd + alpha_z * tau * yd - alpha_z * beta_z * (goal - y)


def fit_weights(W, target, ridge=0.0):
    """Least-squares weights ``Theta`` (d, N_f) with ``W Theta^T ~ target`` (N, d), optional ridge.

    Solves the normal equations ``(W^T W + ridge I) Theta^T = W^T target`` by Cholesky: ``W^T W`` is only
    N_f x N_f, so memory stays O(N N_f).  If they are numerically singular (kernels far narrower than the
    sampling, say), falls back to ``numpy.linalg.lstsq`` on the stacked system, which is slower but robust.
    """
    from scipy import linalg                               # here: a node that only loads models never needs it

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
