"""Trajectories for and from demonstrations: a minimum-jerk motion and Savitzky-Golay derivatives.

Neither belongs to the DMP's equations: :func:`minimum_jerk` makes smooth test and demo movements, and
:func:`differentiate` gives a recording the velocities and accelerations that Eq. 3 needs.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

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
