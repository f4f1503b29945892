"""The safety gate: a reference that leaves the robot's limits is never sent to it (ROS-free).

Limits come from the URDF (position, velocity) plus an acceleration limit the URDF format cannot hold.  The
gate keeps a ``margin`` inside them: positions within ``[lower + m R, upper - m R]`` with ``R`` the joint's
range, velocities and accelerations within ``(1 - m)`` of their limits.  Anything non-finite fails.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot.bounds import MARGIN, position_bounds

ACCELERATION_LIMIT = 10.0     # rad/s^2 for every joint unless configured; far above the demonstrations'


class Refused(Exception):
    """A reference (or the weights that produced it) failed the safety gate; ``str()`` says why."""


@dataclass(frozen=True)
class Limits:
    joint_names: tuple
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    margin: float = MARGIN

    @classmethod
    def from_robot(cls, robot, acceleration_limit=ACCELERATION_LIMIT, margin=MARGIN):
        n = robot.nv
        a_max = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)).copy()
        if not 0 <= margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {margin!r}")
        if np.any(a_max <= 0):
            raise ValueError(f"acceleration_limit must be positive, got {acceleration_limit!r}")
        return cls(tuple(robot.joint_names), np.asarray(robot.q_lower, float), np.asarray(robot.q_upper, float),
                   np.asarray(robot.v_max, float), a_max, float(margin))

    @property
    def position_bounds(self):
        return position_bounds(self.q_lower, self.q_upper, self.margin)


def check(t, q, qd, qdd, limits):
    """Raise :class:`Refused` naming the first violation (joint, value, time, bound); return None if safe."""
    n = len(limits.joint_names)
    for name, arr in (("position", q), ("velocity", qd), ("acceleration", qdd)):
        arr = np.asarray(arr)
        if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] != len(t):
            raise Refused(f"{name} reference has shape {arr.shape}, expected ({len(t)}, {n})")
        if not np.all(np.isfinite(arr)):
            raise Refused(f"{name} reference has NaN or infinite values")
    low, high = limits.position_bounds
    tests = (("position", q, low, high, "rad"),
             ("velocity", qd, -(1 - limits.margin) * limits.v_max, (1 - limits.margin) * limits.v_max, "rad/s"),
             ("acceleration", qdd, -(1 - limits.margin) * limits.a_max, (1 - limits.margin) * limits.a_max,
              "rad/s^2"))
    for name, arr, lo, hi, unit in tests:
        bad = (arr < lo) | (arr > hi)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            bound = hi[j] if arr[i, j] > hi[j] else lo[j]
            raise Refused(f"{name} of {limits.joint_names[j]} is {arr[i, j]:.4g} {unit} at t = {t[i]:.3f} s, "
                          f"beyond the limit {bound:.4g} {unit} (margin {limits.margin:g} included)")
