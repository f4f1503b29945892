"""Streaming a reference to a robot in real time and rebuilding what it executed (ROS-free).

The generator's ``realtime`` mode sends one reference point per period and records the robot's joint states
meanwhile; :func:`executed_on_reference_grid` turns those states (received at arbitrary times) into the
executed trajectory at the reference's own times: positions, velocities and efforts by linear interpolation,
accelerations by a Savitzky-Golay derivative of the velocities (the state message carries none).
"""
from __future__ import annotations

import numpy as np

from .dmp import differentiate


def point_index(elapsed, dt, n):
    """Index of the reference point due ``elapsed`` seconds after the start (None once past the end)."""
    i = int(elapsed / dt + 1e-9)
    return i if i < n else None


def executed_on_reference_grid(t_states, q, qd, effort, t_ref):
    """The executed trajectory at the times ``t_ref`` (both measured from the start of the reference).

    Raises ValueError if the states do not cover the reference (the robot stopped publishing).
    """
    t_states = np.asarray(t_states, dtype=float)
    order = np.argsort(t_states, kind="stable")
    t_states, q = t_states[order], np.asarray(q, dtype=float)[order]
    if t_states.size < 2 or t_states[0] > t_ref[0] + 0.05 or t_states[-1] < t_ref[-1] - 0.05:
        raise ValueError(f"joint states cover {t_states[:1]}..{t_states[-1:]} s, not the reference's "
                         f"0..{t_ref[-1]:.2f} s: the robot did not report its state throughout")
    interp = lambda a: np.stack([np.interp(t_ref, t_states, a[:, j]) for j in range(a.shape[1])], axis=1)
    q_e = interp(q)
    qd_e = interp(np.asarray(qd, dtype=float)[order]) if qd is not None else differentiate(q_e, t_ref[1] - t_ref[0])[0]
    eff_e = interp(np.asarray(effort, dtype=float)[order]) if effort is not None else np.zeros_like(q_e)
    qdd_e = differentiate(qd_e, t_ref[1] - t_ref[0])[0]
    return q_e, qd_e, qdd_e, eff_e
