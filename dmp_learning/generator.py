"""From DMP weights to a checked joint reference: what the ``generator`` node does for each rollout (ROS-free).

The same object serves the node and the in-process benchmarks, so both go through one safety gate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import safety
from .dmp import Dmp


@dataclass
class Reference:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class ReferenceGenerator:
    """Turns weight sets into references for one robot, refusing any that would leave its limits.

    Parameters
    ----------
    dmp : Dmp
        The movement; its joint names must be the robot's (in order).
    limits : safety.Limits
    """

    def __init__(self, dmp: Dmp, limits: safety.Limits):
        if tuple(dmp.joint_names) != tuple(limits.joint_names):
            raise ValueError(f"model joints {list(dmp.joint_names)} do not match the robot's "
                             f"{list(limits.joint_names)}: the model was made for another robot")
        self.dmp = dmp
        self.limits = limits
        self.refused = 0

    def _dual_layer(self, n_exc):
        """The model with a second kernel layer of ``n_exc`` kernels (Eq. 5), as the dual strategy explores it.

        Model files from ``fit`` have no such layer; its kernels depend only on their number, so a zeroed
        layer of the requested size is added (and cached) rather than refusing every dual rollout.
        """
        from dataclasses import replace
        if n_exc == self.dmp.n_exc:
            return self.dmp
        cache = self.__dict__.setdefault("_dual", {})
        if n_exc not in cache:
            cache[n_exc] = replace(self.dmp, theta_e=np.zeros((self.dmp.n_dof, n_exc)))
        return cache[n_exc]

    def reference(self, theta, theta_e=None):
        """The reference of one weight set; raises :class:`safety.Refused` if unsafe or malformed."""
        try:
            return self._checked_reference(theta, theta_e)
        except safety.Refused:
            self.refused += 1
            raise

    def _checked_reference(self, theta, theta_e):
        theta = np.asarray(theta, dtype=float)
        expected = self.dmp.n_dof * self.dmp.n_basis
        if theta.size != expected:
            raise safety.Refused(f"theta has {theta.size} values, expected {expected} "
                                 f"({self.dmp.n_dof} joints x {self.dmp.n_basis} kernels)")
        theta = theta.reshape(self.dmp.theta.shape)
        dmp = self.dmp
        if theta_e is not None and np.size(theta_e):
            theta_e = np.asarray(theta_e, dtype=float)
            if theta_e.size % dmp.n_dof:
                raise safety.Refused(f"theta_e has {theta_e.size} values, expected a multiple of {dmp.n_dof} "
                                     f"(joints x second-layer kernels)")
            dmp = self._dual_layer(theta_e.size // dmp.n_dof)
            theta_e = theta_e.reshape(dmp.theta_e.shape)
        else:
            theta_e = None
        if not np.all(np.isfinite(theta)) or (theta_e is not None and not np.all(np.isfinite(theta_e))):
            raise safety.Refused("weights contain NaN or infinite values")
        with np.errstate(over="ignore", invalid="ignore"):
            q, qd, qdd = dmp.rollout(theta, theta_e)
        t = dmp.times()
        safety.check(t, q, qd, qdd, self.limits)
        return Reference(t, q, qd, qdd)

    def approach(self, q_now, q_start, duration):
        """A minimum-jerk move from ``q_now`` to ``q_start`` over ``duration`` s on the DMP's grid (at least two
        points), checked by the same gate: what a real-time robot runs before each rollout.  Raises
        :class:`safety.Refused` if unsafe; it does not count among the refused references."""
        from .dmp import minimum_jerk

        n = max(int(round(duration / self.dmp.dt)), 2)
        t = np.arange(n) * self.dmp.dt
        q, qd, qdd = minimum_jerk(q_now, q_start, t)
        safety.check(t, q, qd, qdd, self.limits)
        return Reference(t, q, qd, qdd)
