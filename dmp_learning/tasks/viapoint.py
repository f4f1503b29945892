"""The 10-DoF planar-arm via-point task of Sec. IV-A (Eq. 12, Fig. 4), after Theodorou et al. [16].

A planar arm of ``d = 10`` links of 0.1 m (1 m in all), joint angles relative to the previous link, moves for
0.5 s sampled at 50 Hz (26 samples, t = 0 .. 0.5 s) from every joint at 0 (end-effector at (1, 0)) to every
joint at pi/11, which puts the end-effector exactly at (0, 0.6955): the link angles are then k pi/11, whose
cosines cancel in pairs and whose sines add to cot(pi/22)/10.  The initial policy is the minimum-jerk joint
trajectory between the two.  Immediate cost per timestep (Eq. 12)::

    J_i = [t_i = 0.3] |p_i - (0.5, 0.5)|^2 + [t_i = 0.5] |p_i - (0, 0.6955)|^2
          + 1e-6 * sum_s (d + 1 - s) qdd_s(t_i)^2 / sum_s (d + 1 - s)

where ``p_i`` is the end-effector position and ``qdd`` the DMP's joint accelerations; the weights favour
smooth motion of the proximal joints, which move the whole arm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dmp import minimum_jerk


@dataclass(frozen=True)
class ViaPointTask:
    n_dof: int = 10
    link_length: float = 0.1
    duration: float = 0.5
    rate: float = 50.0
    via_point: tuple = (0.5, 0.5)
    t_via: float = 0.3
    goal_point: tuple = (0.0, 0.6955)
    accel_weight: float = 1e-6

    @property
    def times(self):
        return np.arange(int(round(self.duration * self.rate)) + 1) / self.rate

    @property
    def goal_angles(self):
        return np.full(self.n_dof, np.pi / (self.n_dof + 1))

    def demonstration(self):
        """Times and the minimum-jerk joint trajectory ``(t, y, yd, ydd)`` from zero to the goal angles."""
        t = self.times
        y, yd, ydd = minimum_jerk(np.zeros(self.n_dof), self.goal_angles, t)
        return t, y, yd, ydd

    def end_effector(self, q):
        """Planar forward kinematics, ``q`` (..., d) relative joint angles -> (..., 2) positions."""
        angles = np.cumsum(q, axis=-1)
        return self.link_length * np.stack([np.cos(angles).sum(-1), np.sin(angles).sum(-1)], axis=-1)

    def costs(self, y, yd, ydd):
        """Immediate costs of Eq. 12 for rollouts ``y, ydd`` of shape (..., N, d); returns (..., N)."""
        t = self.times
        ee = self.end_effector(y)
        i_via = int(np.argmin(np.abs(t - self.t_via)))
        weights = self.n_dof + 1 - np.arange(1, self.n_dof + 1)
        cost = self.accel_weight * (ydd**2 @ weights) / weights.sum()
        cost[..., i_via] += np.sum((ee[..., i_via, :] - self.via_point) ** 2, axis=-1)
        cost[..., -1] += np.sum((ee[..., -1, :] - self.goal_point) ** 2, axis=-1)
        return cost
