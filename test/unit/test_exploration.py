import numpy as np
import pytest

from dmp_learning.core.coordination import pca
from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.exploration import make_policy


@pytest.fixture(scope="module")
def dmp():
    t = np.linspace(0, 4, 801)
    y, yd, ydd = minimum_jerk(np.zeros(4), np.array([1.0, -0.5, 0.3, 0.8]), t)
    y = y + 0.2 * np.sin(np.pi * t / 4)[:, None] ** 2 * np.array([1.0, 0.0, -1.0, 0.5])
    return Dmp.fit(t, y, n_basis=20)


def test_zero_parameters_reproduce_the_demonstration(dmp):
    for strategy in ("standard", "relevant", "dual"):
        policy = make_policy(dmp, strategy, n_explore=5)
        y, _, _ = policy.rollout(policy.zero_parameters())
        assert np.allclose(y, dmp.rollout()[0], atol=1e-12), strategy


def test_standard_noise_reaches_every_weight(dmp):
    policy = make_policy(dmp, "standard")
    a = np.random.default_rng(0).normal(size=(3,) + policy.zero_parameters().shape)
    theta, theta_e = policy.weights(a)
    assert theta.shape == (3, 4, 20) and theta_e is None
    assert np.allclose(theta - dmp.theta, a)


def test_relevant_noise_lies_in_the_leading_directions(dmp):
    policy = make_policy(dmp, "relevant", n_explore=5)
    assert policy.n_params == 5
    a = np.random.default_rng(1).normal(size=(3, 4, 5))
    theta, _ = policy.weights(a)
    delta = theta - dmp.theta                               # theta_e - theta = sum_s eps_s v_s per DoF
    v = policy.directions
    assert np.allclose(v.T @ v, np.eye(5))
    assert np.allclose(delta @ v @ v.T, delta, atol=1e-10)
    assert np.allclose(delta @ v, a)


def test_dual_explores_only_the_second_layer(dmp):
    policy = make_policy(dmp, "dual", n_explore=5)
    a = np.random.default_rng(2).normal(scale=10.0, size=(2, 4, 5))
    theta, theta_e = policy.weights(a)
    assert np.allclose(theta, dmp.theta) and np.allclose(theta_e, a)
    y, yd, ydd = policy.rollout(a)
    y0, _, ydd0 = dmp.rollout()
    assert not np.allclose(y, y0)
    # Eq. 5's x (1 - x)^2 factor: no change of acceleration at the start of motion
    assert np.allclose(ydd[:, 0], ydd0[0])


def test_coordination_keeps_exploration_in_span_of_k_co(dmp):
    k_co, _ = pca(dmp.forcing().T, 2)
    for strategy in ("standard", "relevant", "dual"):
        policy = make_policy(dmp, strategy, n_explore=5, k_co=k_co)
        assert policy.r == 2
        a = np.random.default_rng(3).normal(size=(3, 2, policy.n_params))
        f = policy.forcing(a) - policy.forcing(policy.zero_parameters())
        assert np.allclose(f - f @ k_co @ k_co.T, 0, atol=1e-8), strategy


def test_bad_strategy_and_shapes(dmp):
    with pytest.raises(ValueError, match="strategy must be one of"):
        make_policy(dmp, "random")
    with pytest.raises(ValueError, match="k_co must have shape"):
        make_policy(dmp, "standard", k_co=np.eye(5))
    with pytest.raises(ValueError, match="n_explore"):
        make_policy(dmp, "relevant", n_explore=21)
    policy = make_policy(dmp, "relevant", n_explore=5)
    with pytest.raises(ValueError, match=r"parameters must have shape \(K, 4, 5\)"):
        policy.weights(np.zeros((4, 20)))


@pytest.fixture(scope="module")
def dual_model(dmp):
    """A model as a dual run leaves it (learned.yaml): a second layer with non-zero weights."""
    from dataclasses import replace
    theta_e = np.random.default_rng(7).normal(scale=40.0, size=(dmp.n_dof, 6))
    return replace(dmp, theta_e=theta_e)


def coordination_matrix_named(model, coordination):
    d = model.n_dof
    if coordination == "identity":
        return np.eye(d)
    if coordination == "pca2":
        return pca(model.forcing().T, 2)[0]
    # an explicit, coaching-like K_co that is not a PCA of the model
    return np.linalg.qr(np.random.default_rng(8).normal(size=(d, 3)))[0]


@pytest.mark.parametrize("strategy", ["standard", "relevant", "dual"])
@pytest.mark.parametrize("coordination", ["identity", "pca2", "explicit"])
@pytest.mark.parametrize("off_span", ["keep", "project"])
def test_zero_exploration_is_the_model_or_its_projection(dual_model, strategy, coordination, off_span):
    """At A = 0 every strategy executes the model it is given, both layers included, with ``keep``; with
    ``project`` both layers are the model's projected onto span(K_co) (Eq. 7 for the whole forcing term)."""
    k_co = coordination_matrix_named(dual_model, coordination)
    policy = make_policy(dual_model, strategy, n_explore=5, k_co=None if coordination == "identity" else k_co,
                         off_span=off_span)
    project = (lambda w: k_co @ k_co.T @ w) if off_span == "project" else (lambda w: w)
    want_theta, want_e = project(dual_model.theta), project(dual_model.theta_e)
    if coordination == "identity" or off_span == "keep":
        reference = dual_model.rollout()                          # the model itself
    else:
        reference = dual_model.rollout(want_theta, want_e)
        assert not np.allclose(reference[0], dual_model.rollout()[0], atol=1e-3)   # another motion
    got = policy.rollout(policy.zero_parameters())
    for name, a, b in zip(("y", "yd", "ydd"), got, reference):
        err = np.max(np.abs(a - b))
        assert err <= 1e-9 * (1 + np.max(np.abs(b))), f"{name} differs from the expected rollout by {err:.3g}"
    theta, theta_e = policy.weights(policy.zero_parameters())
    assert np.allclose(theta, want_theta, rtol=0, atol=1e-9)
    # a weight set without theta_e stands for the model's own second layer (every executor runs that; test_run.py
    # executes these weights): sent so when the strategy does not explore it and it is exactly the model's
    if strategy == "dual":
        assert theta_e is not None
    elif coordination == "identity":
        assert theta_e is None
    executed_e = dual_model.theta_e if theta_e is None else theta_e
    assert np.allclose(executed_e, want_e, rtol=0, atol=1e-9)
    back = policy.to_dmp(policy.zero_parameters())
    assert np.allclose(back.theta_e, want_e, rtol=0, atol=1e-9)
    assert np.allclose(back.rollout()[0], reference[0], rtol=0, atol=1e-9)
