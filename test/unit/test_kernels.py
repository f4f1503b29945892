import numpy as np
import pytest

from dmp_learning.core import kernels


def test_phase_solves_canonical_system():
    t = np.linspace(0, 2, 2001)
    x = kernels.phase(t, tau=2.0, alpha_x=3.0)
    # x' = -alpha_x x / tau, checked by central differences
    dxdt = np.gradient(x, t)
    assert np.allclose(dxdt[1:-1], -3.0 * x[1:-1] / 2.0, rtol=1e-4)
    assert x[0] == 1.0


def test_centres_uniform_in_time_and_neighbours_cross_at_overlap():
    c, d = kernels.kernel_centres_widths(8, alpha_x=2.0, overlap=0.5)
    times = -np.log(c) / 2.0
    assert np.allclose(np.diff(times), 1.0 / 7)
    mid = 0.5 * (c[2] + c[3])
    phi = kernels.gaussians(mid, c, d)
    assert phi[2] == pytest.approx(0.5, rel=1e-9)


def test_basis_is_normalised_times_phase():
    c, d = kernels.kernel_centres_widths(10)
    x = np.linspace(0.1, 1.0, 50)
    g = kernels.basis(x, c, d)
    assert np.allclose(g.sum(axis=1), x)


def test_excitation_basis_vanishes_at_start_of_motion():
    c, d = kernels.kernel_centres_widths(5)
    assert np.all(kernels.excitation_basis(1.0, c, d) == 0.0)
    ge = kernels.excitation_basis(np.array([0.9, 0.5]), c, d)
    assert np.all(ge.sum(axis=-1) > 0)
    assert np.allclose(ge.sum(axis=-1), [0.9 * 0.01, 0.5 * 0.25])


def test_relevant_directions_orthonormal_and_leading():
    c, d = kernels.kernel_centres_widths(30)
    x = kernels.phase(np.linspace(0, 20, 1001), 20.0)
    W = kernels.kernel_matrix(x, c, d)
    assert W.shape == (1001, 30)
    V, sigma = kernels.relevant_directions(W, 10)
    assert V.shape == (30, 10)
    assert np.allclose(V.T @ V, np.eye(10), atol=1e-12)
    assert np.all(np.diff(sigma) <= 0)
    # the chosen directions capture exactly the leading singular values: ||W v_s|| = sigma_s
    assert np.allclose(np.linalg.norm(W @ V, axis=0), sigma[:10])


@pytest.mark.parametrize("bad", [0, 31, 2.5])
def test_relevant_directions_rejects_bad_count(bad):
    W = np.random.default_rng(0).random((100, 30))
    with pytest.raises(ValueError, match="n_directions"):
        kernels.relevant_directions(W, bad)


def test_bad_kernel_arguments_name_the_argument():
    with pytest.raises(ValueError, match="n_basis"):
        kernels.kernel_centres_widths(0)
    with pytest.raises(ValueError, match="tau"):
        kernels.phase([0, 1], tau=0)
