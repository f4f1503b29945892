"""From DMP weights to a checked joint reference: what the ``generator`` node does for each rollout (ROS-free).

The same object serves the node and the in-process benchmarks, so both go through one safety gate.

References start at rest (``Dmp.rollout(from_rest=True)``): a robot stands still before a rollout (after the
approach move), whatever initial velocity the demonstration had.  When the model starts in motion
(``dmp.yd0`` above :data:`START_NOTE_SPEED`), :attr:`ReferenceGenerator.start_note` says so in one line.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import safety
from ..core.dmp import Dmp
from ..core.validation import joint_difference

#: rad/s: a model whose initial velocity stays below this is "at rest" (twice the fit's default still threshold).
START_NOTE_SPEED = 0.01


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
        The movement; its joint names must be the robot's, in order (``dmp.reordered(robot.joint_names)``
        gives that order).  It is not reordered here: the weight sets passed to :meth:`references` are laid
        out as ``dmp.theta``, so a silent reordering would assign them to the wrong joints.
    limits : safety.Limits
    """

    def __init__(self, dmp: Dmp, limits: safety.Limits):
        differ = joint_difference(dmp.joint_names, limits.joint_names)
        if differ:
            raise ValueError(f"model joints {list(dmp.joint_names)} do not match the robot's "
                             f"{list(limits.joint_names)} ({differ}): the model was made for another robot (a model "
                             f"in another joint order: Dmp.reordered)")
        self.dmp = dmp
        self.limits = limits
        self.refused = 0
        speed = np.abs(dmp.yd0)
        j = int(np.argmax(speed))
        #: One line for the node's log when the demonstration starts in motion, else None.
        self.start_note = None if speed[j] <= START_NOTE_SPEED else (
            f"the demonstration starts in motion ({dmp.joint_names[j]} at {dmp.yd0[j]:.3g} rad/s, "
            f"{int(np.sum(speed > START_NOTE_SPEED))} joint(s) above {START_NOTE_SPEED:g} rad/s); references "
            f"start the robot from rest, so their start differs from the demonstration's")

    def _dual_layer(self, n_exc):
        """The model with a second kernel layer of ``n_exc`` kernels (Eq. 5), as the dual strategy explores it.

        Model files from ``fit`` have no such layer; its kernels depend only on their number, so a zeroed
        layer of the requested size is added (and cached) rather than refusing every dual rollout.  Weights
        without ``theta_e`` execute the model's own layer (:meth:`references`); a model whose layer holds
        learned weights takes no layer of another size (``ValueError``, refused by the caller).
        """
        cache = self.__dict__.setdefault("_dual", {})
        if n_exc not in cache:
            cache[n_exc] = self.dmp.with_dual_layer(n_exc)
        return cache[n_exc]

    def reference(self, theta, theta_e=None):
        """The reference of one weight set; raises :class:`safety.Refused` if unsafe or malformed."""
        ref = self.references([theta], [theta_e])[0]
        if isinstance(ref, safety.Refused):
            raise ref
        return ref

    def references(self, thetas, theta_es=None):
        """References of several weight sets: one batched rollout, then the gate on each.

        A ``theta_e`` of ``None`` (or empty) executes the model's own second layer: what a strategy that does
        not explore that layer sends.  Returns a list with, per weight set, its :class:`Reference` or the
        :class:`safety.Refused` that rejects it (counted in :attr:`refused`).
        """
        theta_es = [None] * len(thetas) if theta_es is None else list(theta_es)
        if len(theta_es) != len(thetas):
            raise ValueError(f"theta_es must have one entry per weight set: {len(thetas)} thetas, "
                             f"{len(theta_es)} theta_es")
        out = [None] * len(thetas)
        groups = {}                               # second-layer size -> indices of weight sets
        weights = []
        for i, (theta, theta_e) in enumerate(zip(thetas, theta_es)):
            try:
                weights.append(self._checked_weights(theta, theta_e))
            except safety.Refused as exc:
                out[i] = exc
                weights.append(None)
                continue
            groups.setdefault(weights[i][0].n_exc if weights[i][2] is not None else None, []).append(i)
        for idx in groups.values():
            dmp = weights[idx[0]][0]
            theta = np.stack([weights[i][1] for i in idx])
            theta_e = None if weights[idx[0]][2] is None else np.stack([weights[i][2] for i in idx])
            with np.errstate(over="ignore", invalid="ignore"):
                q, qd, qdd = dmp.rollout(theta, theta_e, from_rest=True)
            t = dmp.times()
            for k, (i, verdict) in enumerate(zip(idx, safety.screen(t, q, qd, qdd, self.limits))):
                out[i] = Reference(t, q[k], qd[k], qdd[k]) if verdict is None else safety.Refused(verdict)
        self.refused += sum(isinstance(r, safety.Refused) for r in out)
        return out

    def _checked_weights(self, theta, theta_e):
        """``(dmp, theta, theta_e)`` of one weight set, reshaped to the model; raises Refused if malformed."""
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
            try:
                dmp = self._dual_layer(theta_e.size // dmp.n_dof)
            except ValueError as exc:             # a layer of another size than the model's learned one
                raise safety.Refused(f"theta_e has {theta_e.size} values: {exc}") from None
            theta_e = theta_e.reshape(dmp.theta_e.shape)
        else:
            theta_e = None
        if not np.all(np.isfinite(theta)) or (theta_e is not None and not np.all(np.isfinite(theta_e))):
            raise safety.Refused("weights contain NaN or infinite values")
        return dmp, theta, theta_e

    def approach(self, q_now, q_start, duration):
        """A minimum-jerk move from ``q_now`` to ``q_start`` over ``duration`` s on the DMP's grid (at least two
        points), checked by the same gate: what a real-time robot runs before each rollout.  Raises
        :class:`safety.Refused` if unsafe; it does not count among the refused references."""
        from ..core.dmp import minimum_jerk

        n = max(int(round(duration / self.dmp.dt)), 2)
        t = np.arange(n) * self.dmp.dt
        q, qd, qdd = minimum_jerk(q_now, q_start, t)
        safety.check(t, q, qd, qdd, self.limits)
        return Reference(t, q, qd, qdd)
