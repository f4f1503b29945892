"""How :class:`~dmp_learning.robot.simulator.ComputedTorqueSim` steps a batch of rollouts (private to ``robot``).

The stepping works in place on time-major arrays of shape (n, K, nv) (:class:`Trace`): one control sample of the
whole batch is a contiguous (K, nv) block, whose transpose is the (nv, K) column-major matrix Pinocchio's
batched algorithms (``rneaInParallel``, ``abaInParallel``) read and write without copies.  Each control step is
a fixed number of numpy operations on such blocks plus the batched calls (:class:`Stepper`); the model is the
one the simulator's module docstring states.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

_SNAP = 1e-9  # interpolation weights this close to 0 or 1 (in sample periods) are snapped: samples are copied


@dataclass
class Trace:
    """The batch's plant state and torques over the control samples, each of shape (n, K, nv).

    ``q``/``qd``: true positions (rad) and velocities (rad/s), sample 0 the initial state; ``qdd``: the plant's
    accelerations at the start of each control period; ``tau_cmd``: the commanded torques (N m); ``effort``:
    the applied ones, after saturation; ``hits``: the joints clamped to a position limit at that sample.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_cmd: np.ndarray
    effort: np.ndarray
    hits: np.ndarray

    @classmethod
    def starting_at(cls, q0, qd0, n):
        """Buffers for ``n`` control samples of the (K, nv) initial state ``q0``, ``qd0``."""
        shape = (n,) + q0.shape
        trace = cls(*(np.empty(shape) for _ in range(5)), hits=np.zeros(shape, dtype=bool))
        trace.q[0] = q0
        trace.qd[0] = qd0
        return trace

    def columns(self):
        """(nv, K) column-major views of every sample of q, qd, qdd and tau_cmd: indexing them costs no
        transposes."""
        return tuple(x.transpose(0, 2, 1) for x in (self.q, self.qd, self.qdd, self.tau_cmd))


class Stepper:
    """The control and plant steps of one batch of K rollouts for a simulator ``sim``.

    Every constant is spread to the (K, nv) block shape once: a numpy ufunc on equal shapes costs about half of
    one that broadcasts a (nv,) operand, and the values (so the results) are the same.  ``noise_q``/``noise_v``
    are the measurement noise, (n, K, nv) each, or None.
    """

    def __init__(self, sim, n_traj, noise_q, noise_v):
        nv = sim.nv

        def block(x):
            return np.ascontiguousarray(np.broadcast_to(x, (n_traj, nv)), dtype=float)

        self.noise_q, self.noise_v = noise_q, noise_v
        self.threads, self.ctrl, self.plant = sim.num_threads, sim._ctrl_pool, sim._plant_pool
        self.has_friction = bool(np.any(sim.viscous_friction > 0))
        self.substeps, self.rk4 = sim.substeps, sim.integrator == "rk4"
        self.h = sim.dt / self.substeps
        # one semi-implicit Euler step per control period: the common case, stepped without the substep loop
        self.fast = self.substeps == 1 and not self.rk4
        # qdd = a_cmd wherever nothing saturates (see "Exact cancellation"): the plant state is what rnea saw
        self.cancel = (self.fast and sim.exact_cancellation and noise_q is None and noise_v is None
                       and not self.has_friction)
        self.kp, self.kd, self.hi, self.friction = (block(x) for x in (sim.kp, sim.kd, sim._tau_max,
                                                                       sim.viscous_friction))
        self.lo, self.step = -self.hi, block(self.h)
        self.limits = block(sim._q_lower), block(sim._q_upper)
        # scratch blocks, each with its (nv, K) view made once
        self.a_cmd, self.tmp = np.empty((n_traj, nv)), np.empty((n_traj, nv))
        self.a_cmd_t = self.a_cmd.T
        self.qm = np.empty((n_traj, nv)) if noise_q is not None else None
        self.vm = np.empty((n_traj, nv)) if noise_v is not None else None
        self.qm_t = self.qm.T if self.qm is not None else None
        self.vm_t = self.vm.T if self.vm is not None else None
        self.tau_p = np.empty((n_traj, nv)) if self.has_friction else None   # plant torque: effort - B qd
        self.tau_p_t = self.tau_p.T if self.has_friction else None
        self.clipped = np.empty((n_traj, nv), dtype=bool) if self.cancel else None
        self.outside = np.empty((2, n_traj, nv), dtype=bool)               # [below q_lower, above q_upper]
        self.below, self.above = self.outside[0], self.outside[1]
        self.aba = pin.abaInParallel

    def run(self, ff, trace):
        """Step ``trace`` from its sample 0 through all its samples; ``ff`` (n, K, nv) is the feedforward part
        of the commanded acceleration, ``qdd_ref + Kd qd_ref + Kp q_ref``.  Per step: one batched ``rnea``
        for the controller, one batched ``aba`` per plant evaluation (none where exact cancellation holds)."""
        n = trace.q.shape[0]
        q_cols, v_cols, a_cols, tau_cols = trace.columns()
        noise_q, noise_v = self.noise_q, self.noise_v
        cancel, fast, step = self.cancel, self.fast, self.step          # locals: this loop runs n times
        control, plant_torque, clamp = self._control, self._plant_torque, self._clamp
        for k in range(n):
            q, v = trace.q[k], trace.qd[k]
            # the measured state the controller sees, as (K, nv) blocks and their (nv, K) views
            if noise_q is None:
                qm, qm_t = q, q_cols[k]
            else:
                qm, qm_t = np.add(q, noise_q[k], out=self.qm), self.qm_t
            if noise_v is None:
                vm, vm_t = v, v_cols[k]
            else:
                vm, vm_t = np.add(v, noise_v[k], out=self.vm), self.vm_t
            effort = trace.effort[k]
            control(ff[k], qm, vm, qm_t, vm_t, trace.tau_cmd[k], tau_cols[k], effort)
            tau_t = plant_torque(effort, v)
            last = k == n - 1
            if cancel and not np.count_nonzero(np.not_equal(effort, trace.tau_cmd[k], out=self.clipped)):
                np.copyto(trace.qdd[k], self.a_cmd)
            elif last or fast:
                self._plant_accelerations(q_cols[k], v_cols[k], tau_t, a_cols[k], trace.qdd[k])
            if last:
                break
            if fast:                       # semi-implicit Euler, one substep: qd' = qd + h qdd ;  q' = q + h qd'
                qn, vn = trace.q[k + 1], trace.qd[k + 1]
                np.multiply(trace.qdd[k], step, out=vn)
                np.add(v, vn, out=vn)
                np.multiply(vn, step, out=qn)
                np.add(q, qn, out=qn)
                clamp(qn, vn, trace.hits[k + 1])
            else:
                self._substeps(trace, k, effort, tau_t)

    def _control(self, ff, qm, vm, qm_t, vm_t, tau_cmd, tau_cmd_t, effort):
        """``a_cmd = ff - Kd qd_m - Kp q_m`` (into ``self.a_cmd``); ``tau_cmd = rnea(q_m, qd_m, a_cmd)``;
        ``effort = clip(tau_cmd, -tau_max, tau_max)``."""
        a_cmd, tmp = self.a_cmd, self.tmp
        np.multiply(self.kd, vm, out=tmp)
        np.subtract(ff, tmp, out=a_cmd)
        np.multiply(self.kp, qm, out=tmp)
        np.subtract(a_cmd, tmp, out=a_cmd)
        pin.rneaInParallel(self.threads, self.ctrl, qm_t, vm_t, self.a_cmd_t, tau_cmd_t)
        np.minimum(tau_cmd, self.hi, out=effort)
        np.maximum(effort, self.lo, out=effort)

    def _plant_torque(self, effort, v):
        """The torque driving the plant, ``effort - B qd``, as an (nv, K) view."""
        if not self.has_friction:
            return effort.T
        np.multiply(self.friction, v, out=self.tmp)
        np.subtract(effort, self.tmp, out=self.tau_p)
        return self.tau_p_t

    def _plant_accelerations(self, q_t, v_t, tau_t, a_t, a):
        """``qdd = aba(q, qd, tau)`` into ``a`` (through its view ``a_t``); with exact cancellation, the rollouts
        that did not saturate take ``a_cmd``, as each would alone."""
        self.aba(self.threads, self.plant, q_t, v_t, tau_t, a_t)
        if self.cancel:
            free = ~self.clipped.any(axis=1)
            a[free] = self.a_cmd[free]

    def _substeps(self, trace, k, effort, tau_t):
        """Sample k + 1 from sample k in ``substeps`` plant steps with the torque held: semi-implicit Euler or
        RK4; the accelerations of the first substep are the sample's ``qdd``."""
        qn, vn, a0 = trace.q[k + 1], trace.qd[k + 1], trace.qdd[k]
        qn[...] = trace.q[k]
        vn[...] = trace.qd[k]
        h, tmp = self.h, self.tmp
        for s in range(self.substeps):
            if s > 0 and self.has_friction:
                np.multiply(self.friction, vn, out=tmp)
                np.subtract(effort, tmp, out=self.tau_p)
            if self.rk4:
                a1 = self._rk4_step(qn, vn, effort)
                if s == 0:
                    a0[...] = a1
            else:
                a = a0 if s == 0 else tmp
                self.aba(self.threads, self.plant, qn.T, vn.T, tau_t, a.T)
                vn += h * a
                qn += h * vn
            self._clamp(qn, vn, trace.hits[k + 1])

    def _rk4_step(self, q, v, effort):
        """Classical RK4 over one substep with the torque held, for a (K, nv) batch; updates q, v in place and
        returns qdd(q, v) of the first stage."""
        aba, threads, plant, h, friction = pin.abaInParallel, self.threads, self.plant, self.h, self.friction

        def acc(qq, vv):
            tau = effort - friction * vv if self.has_friction else effort
            return aba(threads, plant, qq.T, vv.T, tau.T).T

        a1 = acc(q, v)
        v2 = v + 0.5 * h * a1
        a2 = acc(q + 0.5 * h * v, v2)
        v3 = v + 0.5 * h * a2
        a3 = acc(q + 0.5 * h * v2, v3)
        v4 = v + h * a3
        a4 = acc(q + h * v3, v4)
        q += (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v += (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return a1

    def _clamp(self, q, v, hits):
        """Joint limits on a (K, nv) state, in place: clamp ``q`` to ``[q_lower, q_upper]``, zero the velocity of
        a clamped joint where it points out of the range, mark the clamped joints in ``hits``.  One count over
        the scratch array ``outside`` decides whether anything needs doing; a rollout inside its limits is
        untouched, so each rollout is treated as if it ran alone."""
        lower, upper = self.limits
        below, above = self.below, self.above
        np.less(q, lower, out=below)
        np.greater(q, upper, out=above)
        if not np.count_nonzero(self.outside):
            return
        np.clip(q, lower, upper, out=q)
        v[below & (v < 0)] = 0.0
        v[above & (v > 0)] = 0.0
        hits |= below
        hits |= above


def same_grid(t_src, t_dst):
    """Whether every time of ``t_dst`` is the sample of ``t_src`` with its index, to well within ``_SNAP`` of a
    sample period: :func:`resample` between them then copies every sample (a control-rate reference reported
    at the control times, as the realtime mode asks every tick)."""
    return t_dst.size == t_src.size > 1 and np.max(np.abs(t_dst - t_src)) < 0.5 * _SNAP * np.min(np.diff(t_src))


def resample(t_src, y, t_dst, axis=1, same=None):
    """Linear interpolation of ``y`` along ``axis`` (1: shape (K, len(t_src), nv); 0: (len(t_src), K, nv)) at
    ``t_dst``, holding the end values; always a new C-ordered array.

    Where a destination time coincides with a source sample (to ``_SNAP`` of a sample period) the sample is
    copied exactly; when all of them do (decimation), nothing is computed.  ``same`` is :func:`same_grid` of
    the two grids where the caller knows it (None: checked here); then the copy is taken without the search.
    """
    if same or (same is None and same_grid(t_src, t_dst)):
        return np.array(y, order="C", copy=True)
    idx = np.clip(np.searchsorted(t_src, t_dst, side="right") - 1, 0, t_src.size - 2)
    w = np.clip((t_dst - t_src[idx]) / (t_src[idx + 1] - t_src[idx]), 0.0, 1.0)
    w[w < _SNAP] = 0.0
    w[w > 1.0 - _SNAP] = 1.0
    if np.all((w == 0.0) | (w == 1.0)):
        take = np.where(w == 1.0, idx + 1, idx)
        return np.ascontiguousarray(y[take] if axis == 0 else y[:, take])
    # y0 (1 - w) + y1 w, computed in place in the gathered arrays (fresh temporaries of this size cost more
    # than the arithmetic)
    if axis == 0:
        w = w[:, None, None]
        first, second = y[idx], y[idx + 1]
    else:
        w = w[:, None]
        first, second = y[:, idx], y[:, idx + 1]
    first *= 1.0 - w
    second *= w
    first += second
    return np.ascontiguousarray(first)
