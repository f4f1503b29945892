"""Trajectories for and from demonstrations: a minimum-jerk motion and Savitzky-Golay derivatives.

Neither belongs to the DMP's equations: :func:`minimum_jerk` makes smooth test and demo movements, and
:func:`differentiate` gives a recording the velocities and accelerations that Eq. 3 needs.
"""
from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..validation import increasing_times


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

    The derivatives of the least-squares polynomial of degree ``order`` through the ``window`` samples around
    each sample (``scipy.signal.savgol_filter``'s ``mode="interp"``: the first and last ``window // 2``
    samples take the derivatives of the polynomial through the first or last ``window`` samples).  Both
    derivatives come from one pass over the samples (:func:`savgol_operators`).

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
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if window is None:
        window = int(round(0.05 / dt)) | 1
    window = max(int(window) | 1, (order + 2) | 1)
    if window > n:
        window = n if n % 2 else n - 1
    if window <= order:
        raise ValueError(f"y must have more than {order + 1} samples to differentiate, got {n}")
    centre, left, right = savgol_operators(window, int(order))
    scale = np.array([1.0 / dt, 1.0 / dt**2])
    flat = y.reshape(n, -1)
    half = window // 2
    out = np.empty((2,) + flat.shape)
    # (N - window + 1, m, window) windows, no copy, times the (window, 2) coefficients of both derivatives
    inner = sliding_window_view(flat, window, axis=0) @ (centre * scale)
    out[:, half:n - half] = np.moveaxis(inner, -1, 0)
    out[:, :half] = (left @ flat[:window]) * scale[:, None, None]
    out[:, n - half:] = (right @ flat[n - window:]) * scale[:, None, None]
    return out[0].reshape(y.shape), out[1].reshape(y.shape)


@lru_cache(maxsize=32)
def savgol_operators(window, order):
    """Savitzky-Golay first and second derivatives at unit sample step, as linear maps of a window.

    Returns ``(centre, left, right)``: ``centre`` (window, 2) gives both derivatives at the middle sample of
    a window, ``left`` and ``right`` (2, window // 2, window) at its first and last ``window // 2`` samples.
    The least squares is posed on positions centred on the window and scaled to [-1, 1], so the Vandermonde
    matrix is well conditioned and the coefficients are exact to rounding (``scipy.signal.savgol_coeffs``'s
    off-centre coefficients carry errors near 1e-13).
    """
    half = window // 2
    c = (window - 1) / 2.0
    vander = np.vander((np.arange(window) - c) / c, order + 1, increasing=True)
    fit = np.linalg.pinv(vander)                                   # polynomial coefficients of a window

    def derivative_maps(positions, deriv):
        u = (np.asarray(positions, dtype=float) - c) / c
        powers = np.arange(order + 1)
        gain = np.array([factorial(m) / factorial(m - deriv) if m >= deriv else 0.0 for m in powers])
        return (gain * u[:, None] ** np.maximum(powers - deriv, 0)) @ fit / c**deriv

    centre = np.stack([derivative_maps([c], k)[0] for k in (1, 2)], axis=1)
    left = np.stack([derivative_maps(np.arange(half), k) for k in (1, 2)])
    right = np.stack([derivative_maps(np.arange(window - half, window), k) for k in (1, 2)])
    for a in (centre, left, right):
        a.setflags(write=False)
    return centre, left, right
