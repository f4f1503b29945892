"""The parts of the DMP package (dmp_learning.core.dmp): the forcing term of Eqs. 2 and 5, the exact response of
Eq. 1 superposed per grid, and the names the package exports (test_layers checks that the rest of the package
imports them from there, never from the private modules)."""
import numpy as np

import dmp_learning.core.dmp as dmp_pkg
from dmp_learning.core import kernels
from dmp_learning.core.dmp import Dmp, ForcingTerm, integrate, minimum_jerk


def dual_dmp():
    t = np.linspace(0, 1.5, 301)
    y, _, _ = minimum_jerk(np.array([0.0, 0.4]), np.array([0.8, -0.3]), t)
    y = y + 0.05 * np.sin(np.pi * t / t[-1])[:, None] ** 2 * np.array([1.0, -2.0])
    return Dmp.fit(t, y, n_basis=12, n_exc=4)


def test_forcing_term_is_theta_g_plus_theta_e_g_e():
    """Eq. 2's main layer plus Eq. 5's second layer, from the kernels themselves; the DMP's forcing is that."""
    rng = np.random.default_rng(0)
    term = ForcingTerm(2, 6, 3)
    x = kernels.phase(np.linspace(0.0, 1.0, 51), 1.0)
    theta, theta_e = rng.normal(size=(2, 6)), rng.normal(size=(2, 3))
    c, w = kernels.kernel_centres_widths(6)
    c_e, w_e = kernels.kernel_centres_widths(3)
    expected = theta @ kernels.basis(x, c, w).T + theta_e @ kernels.excitation_basis(x, c_e, w_e).T
    got = term.evaluate(theta, theta_e, term.kernel_matrix(x), term.excitation_matrix(x))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    dmp = dual_dmp()
    th, th_e = rng.normal(size=(3,) + dmp.theta.shape), rng.normal(size=dmp.theta_e.shape)
    x = dmp.phase()
    expected = (th @ kernels.basis(x, dmp.forcing_term.centres, dmp.forcing_term.widths).T
                + th_e @ kernels.excitation_basis(x, dmp.forcing_term.exc_centres, dmp.forcing_term.exc_widths).T)
    np.testing.assert_allclose(dmp.forcing(th, th_e), np.swapaxes(expected, -1, -2), rtol=0, atol=1e-10)


def test_rollout_superposes_the_exact_responses_of_both_layers_start_and_goal():
    """A rollout is one product with the stacked responses of its grid: it must equal integrating Eq. 1 with
    the forcing of both layers, from another start and initial velocity, towards another goal, at another tau."""
    rng = np.random.default_rng(1)
    dmp = dual_dmp()
    theta = dmp.theta + rng.normal(scale=20.0, size=(3,) + dmp.theta.shape)
    theta_e = rng.normal(scale=40.0, size=(3,) + dmp.theta_e.shape)
    y0, goal, yd0, tau = dmp.y0 + [0.1, -0.2], dmp.goal + [-0.3, 0.2], np.array([0.5, -0.4]), 1.3 * dmp.tau
    got = dmp.rollout(theta, theta_e, y0=y0, goal=goal, yd0=yd0, tau=tau)
    want = integrate(dmp.forcing(theta, theta_e, tau=tau), y0, goal, tau, dmp.dt, yd0, dmp.alpha_z, dmp.beta_z)
    for name, a, b in zip(("y", "yd", "ydd"), got, want):
        assert a.shape == (3, dmp._steps_for(tau), 2)
        err = np.max(np.abs(a - b))
        assert err <= 1e-9 * (1 + np.max(np.abs(b))), f"{name} differs from integrate() by {err:.3g}"


def test_every_grid_gets_its_own_responses_and_the_cache_stays_bounded():
    dmp = dual_dmp()
    taus = [dmp.tau * s for s in (1.0, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9, 2.1, 2.3, 2.5)] + [dmp.tau * 0.7]
    for tau in taus:
        y, _, _ = dmp.rollout(tau=tau)
        ref = integrate(dmp.forcing(tau=tau), dmp.y0, dmp.goal, tau, dmp.dt, dmp.yd0)[0]
        assert y.shape == ref.shape and np.max(np.abs(y - ref)) < 1e-9, tau
        assert len(dmp._grids()) <= dmp._grids().MAX_GRIDS + 1


def test_the_package_exports_its_api():
    names = {"Dmp", "ForcingTerm", "integrate", "fit_weights", "minimum_jerk", "differentiate", "ALPHA_Z",
             "FORMAT_VERSION"}
    assert names <= set(dmp_pkg.__all__) and all(hasattr(dmp_pkg, n) for n in dmp_pkg.__all__)
