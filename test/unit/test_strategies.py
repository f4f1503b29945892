"""Exploration strategies as classes sharing one interface (dmp_learning.core.exploration.Strategy): the registry
names them, and a strategy added to it is all that make_policy, the policy and the learner need."""
import numpy as np
import pytest

from dmp_learning.core import exploration
from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.exploration import REGISTRY, STRATEGIES, Strategy, make_policy
from dmp_learning.core.learning import LearnConfig, Learner


@pytest.fixture(scope="module")
def dmp():
    t = np.linspace(0, 2, 401)
    y, _, _ = minimum_jerk(np.zeros(3), np.array([0.6, -0.4, 0.2]), t)
    return Dmp.fit(t, y, n_basis=8)


def test_the_registry_names_the_paper_s_three_strategies(dmp):
    assert STRATEGIES == ("standard", "relevant", "dual") == tuple(REGISTRY)
    want = {"standard": (exploration.StandardStrategy, 8), "relevant": (exploration.RelevantDirections, 4),
            "dual": (exploration.DualLayer, 4)}
    for name, (cls, n_params) in want.items():
        assert REGISTRY[name] is cls and cls.name == name and issubclass(cls, Strategy)
        policy = make_policy(dmp, name, n_explore=4)
        assert type(policy.strategy) is cls and policy.n_params == n_params
        assert policy.to_dmp(policy.zero_parameters()).metadata["strategy"] == name
    with pytest.raises(TypeError):
        Strategy(dmp)                                # abstract: a strategy says what its parameters do


class FirstKernel(Strategy):
    """A strategy of the test's own: noise on the first kernel of the main layer only."""

    name = "first"

    def _basis(self, dmp, n_explore):
        return dmp.kernel_matrix()[:, :1]

    def latent_change(self, a):
        return a @ np.eye(self.dmp.n_basis)[:1], None


def test_a_registered_strategy_is_all_that_policy_and_learner_need(dmp, monkeypatch):
    monkeypatch.setitem(REGISTRY, "first", FirstKernel)
    learner = Learner(dmp, LearnConfig(strategy="first", coordination="none", variance=100.0, n_rollouts=4,
                                       cma=False))
    assert learner.policy.n_params == 1 and learner.mean.shape == (3, 1)
    eps = learner.ask()
    y, _, _ = learner.policy.rollout(learner.mean + eps)
    learner.tell(eps, np.sum((y - dmp.rollout()[0] - 0.1) ** 2, axis=-1))
    theta, theta_e = learner.weights()
    assert theta_e is None and np.any(theta[:, 0] != dmp.theta[:, 0])
    np.testing.assert_array_equal(theta[:, 1:], dmp.theta[:, 1:])
    assert learner.to_dmp().metadata["strategy"] == "first"
