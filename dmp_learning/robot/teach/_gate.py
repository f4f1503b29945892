"""The safety gate's bounds a taught loop keeps to, and the postures a loop is taught about."""
from __future__ import annotations

import numpy as np

from ..bounds import MARGIN, position_bounds
from ..model import _mid_range

#: rad kept inside the safety gate's position bounds by every taught sample: 100 times the default sensor
#: noise (2e-4 rad), and about four times the most by which the noise-free rollout of a 30-kernel DMP fitted
#: to a taught loop came nearer a bound than the loop itself (5.4 mrad, over the example-robot-data arms).
GATE_CLEARANCE = 0.02


def gate_bounds(robot, clearance=GATE_CLEARANCE):
    """Position bounds ``(low, high)`` (nv,) that every taught sample keeps to: those of the safety gate with its
    default margin (:func:`dmp_learning.robot.bounds.position_bounds`), ``clearance`` rad further in
    (the middle of a joint whose gated range is narrower than twice that; +-inf for a joint without limits)."""
    low, high = position_bounds(robot.q_lower, robot.q_upper)
    low, high = low + clearance, high - clearance
    narrow = low > high
    with np.errstate(invalid="ignore"):
        mid = 0.5 * (low + high)
    return np.where(narrow, mid, low), np.where(narrow, mid, high)


def teach_postures(robot, bounds=None):
    """The postures a robot other than the WAM is taught the circle about, in the order they are tried.

    The default posture (:attr:`~dmp_learning.robot.model.RobotModel.q_default`), every other SRDF group state
    (:attr:`~dmp_learning.robot.model.RobotModel.postures`) and the middle of the joint ranges, each clipped into
    ``bounds`` (default :func:`gate_bounds`), without repeats.

    Returns
    -------
    list of (ndarray (nq,), str)
        Each posture and where it comes from (for messages).
    """
    low, high = gate_bounds(robot) if bounds is None else bounds
    candidates = [(robot.q_default, robot.q_default_source)]
    candidates += [(q, f"SRDF group state {name!r}") for name, q in robot.postures.items()]
    candidates.append((_mid_range(robot.model), "middle of the joint ranges"))
    out = []
    for q, source in candidates:
        inside = np.clip(q, low, high)
        if any(np.array_equal(inside, seen) for seen, _ in out):
            continue
        if not np.array_equal(inside, q):
            source += ", moved inside the safety gate's limits"
        out.append((inside, source))
    return out


def _outside_limits(robot, t, q, bounds):
    """A one-line description of the first sample of ``q`` outside ``bounds`` (:func:`gate_bounds`), or None."""
    low, high = bounds
    outside = (q < low) | (q > high)
    if not np.any(outside):
        return None
    i, j = np.argwhere(outside)[0]
    return (f"joint {robot.joint_names[j]} = {q[i, j]:.3f} rad at t = {t[i]:.3f} s; limits "
            f"[{robot.q_lower[j]:.4g}, {robot.q_upper[j]:.4g}] less the safety gate's margin {MARGIN:g} "
            f"and {GATE_CLEARANCE:g} rad to spare: [{low[j]:.4g}, {high[j]:.4g}]")
