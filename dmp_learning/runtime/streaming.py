"""Rebuilding what a robot executed from its joint states (ROS-free).

On a robot (a joint_trajectory_controller, or ``sim`` in realtime mode) the generator sends a whole
reference and keeps the robot's joint states meanwhile in a :class:`StateBuffer`, matched by joint name;
:func:`executed_on_reference_grid` then turns the states of the execution window (received at arbitrary
times) into the executed trajectory at the reference's own times: positions, velocities and efforts by
linear interpolation, accelerations by a Savitzky-Golay derivative of the velocities (the state message
carries none).
"""
from __future__ import annotations

import bisect
import itertools
from collections import deque

import numpy as np

from ..core.dmp import differentiate

COVER_SLACK = 0.05     # s the states may start after / end before the reference (one or two state periods)
MAX_GAP = 0.25         # s without a joint state inside an execution that make it unusable


class StateBuffer:
    """The last ``horizon`` seconds of one robot's joint states, in the order of ``joint_names``.

    :meth:`add` takes a message's names and arrays as they come (any order, extra joints ignored); a message
    that lacks one of the joints, has arrays of another length or non-finite positions is skipped and counted
    in ``skipped``.  Velocities and efforts are kept only where the message carries them for every joint.
    """

    def __init__(self, joint_names, horizon=120.0):
        self.joint_names = list(joint_names)
        self.horizon = float(horizon)
        self.samples = deque()
        self.skipped = 0
        self._index = {}

    def _order(self, names):
        key = tuple(names)
        if key not in self._index:
            try:
                self._index[key] = np.array([names.index(j) for j in self.joint_names])
            except ValueError:
                self._index[key] = None
        return self._index[key]

    def add(self, stamp, names, position, velocity=(), effort=()):
        idx = self._order(list(names))
        n = len(names)
        if idx is None or len(position) != n:
            self.skipped += 1
            return False
        q = np.asarray(position, dtype=float)[idx]
        if not np.all(np.isfinite(q)):
            self.skipped += 1
            return False
        pick = lambda a: np.asarray(a, dtype=float)[idx] if len(a) == n else None
        self.samples.append((float(stamp), q, pick(velocity), pick(effort)))
        while self.samples and self.samples[0][0] < stamp - self.horizon:
            self.samples.popleft()
        return True

    @property
    def latest(self):
        """``(stamp, q)`` of the newest state, or None."""
        return (self.samples[-1][0], self.samples[-1][1]) if self.samples else None

    @property
    def newest(self):
        """``(stamp, q, qd, effort)`` of the newest state (qd, effort None where not published), or None."""
        return self.samples[-1] if self.samples else None

    def window(self, t0, t1):
        """States stamped in ``[t0, t1]``, with the last one before and the first one after it (so the window is
        covered when the states are sparse): times relative to ``t0``, q, qd (or None), effort (or None)."""
        stamps = [s[0] for s in self.samples]
        lo = max(bisect.bisect_left(stamps, t0) - 1, 0)
        hi = bisect.bisect_right(stamps, t1) + 1
        rows = list(itertools.islice(self.samples, lo, hi))
        t = np.array([s[0] - t0 for s in rows])
        stack = lambda k: None if not rows or any(s[k] is None for s in rows) else np.array([s[k] for s in rows])
        return t, stack(1), stack(2), stack(3)

    def start_state(self, now, state_timeout, rest_velocity, topic="joint_states"):
        """``(q, qd, why)``: the newest state and, if a goal cannot start from it, why ('' if it can).

        A goal starts only from a fresh state (at most ``state_timeout`` s old at ``now``) of an arm at rest (no
        joint faster than ``rest_velocity``).  The speed is the larger of the published velocity and what the
        positions of the last 50 ms show, so hardware that reports no velocity, or zeros (a mock system without
        dynamics), is not taken to be at rest while it moves.
        """
        if not self.samples:
            return None, None, f"no joint_states on {topic} (matched by the names {self.joint_names})"
        stamp, q, qd, _ = self.samples[-1]
        age = now - stamp
        if age > state_timeout:
            return q, qd, (f"the newest joint state on {topic} is {age:.3f} s old (state_timeout "
                           f"{state_timeout:g} s)")
        t, qs, _, _ = self.window(now - 0.05, now)
        moved = (qs[-1] - qs[0]) / (t[-1] - t[0]) if t.size > 1 and t[-1] > t[0] else np.zeros_like(q)
        qd = moved if qd is None else np.where(np.abs(qd) >= np.abs(moved), qd, moved)
        j = int(np.argmax(np.abs(qd)))
        if abs(qd[j]) > rest_velocity:
            return q, qd, (f"the arm is moving: {self.joint_names[j]} at {qd[j]:.3g} rad/s (rest_velocity "
                           f"{rest_velocity:g} rad/s)")
        return q, qd, ""


def executed_on_reference_grid(t_states, q, qd, effort, t_ref):
    """The executed trajectory at the times ``t_ref`` (both measured from the start of the reference).

    Raises ValueError if the states do not cover the reference (the robot stopped publishing).
    """
    t_states = np.asarray(t_states, dtype=float)
    if t_states.size < 2 or q is None:
        raise ValueError(f"{t_states.size} joint state(s) during the {t_ref[-1]:.2f} s execution: the robot did "
                         f"not report its state")
    order = np.argsort(t_states, kind="stable")
    t_states, q = t_states[order], np.asarray(q, dtype=float)[order]
    if t_states[0] > t_ref[0] + COVER_SLACK or t_states[-1] < t_ref[-1] - COVER_SLACK:
        raise ValueError(f"joint states cover {t_states[0]:.2f}..{t_states[-1]:.2f} s, not the reference's "
                         f"0..{t_ref[-1]:.2f} s: the robot did not report its state throughout")
    gaps = np.diff(t_states)
    if gaps.size and gaps.max() > MAX_GAP:
        i = int(np.argmax(gaps))
        raise ValueError(f"no joint state for {gaps[i]:.2f} s ({t_states[i]:.2f}..{t_states[i + 1]:.2f} s into the "
                         f"execution; at most {MAX_GAP:g} s is bridged): the robot's state stream stopped")
    interp = lambda a: np.stack([np.interp(t_ref, t_states, a[:, j]) for j in range(a.shape[1])], axis=1)
    q_e = interp(q)
    qd_e = interp(np.asarray(qd, dtype=float)[order]) if qd is not None else differentiate(q_e, t_ref[1] - t_ref[0])[0]
    eff_e = interp(np.asarray(effort, dtype=float)[order]) if effort is not None else np.zeros_like(q_e)
    qdd_e = differentiate(qd_e, t_ref[1] - t_ref[0])[0]
    return q_e, qd_e, qdd_e, eff_e
