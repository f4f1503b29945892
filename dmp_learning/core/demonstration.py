"""Turning a recorded joint trajectory into a DMP: resampling, trimming still ends, fitting (ROS-free).

Steps of :func:`fit_recording`:

1. Resample the recorded positions onto a uniform grid at ``rate`` Hz (default: the recording's median rate,
   rounded) by linear interpolation: recorders deliver jittery stamps and a DMP rollout needs a fixed step.
2. Trim the still ends: drop the leading and trailing samples where every joint moves slower than
   ``still_threshold`` rad/s (speed estimated with the same Savitzky-Golay differentiator as the fit, so sensor
   noise does not count as motion).  A person starts and stops a kinesthetic demonstration by holding still.
3. Fit the DMP (Eq. 3) with derivatives from the differentiator, report the reproduction RMS error per joint.

Smoothing
    Recorded joint states carry sensor noise, and Eq. 3 multiplies the demonstrated acceleration by
    ``tau^2`` (about 400 for a 20 s movement).  A cubic Savitzky-Golay second derivative over ``W`` samples
    amplifies white noise of standard deviation ``s`` to roughly ``s / (W^2.5 dt^2)``: with 2e-4 rad of noise at
    500 Hz that is ~16 rad/s^2 for a 0.05 s window but ~0.05 rad/s^2 for 0.5 s.  Recordings are therefore
    differentiated over ``smoothing = 0.5`` s by default, both for trimming and for the fit; a cleaner or
    faster recording can use less.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dmp import Dmp, differentiate
from .validation import finite_array, increasing_times, positive


@dataclass
class FitReport:
    dmp: Dmp
    rms: np.ndarray           # reproduction RMS error per joint (rad), on the trimmed, resampled demonstration
    t: np.ndarray             # the trimmed, uniform times used for the fit (from 0)
    q: np.ndarray
    trimmed: tuple            # seconds removed at (start, end)

    def text(self):
        lines = [f"fitted {self.dmp.n_dof} joints x {self.dmp.n_basis} kernels on {self.t.size} samples "
                 f"({self.dmp.duration:.2f} s at {1 / self.dmp.dt:.0f} Hz; trimmed {self.trimmed[0]:.2f} s at "
                 f"the start and {self.trimmed[1]:.2f} s at the end)", "reproduction RMS error per joint:"]
        lines += [f"  {name:>12}: {err:.3e} rad" for name, err in zip(self.dmp.joint_names, self.rms)]
        return "\n".join(lines)


def resample(t, q, rate=None):
    """Linear resampling of (t, q) onto a uniform grid at ``rate`` Hz from ``t[0]``."""
    t = increasing_times(t, "t")
    q = finite_array(q, "q", shape=(t.size, None))
    if rate is None:
        rate = float(np.round(1.0 / np.median(np.diff(t))))
    rate = positive(rate, "rate")
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate + 1e-9)) + 1) / rate
    return grid - t[0], np.stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])], axis=1)


def smoothing_window(smoothing, dt):
    """Odd number of samples covering ``smoothing`` seconds (at least 5)."""
    return max(int(round(positive(smoothing, "smoothing") / dt)) | 1, 5)


def trim_still(t, q, still_threshold=0.005, window=None):
    """Indices ``(first, last)`` of the moving part: outside them every joint is slower than the threshold."""
    qd, _ = differentiate(q, t[1] - t[0], window)
    moving = np.flatnonzero(np.max(np.abs(qd), axis=1) > still_threshold)
    if moving.size == 0:
        raise ValueError(f"q never moves faster than still_threshold = {still_threshold} rad/s: nothing to fit")
    return int(moving[0]), int(moving[-1])


def moving_part(t, q, rate=None, still_threshold=0.005, smoothing=0.5):
    """Steps 1 and 2: the recording resampled at ``rate`` Hz and trimmed to its moving part.

    Returns ``(t, q, window, trimmed)``: times from 0, positions, the differentiator's window in samples and
    the seconds removed at (start, end).
    """
    t_u, q_u = resample(t, q, rate)
    window = smoothing_window(smoothing, t_u[1] - t_u[0])
    first, last = trim_still(t_u, q_u, still_threshold, window)
    return (t_u[first:last + 1] - t_u[first], q_u[first:last + 1], window,
            (t_u[first], t_u[-1] - t_u[last]))


def fit_recording(t, q, n_basis=30, rate=None, still_threshold=0.005, smoothing=0.5, joint_names=None,
                  metadata=None, **fit_kw):
    """Resample, trim and fit a recorded trajectory; returns a :class:`FitReport`."""
    t_fit, q_fit, window, trimmed = moving_part(t, q, rate, still_threshold, smoothing)
    if t_fit.size < max(n_basis, 5):
        raise ValueError(f"the moving part of the recording has {t_fit.size} samples, fewer than "
                         f"n_basis = {n_basis}")
    fit_kw.setdefault("savgol_window", window)
    dmp = Dmp.fit(t_fit, q_fit, n_basis=n_basis, joint_names=joint_names, metadata=metadata, **fit_kw)
    return FitReport(dmp=dmp, rms=dmp.reproduction_error(t_fit, q_fit), t=t_fit, q=q_fit, trimmed=trimmed)
