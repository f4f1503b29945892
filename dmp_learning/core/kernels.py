"""Canonical system and normalised Gaussian kernels (Colome & Torras, Eqs. 2, 4 and 5).

Conventions used throughout the package
---------------------------------------
* ``tau`` is the movement's time constant in seconds (by default its duration).  The phase obeys
  ``tau * dx/dt = -alpha_x * x`` (the paper's x' = -alpha_x x / tau), so ``x(t) = exp(-alpha_x t / tau)``.
* Kernel centres are placed uniformly **in time** over ``[0, tau]`` and mapped to phase,
  ``c_i = exp(-alpha_x t_i / tau)``.  The phase decays exponentially, so equally spaced centres in x would crowd
  the end of the movement; equally spaced in time gives every part of the motion the same resolution.
* Widths: ``phi_i(x) = exp(-0.5 (x - c_i)^2 / d_i)`` with ``d_i`` a variance chosen so that neighbouring
  kernels cross at ``overlap`` (``OVERLAP`` = 0.6 by default) of their peak,
  ``d_i = (Delta c_i / 2)^2 / (2 ln(1/overlap))``,
  ``Delta c_i`` the phase distance to the next centre (the last kernel reuses its left neighbour's spacing).
* ``alpha_x = 2`` by default: the phase falls to ``exp(-2) = 0.135`` at ``t = tau``, so the kernels (which are
  multiplied by x, Eq. 2) keep a usable gain until the end of the movement.
"""
from __future__ import annotations

import numpy as np

from .validation import count

ALPHA_X = 2.0
#: Height at which neighbouring kernels cross.  0.6 rather than 0.5: on the 7-DoF benchmark demonstration it
#: reproduces 3x more accurately (8.0e-5 against 2.56e-4 rad RMS, benchmarks/bench_dmp.py), and W^T W stays
#: well conditioned (condition number 203 against 144).
OVERLAP = 0.6


def phase(t, tau, alpha_x=ALPHA_X):
    """Phase of the canonical system, ``x(t) = exp(-alpha_x t / tau)`` (solution of x' = -alpha_x x / tau).

    Parameters
    ----------
    t : array_like
        Times in seconds measured from the start of the movement.
    tau : float
        Time constant (s), > 0.
    alpha_x : float
        Decay rate of the phase, > 0.
    """
    if not tau > 0:
        raise ValueError(f"tau must be a positive number of seconds, got {tau!r}")
    if not alpha_x > 0:
        raise ValueError(f"alpha_x must be positive, got {alpha_x!r}")
    return np.exp(-alpha_x * np.asarray(t, dtype=float) / tau)


def kernel_centres_widths(n_basis, alpha_x=ALPHA_X, overlap=OVERLAP):
    """Centres ``c_i`` and widths (variances) ``d_i`` of ``n_basis`` Gaussians in phase space.

    The rule (module docstring): centres uniform in normalised time ``s = t / tau`` in [0, 1], widths such that
    neighbours cross at ``overlap`` of their peak.  Depends on the duration only through ``tau``, so the same
    kernels serve any time scaling.
    """
    n_basis = count(n_basis, "n_basis")
    if not 0.0 < overlap < 1.0:
        raise ValueError(f"overlap must be in (0, 1), got {overlap!r}")
    if n_basis == 1:
        return np.array([np.exp(-alpha_x * 0.5)]), np.array([0.25])
    c = np.exp(-alpha_x * np.linspace(0.0, 1.0, n_basis))
    spacing = np.abs(np.diff(c))
    spacing = np.append(spacing, spacing[-1])
    d = (spacing / 2.0) ** 2 / (2.0 * np.log(1.0 / overlap))
    return c, d


def gaussians(x, centres, widths):
    """Unnormalised Gaussians ``phi_i(x) = exp(-0.5 (x - c_i)^2 / d_i)``, shape ``x.shape + (n_basis,)``."""
    return np.moveaxis(_gaussians_by_kernel(x, centres, widths), 0, -1)


def _gaussians_by_kernel(x, centres, widths):
    """:func:`gaussians` laid out kernel first, shape ``(n_basis,) + x.shape``, each kernel's row contiguous.

    One kernel's values over all phases are then contiguous, so every elementwise step runs over long rows
    (on a 10,000-sample grid this is about twice as fast as the phase-first layout), and the transposed view
    that :func:`kernel_matrix` returns is what the products ``Theta W^T`` and ``W^T W`` read directly.
    """
    x = np.asarray(x, dtype=float)
    centres = np.asarray(centres, dtype=float)
    scale = (-0.5 / np.asarray(widths, dtype=float)).reshape(centres.shape + (1,) * x.ndim)
    a = np.subtract.outer(centres, x)                             # one buffer, updated in place below
    a *= a
    a *= scale
    # Far from a centre the exponent reaches -1e4 and exp() would return denormals, which are slow to compute
    # and slow every later product with W.  exp(-300) ~ 5e-131 is zero next to any other kernel, and products
    # of two such values stay normal numbers (no denormals in W^T W either).
    np.maximum(a, -300.0, out=a)
    return np.exp(a, out=a)


def _normalised_times(x, centres, widths, factor):
    """``phi_i(x) / sum_j phi_j(x) * factor(x)``, kernel first, shape ``(n_basis,) + x.shape``."""
    phi = _gaussians_by_kernel(x, centres, widths)
    # Exponent underflow far from every centre cannot happen with the overlap rule on x in (0, 1], but guard
    # against a sum of zero so that an unusual width never yields NaN.
    total = phi.sum(axis=0)
    phi *= factor / np.where(total > 0.0, total, 1.0)            # normalisation and factor in one pass
    return phi


def basis(x, centres, widths):
    """Normalised kernels times phase, Eq. 2: ``g_i(x) = phi_i(x) / sum_j phi_j(x) * x``."""
    x = np.asarray(x, dtype=float)
    return np.moveaxis(_normalised_times(x, centres, widths, x), 0, -1)


def excitation_basis(x, centres, widths):
    """Second-layer kernels of the dual-layer excitation, Eq. 5: ``phi_i / sum_j phi_j * x (1 - x)^2``.

    The ``(1 - x)^2`` factor vanishes at the start of motion (x = 1), so exploring these weights cannot cause a
    jump in acceleration there.
    """
    x = np.asarray(x, dtype=float)
    return np.moveaxis(_normalised_times(x, centres, widths, x * (1.0 - x) ** 2), 0, -1)


def kernel_matrix(x, centres, widths):
    """Kernel matrix ``W`` of Eq. 4, shape ``(N_t, N_f)``: row i holds ``g(x_i)``.

    A transposed view of a kernel-first array (Fortran order): each kernel's column is contiguous.
    """
    return basis(np.asarray(x, dtype=float).reshape(-1), centres, widths)


def relevant_directions(W, n_directions):
    """The ``M`` leading right singular vectors of ``W`` (Sec. II-A), as columns of an ``(N_f, M)`` matrix.

    Signs are fixed deterministically (largest-magnitude entry of each vector positive) so that the same
    kernels always give the same directions.  Returns ``(V_M, sigma)`` with all singular values ``sigma``.
    """
    W = np.asarray(W, dtype=float)
    n_directions = count(n_directions, "n_directions", high=W.shape[1])
    _, sigma, vt = np.linalg.svd(W, full_matrices=False)
    v = vt[:n_directions].T
    return fix_signs(v), sigma


def fix_signs(columns):
    """Flip each column so that its largest-magnitude entry is positive (a deterministic SVD sign)."""
    columns = np.array(columns, dtype=float)
    idx = np.argmax(np.abs(columns), axis=0)
    signs = np.sign(columns[idx, np.arange(columns.shape[1])])
    signs[signs == 0] = 1.0
    return columns * signs
