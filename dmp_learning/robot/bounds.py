"""The position bounds the safety gate keeps a joint to, for everything that must stay inside them.

The gate (:mod:`dmp_learning.runtime.safety`) keeps a margin ``m`` inside each joint's limits: positions within
``[lower + m R, upper - m R]`` with ``R`` the joint's range (zero for an unbounded joint).  The taught
demonstrations and the built-in via-points (layers below the gate) must lie inside the same bounds, so the rule
lives here, below both.
"""
from __future__ import annotations

import numpy as np

#: The gate's default margin: a fraction of each joint's range, and of its velocity and acceleration limits.
MARGIN = 0.05


def position_bounds(q_lower, q_upper, margin=MARGIN):
    """``(low, high)``: ``[lower + m R, upper - m R]`` per joint, ``R`` the range (0 where it is infinite)."""
    q_lower, q_upper = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    span = np.where(np.isfinite(q_upper - q_lower), q_upper - q_lower, 0.0)
    return q_lower + margin * span, q_upper - margin * span
