"""Coordination matrices (Sec. III): PCA of the forcing term (Eqs. 6-9), coaching (III-C), CMU (Algorithm 1).

The forcing term of ``d`` DoF is ``f_co(x) = K_co Theta g(x)`` (Eq. 7) with ``K_co`` (d x r) and ``Theta``
(r x N_f).

Completion of a rank-deficient PCA
    When the mean-subtracted forcing matrix has rank ``m < r`` (the via-point demonstration moves every joint
    identically: rank 1), the remaining ``r - m`` columns are completed deterministically by pivoted
    Gram-Schmidt on the canonical basis: repeatedly take the unit vector ``e_j`` with the largest residual
    after projection onto the columns so far (the lowest ``j`` among ties), orthogonalise and normalise it.
    The result has orthonormal columns, spans the demonstrated directions first and then whole joints, and
    does not depend on LAPACK's arbitrary choice of null-space vectors.  Signs of all columns are fixed so
    that their largest-magnitude entry is positive.

Direction of the DoF-dropping test
    Algorithm 1 drops the last column when ``sigma_1 / sigma_r > eta`` (the r-th direction carries little of
    the weighted excitation); the text of Sec. III-E states the inequality the other way round, which would
    drop directions exactly when they matter.  This module follows Algorithm 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels import fix_signs
from .validation import count, finite_array, positive


def centred(forcing_rows):
    """Eq. 8: subtract each DoF's mean over time from a (d x N) forcing matrix."""
    f = np.asarray(forcing_rows, dtype=float)
    return f - f.mean(axis=1, keepdims=True)


def numerical_rank(sigma, shape):
    """Number of singular values above ``max(shape) * eps * sigma_1`` (numpy's matrix_rank rule)."""
    if sigma.size == 0 or sigma[0] == 0:
        return 0
    return int(np.count_nonzero(sigma > max(shape) * np.finfo(float).eps * sigma[0]))


def complete_basis(columns, r):
    """Extend orthonormal ``columns`` (d x m) to ``r`` orthonormal columns (rule in the module docstring)."""
    columns = np.asarray(columns, dtype=float)
    d = columns.shape[0]
    basis = [c for c in columns.T]
    while len(basis) < r:
        q = np.array(basis).T if basis else np.zeros((d, 0))
        residual = np.eye(d) - q @ (q.T @ np.eye(d))
        norms = np.linalg.norm(residual, axis=0)
        j = int(np.argmax(norms > norms.max() - 1e-12))    # the lowest index among the largest residuals
        v = residual[:, j]
        v = v - q @ (q.T @ v)                               # re-orthogonalise once for accuracy
        basis.append(v / np.linalg.norm(v))
    return np.array(basis[:r]).T


def pca(forcing_rows, r):
    """PCA of a forcing matrix (d x N): ``K_co = [u_1 .. u_r]`` (Eq. 9) and all singular values.

    Returns ``(k_co, sigma)``; ``k_co`` has orthonormal columns, completed as documented when the data has
    rank below ``r``.
    """
    f = finite_array(forcing_rows, "forcing", ndim=2)
    d = f.shape[0]
    r = count(r, "r", high=d)
    u, sigma, _ = np.linalg.svd(centred(f), full_matrices=False)
    m = min(numerical_rank(sigma, f.shape), r)
    k_co = fix_signs(complete_basis(u[:, :m], r))
    sigma_full = np.zeros(d)
    sigma_full[: sigma.size] = sigma
    return k_co, sigma_full


def coordination_matrix(dmp, demonstrations, r):
    """``K_co`` of rank ``r`` for ``dmp`` from one or more demonstrations (Sec. III-B; coaching, Sec. III-C).

    Parameters
    ----------
    dmp : Dmp
        Gives the DMP constants used in Eq. 3.
    demonstrations : list of (y, yd, ydd)
        Each an (N_i, d) triple sampled like the DMP's own grid.  The first is normally the demonstration
        the DMP was fitted to; further ones are coaching demonstrations in which a teacher moved extra joints.
        Each one's forcing term (Eq. 3, with its own last sample as goal and its own duration as tau, all
        sampled at the DMP's dt) is centred separately, then all are
        concatenated along time before the PCA, so every demonstration contributes its own variation.
    r : int
    """
    blocks = []
    for i, demo in enumerate(demonstrations):
        y, yd, ydd = (finite_array(a, f"demonstrations[{i}]", ndim=2) for a in demo)
        if y.shape[1] != dmp.n_dof or yd.shape != y.shape or ydd.shape != y.shape:
            raise ValueError(f"demonstrations[{i}] must be three arrays of shape (N, {dmp.n_dof}), got "
                             f"{y.shape}, {yd.shape}, {ydd.shape}")
        blocks.append(centred(dmp.forcing_target(y, yd, ydd, goal=y[-1], tau=(len(y) - 1) * dmp.dt).T))
    if not blocks:
        raise ValueError("demonstrations must hold at least one (y, yd, ydd) triple")
    return pca(np.hstack(blocks), r)[0]


def reconstruction_error(forcing_rows, k_co):
    """``||F_bar - K_co K_co^T F_bar||_F^2``: energy of the centred forcing term outside span(K_co)."""
    f = centred(forcing_rows)
    return float(np.sum((f - k_co @ (k_co.T @ f)) ** 2))


@dataclass
class CmuResult:
    """Outcome of one Coordination Matrix Update."""

    k_co: np.ndarray      # (d, r_new)
    f_co: np.ndarray      # (d, N) filtered excitation, the "previous F_co" of the next update
    sigma: np.ndarray     # (d,) singular values of the centred, filtered excitation
    dropped: bool         # whether r decreased by one

    @property
    def r(self):
        return self.k_co.shape[1]


def weighted_excitation(probs, forcing):
    """Eq. 10: ``F_co^new[j, i] = sum_k f^k_(i, j) P_i^k`` from probabilities (K x N) and forcing (K x N x d)."""
    return np.einsum("kn,knd->dn", probs, forcing)


def cmu_step(probs, forcing, f_co, r, eta, alpha, r_min=1):
    """Algorithm 1 (CMU): new coordination matrix of dimension ``r`` or ``r - 1``.

    Parameters
    ----------
    probs : ndarray (K, N)
        PI2 probabilities of the rollouts per timestep.
    forcing : ndarray (K, N, d)
        Excitation functions of the rollouts.
    f_co : ndarray (d, N)
        Previous filtered excitation (initially the demonstration's forcing term).
    r : int
        Current dimension.
    eta : float
        DoF-discarding threshold on ``sigma_1 / sigma_r``.
    alpha : float in (0, 1]
        Filter weight of the new excitation (step 3).
    r_min : int
        Never go below this dimension.

    The caller reassigns the weights with ``Theta_new = pinv(K_new) K_co Theta`` (step 10), see
    :meth:`dmp_learning.core.exploration.Policy.reassign`.
    """
    eta = positive(eta, "eta")
    alpha = float(alpha)
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
    f_new = alpha * weighted_excitation(probs, forcing) + (1.0 - alpha) * np.asarray(f_co, dtype=float)
    d = f_new.shape[0]
    r = count(r, "r", high=d)
    # The completed basis is built column by column, so its first r_new columns are pca(f_new, r_new).
    k_full, sigma = pca(f_new, d)
    ratio = np.inf if sigma[r - 1] == 0 else sigma[0] / sigma[r - 1]
    dropped = bool(ratio > eta and r > max(1, r_min))
    r_new = r - 1 if dropped else r
    return CmuResult(k_co=k_full[:, :r_new], f_co=f_new, sigma=sigma, dropped=dropped)
