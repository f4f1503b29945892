"""The exact response of the transformation system (Colome & Torras, Eq. 1) to a sampled forcing term.

Eq. 1 with ``tau`` a time constant in seconds (``z = tau dy/dt``)::

    tau^2 y'' = alpha_z (beta_z (g - y) - tau y') + f(x)

Given the samples ``f_n`` of the forcing term on a uniform grid of step ``h``, the system is linear and
time-invariant in the error ``e = y - g``.  Interpolating ``f`` linearly between samples (first-order hold), the
solution is computed *exactly* at the samples with the discretisation of
``scipy.signal.cont2discrete(method="foh")``, and the resulting second-order recursion is run by
``scipy.signal.lfilter`` along time, for every rollout and DoF at once (:func:`integrate`).  No Python loop.

A DMP is linear in its weights, in its initial state and in its goal, and every DoF shares the same dynamics.
So a rollout is one matrix product with the responses of a time grid stacked once (:func:`response_matrix`,
:func:`superpose`); :class:`GridCache` keeps them, and the kernel matrices, per time constant.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

ALPHA_Z = 25.0


@lru_cache(maxsize=64)
def foh_filter(tau, dt, alpha_z, beta_z):
    """Exact first-order-hold discretisation of ``e'' = (-az bz e - az tau e' + f) / tau^2``.

    Returns ``(phi, b_tilde, d_tilde, num, den)``: the discrete state map, the input vector, the direct term
    (equal to the hold correction Gamma_2, since C = I) and the transfer functions of ``(e, e')`` from ``f``.
    """
    from scipy import signal      # here, not at import: loading scipy.signal costs about a second of processor

    a = np.array([[0.0, 1.0], [-alpha_z * beta_z / tau**2, -alpha_z / tau]])
    b = np.array([[0.0], [1.0 / tau**2]])
    phi, b_t, _, d_t, _ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), dt, method="foh")
    num, den = signal.ss2tf(phi, b_t, np.eye(2), d_t)
    return phi, b_t[:, 0], d_t[:, 0], num, den


def integrate(forcing, y0, goal, tau, dt, yd0=None, alpha_z=ALPHA_Z, beta_z=None):
    """Integrate the transformation system (Eq. 1) for a batch of forcing terms.

    Parameters
    ----------
    forcing : ndarray, shape (..., N, d)
        Samples ``f(x(t_n))`` on a uniform grid of step ``dt``.
    y0, goal, yd0 : ndarray, shape (d,) or broadcastable to (..., d)
    tau, dt : float

    Returns
    -------
    y, yd, ydd : ndarray, each of shape (..., N, d)
    """
    f = np.swapaxes(np.asarray(forcing, dtype=float), -1, -2)
    return tuple(np.swapaxes(a, -1, -2) for a in integrate_time_last(f, y0, goal, tau, dt, yd0, alpha_z, beta_z))


def integrate_time_last(f, y0, goal, tau, dt, yd0, alpha_z, beta_z):
    """:func:`integrate` on arrays laid out (..., d, N), time last and contiguous for ``lfilter``."""
    beta_z = alpha_z / 4.0 if beta_z is None else beta_z
    phi, b_t, d_t, num, den = foh_filter(float(tau), float(dt), float(alpha_z), float(beta_z))
    goal = np.asarray(goal, dtype=float)
    e0 = np.broadcast_to(np.asarray(y0, dtype=float) - goal, f.shape[:-1])
    v0 = np.broadcast_to(0.0 if yd0 is None else np.asarray(yd0, dtype=float), f.shape[:-1])
    n = f.shape[-1]
    s0 = np.stack([e0, v0])                   # state (e, e') at sample 0, shape (2, ..., d)
    if n == 1:
        e, yd = s0[0][..., None].copy(), s0[1][..., None].copy()
    else:
        # One exact step of the hold-corrected state w = s - Gamma_2 f gives sample 1.
        col = (2,) + (1,) * (f.ndim - 1)      # broadcasts a 2-vector over the state axis of (2, ..., d)
        w0 = s0 - d_t.reshape(col) * f[..., 0]
        s1 = np.einsum("ij,j...->i...", phi, w0) + b_t.reshape(col) * f[..., 0] + d_t.reshape(col) * f[..., 1]
        # From there the transfer function's recursion gives every sample.  lfilter's transposed direct form
        # II state zi is chosen so that its first two outputs are exactly samples 0 and 1.
        from scipy import signal

        outputs = []
        for row in range(2):
            b0, b1, _ = num[row]
            y0_, y1_, u0, u1 = s0[row], s1[row], f[..., 0], f[..., 1]
            zi = np.stack([y0_ - b0 * u0, y1_ - b0 * u1 - b1 * u0 + den[1] * y0_], axis=-1)
            outputs.append(signal.lfilter(num[row], den, f, axis=-1, zi=zi)[0])
        e, yd = outputs
    # y'' from the transformation system itself, computed in place: (f - az bz e - az tau e') / tau^2
    ydd = np.multiply(e, -alpha_z * beta_z / tau**2)
    ydd += (-alpha_z / tau) * yd
    ydd += f / tau**2
    e += goal[..., None]                      # e is our own buffer: it becomes y
    return e, yd, ydd


def response_matrix(w, w_e, tau, dt, alpha_z, beta_z):
    """The responses ``R`` (n_basis + n_exc + 3, 3 N) of Eq. 1 on one grid, so that a rollout is
    ``[y | y' | y''] = [theta, theta_e, e0, yd0, goal] @ R``.

    Its rows are the integration (:func:`integrate`) of each kernel column of ``W`` and ``W_e`` as a forcing
    term, the zero-forcing responses to a unit initial error and to a unit initial velocity, and the constant
    goal (which adds to y only).
    """
    n = w.shape[0]

    def run(f, e0=0.0, v0=None):            # (rows, N) forcing -> (rows, 3 N): y | y' | y''
        return np.concatenate(integrate_time_last(f, e0, 0.0, tau, dt, v0, alpha_z, beta_z), axis=-1)

    goal_row = np.concatenate([np.ones(n), np.zeros(2 * n)])[None]
    return np.vstack([run(w.T), run(w_e.T) if w_e.size else np.zeros((0, 3 * n)),
                      run(np.zeros((2, n)), np.array([1.0, 0.0]), np.array([0.0, 1.0])), goal_row])


def superpose(responses, theta, theta_e, n_exc, y0, goal, yd0):
    """Positions, velocities and accelerations, each (..., N, d), of weights ``theta`` (..., d, n_basis) and
    ``theta_e`` (..., d, n_exc, or ``None`` for zero), start ``(y0, yd0)`` and goal (d,): one product with the
    :func:`response_matrix` of their grid."""
    batch, d = theta.shape[:-2], theta.shape[-2]
    state = np.broadcast_to(np.stack([y0 - goal, yd0, goal], axis=-1), batch + (d, 3))
    parts = [theta] + ([np.broadcast_to(theta_e, batch + theta_e.shape[-2:])] if theta_e is not None else [])
    if theta_e is None and n_exc:
        parts.append(np.zeros(batch + (d, n_exc)))
    out = np.concatenate(parts + [state], axis=-1) @ responses      # (..., d, 3 N)
    n = out.shape[-1] // 3
    return tuple(np.swapaxes(out[..., i * n:(i + 1) * n], -1, -2) for i in range(3))


class GridCache:
    """The kernel matrices ``(W, W_e)`` and the :func:`response_matrix` of one DMP per time grid, keyed by its
    time constant ``tau``: the rollouts of one DMP (and of its replays at another ``tau``) reuse them.

    Cleared when it holds more than ``MAX_GRIDS`` grids.  The callers pass ``build`` (no arguments, returns
    ``(W, W_e)`` on that grid), used the first time a grid is asked for.
    """

    MAX_GRIDS = 8

    def __init__(self):
        self._grids = {}

    def __len__(self):
        return len(self._grids)

    def kernels(self, tau, build):
        return self._entry(tau, build)["kernels"]

    def responses(self, tau, build, dt, alpha_z, beta_z):
        entry = self._entry(tau, build)
        if "responses" not in entry:
            entry["responses"] = response_matrix(*entry["kernels"], tau, dt, alpha_z, beta_z)
        return entry["responses"]

    def _entry(self, tau, build):
        if tau not in self._grids:
            if len(self._grids) > self.MAX_GRIDS:
                self._grids.clear()
            self._grids[tau] = {"kernels": build()}
        return self._grids[tau]
