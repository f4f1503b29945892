"""A built-in kinesthetic demonstration played back in real time (the ``sim`` node's teach mode), ROS-free."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Demonstration:
    """Samples ``t`` (s from the start), joint positions ``q``, velocities ``qd`` and the efforts that hold the
    motion ``effort`` (inverse dynamics), and ``note``, what is taught."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    note: str

    @classmethod
    def taught(cls, robot, kind, duration, rate, seed):
        """The ``kind`` (``circle`` or ``coaching``) demonstration of :mod:`dmp_learning.robot.teach` on ``robot``
        at ``rate`` Hz; ValueError where the robot cannot be taught it."""
        from ..core.dmp import differentiate
        from ..robot import teach
        from ..robot.model import inverse_dynamics

        kw = dict(duration=duration, rate=rate, seed=seed)
        if kind == "circle":
            t, q, circle = teach.circle_demonstration(robot, return_circle=True, **kw)
        else:
            t, q = teach.coaching_demonstration(robot, **kw)
            circle = teach.circle_reference(robot)
        note = (f"teaching a {kind} of radius {circle.radius:.3g} m with {robot.ee_frame} "
                f"about {np.round(circle.centre, 3).tolist()}")
        qd, qdd = differentiate(q, t[1] - t[0])
        return cls(t, q, qd, inverse_dynamics(robot, q, qd, qdd), note)

    def at(self, elapsed, tail):
        """The state to publish ``elapsed`` s after the start: (q, qd, effort), at rest from the last sample on;
        None once the last pose has been held for ``tail`` s."""
        t = self.t
        i = int(np.searchsorted(t, elapsed, side="right")) - 1
        if i >= len(t) - 1 and elapsed > t[-1] + tail:
            return None
        i = min(i, len(t) - 1)
        moving = i < len(t) - 1
        return self.q[i], self.qd[i] if moving else np.zeros_like(self.qd[i]), self.effort[i]
