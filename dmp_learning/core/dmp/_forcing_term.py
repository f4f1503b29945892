"""The forcing term of a DMP, ``f(x) = Theta g(x) [+ Theta_e g_e(x)]`` (Colome & Torras, Eqs. 2 and 5).

``g(x)`` holds the ``n_basis`` normalised Gaussian kernels times the phase (Eq. 2) and ``g_e(x)`` the ``n_exc``
kernels of the dual-layer excitation, which carry ``x (1 - x)^2`` instead of ``x`` (Eq. 5).  Row ``j`` of the
weights ``Theta`` (d x n_basis) and ``Theta_e`` (d x n_exc) drives DoF ``j``.  On a time grid of phases
``x_1..x_N`` the kernels become the matrices ``W`` (N x n_basis, Eq. 4) and ``W_e`` (N x n_exc), and
``f = Theta W^T + Theta_e W_e^T``.  The kernels themselves and the canonical system ``x(t)`` are
:mod:`dmp_learning.core.kernels`.
"""
from __future__ import annotations

import numpy as np

from .. import kernels


class ForcingTerm:
    """The two kernel layers of a d-DoF DMP and the forcing term they make with given weights.

    Parameters
    ----------
    n_dof, n_basis, n_exc : int
        DoF, kernels of the main layer (Eq. 2) and of the dual-layer excitation (Eq. 5; 0: no second layer).
    alpha_x, overlap : float
        Phase decay and kernel crossing height, as :func:`dmp_learning.core.kernels.kernel_centres_widths`.
    """

    def __init__(self, n_dof, n_basis, n_exc=0, alpha_x=kernels.ALPHA_X, overlap=kernels.OVERLAP):
        self.n_dof, self.n_basis, self.n_exc = int(n_dof), int(n_basis), int(n_exc)
        self.centres, self.widths = kernels.kernel_centres_widths(n_basis, alpha_x, overlap)
        if self.n_exc:
            self.exc_centres, self.exc_widths = kernels.kernel_centres_widths(n_exc, alpha_x, overlap)
        else:
            self.exc_centres = self.exc_widths = np.zeros(0)

    def kernel_matrix(self, x):
        """``W`` of Eq. 4 at the phases ``x`` (N,): row i holds ``g(x_i)``, shape (N, n_basis)."""
        return kernels.kernel_matrix(x, self.centres, self.widths)

    def excitation_matrix(self, x):
        """``W_e`` at the phases ``x`` (N,): row i holds ``g_e(x_i)`` of Eq. 5, shape (N, n_exc)."""
        if not self.n_exc:
            return np.zeros((np.size(x), 0))
        return kernels.excitation_basis(x, self.exc_centres, self.exc_widths)

    def check_weights(self, theta, theta_e):
        """``(theta, theta_e)`` checked for shape, single ``(d, n)`` or batch ``(K, d, n)``, and finiteness.

        ``theta_e`` comes back ``None`` when there is no second layer (it must then be ``None`` or empty).
        """
        theta = np.asarray(theta, dtype=float)
        shape = (self.n_dof, self.n_basis)
        if theta.shape[-2:] != shape or theta.ndim > 3:
            raise ValueError(f"theta must have shape {shape} or (K, {self.n_dof}, {self.n_basis}), "
                             f"got {theta.shape}")
        if self.n_exc:
            theta_e = np.asarray(theta_e, dtype=float)
            if theta_e.shape[-2:] != (self.n_dof, self.n_exc):
                raise ValueError(f"theta_e must have shape {(self.n_dof, self.n_exc)} or (K, {self.n_dof}, "
                                 f"{self.n_exc}), got {theta_e.shape}")
        elif theta_e is not None and np.size(theta_e):
            raise ValueError("theta_e was given but this DMP has no excitation layer (n_exc = 0)")
        else:
            theta_e = None
        for name, w in (("theta", theta), ("theta_e", theta_e)):
            if w is not None and not np.all(np.isfinite(w)):
                raise ValueError(f"{name} must be finite: NaN or infinite weights found")
        return theta, theta_e

    @staticmethod
    def evaluate(theta, theta_e, w, w_e):
        """``f = Theta W^T [+ Theta_e W_e^T]``, time last: shape (..., d, N) for weights (..., d, n)."""
        f = theta @ w.T
        if theta_e is not None:
            f = f + theta_e @ w_e.T
        return f
