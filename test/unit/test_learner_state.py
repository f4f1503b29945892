"""What a learner gives for a checkpoint (``Learner.state``) and takes back (``Learner.restore``)."""
from dataclasses import replace

import numpy as np
import pytest

from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.core.updaters import OPTIMIZERS
from samples import three_joint_dmp


@pytest.fixture(scope="module")
def dmp():
    return three_joint_dmp()


def costs_of(learner, eps):
    """Immediate costs (K x N) of the rollouts ``mean + eps``: distance of the last step from a target."""
    y, _, ydd = learner.policy.rollout(learner.mean + eps)
    c = 1e-6 * np.sum(ydd**2, axis=-1)
    c[..., -1] += 10 * np.sum((y[..., -1, :] - [0.7, -0.3, 0.25]) ** 2, axis=-1)
    return c


def trained(dmp, optimizer="pi2", updates=4, **kw):
    cfg = LearnConfig(**{**dict(strategy="dual", n_explore=4, coordination="cmu", off_span="keep", eta=1.5,
                                variance=30.0, cma=optimizer == "pi2", n_rollouts=5, seed=2,
                                optimizer=optimizer), **kw})
    learner = Learner(dmp, cfg)
    for _ in range(updates):
        eps = learner.ask()
        learner.tell(eps, costs_of(learner, eps))
    return learner


@pytest.mark.parametrize("optimizer", OPTIMIZERS)
def test_a_learner_restored_from_a_state_continues_as_the_original(dmp, optimizer):
    """After CMU drops and offset changes, a fresh learner given the state draws the same noise and makes the
    same updates as the learner it came from."""
    original = trained(dmp, optimizer)
    assert original.r < 3 and np.any(original.policy.offset_e)      # the state holds a remapped, shifted policy
    copy = Learner(dmp, original.config)
    copy.restore(original.state())
    assert copy.r == original.r
    for a, b in zip(copy.weights(), original.weights()):
        assert np.array_equal(a, b)
    for _ in range(3):
        eps_a, eps_b = original.ask(), copy.ask()
        assert np.array_equal(eps_a, eps_b)
        original.tell(eps_a, costs_of(original, eps_a))
        copy.tell(eps_b, costs_of(copy, eps_b))
    assert np.array_equal(copy.mean, original.mean) and np.array_equal(copy.f_co, original.f_co)
    assert np.array_equal(copy.policy.k_co, original.policy.k_co)


ARRAYS = ("k_co", "theta0", "theta0_e", "offset", "offset_e")


def held(learner):
    """Copies of what the learner holds: the policy's arrays, ``f_co`` and the updater's mean."""
    return {**{n: np.array(getattr(learner.policy, n)) for n in ARRAYS}, "f_co": np.array(learner.f_co),
            "mean": np.array(learner.mean)}


def test_state_and_restore_copy_so_learner_and_state_share_no_array(dmp):
    learner = trained(dmp, updates=2)
    kept = held(learner)
    state = learner.state()
    for name in (*ARRAYS, "f_co"):
        state[name][...] = 7.0
    state["updater"]["mean"][...] = 7.0
    for name, value in held(learner).items():                # writing into the state left the learner alone
        assert np.array_equal(value, kept[name]), name
    back = Learner(dmp, learner.config)
    state = learner.state()
    back.restore(state)
    for name in (*ARRAYS, "f_co"):
        state[name][...] = 7.0
    state["updater"]["mean"][...] = 7.0
    for name, value in held(back).items():                   # nor the restored learner
        assert np.array_equal(value, kept[name]), name


def test_a_state_of_another_optimiser_or_model_is_refused_and_changes_nothing(dmp):
    state = trained(dmp, "cmaes", updates=2).state()
    learner = Learner(dmp, trained(dmp, updates=0).config)
    mean, k_co = learner.mean.copy(), learner.policy.k_co.copy()
    with pytest.raises(ValueError, match="optimizer: the checkpoint was written by a 'cmaes' run, this run uses 'pi2'"):
        learner.restore(state)
    other = trained(dmp, updates=1, strategy="standard").state()      # 8 parameters per latent DoF, not 4
    with pytest.raises(ValueError, match=r"another model or strategy: its parameters have shape \(\d, 8\), "
                                         r"this run's \(3, 4\)"):
        learner.restore(other)
    assert np.array_equal(learner.mean, mean) and np.array_equal(learner.policy.k_co, k_co)


def test_a_state_without_the_fixed_parts_takes_them_from_the_model(dmp):
    """A state saved before the fixed parts were: the main layer's latent weights are the saved ones, its fixed
    part and the second layer the model's (``off_span="project"``: a projection has no fixed part)."""
    dmp = replace(dmp, theta_e=np.random.default_rng(5).normal(size=(3, 4)))      # a second layer of its own
    learner = trained(dmp, off_span="project")
    state = {k: v for k, v in learner.state().items() if k not in ("theta0_e", "offset", "offset_e")}
    back = Learner(dmp, learner.config)
    back.restore(state)
    assert np.array_equal(back.policy.theta0, learner.policy.theta0)
    model = back.policy.dmp                                 # the model with the second layer the strategy explores
    assert not np.any(back.policy.offset) and back.policy.theta0_e.shape == (learner.r, model.n_exc)
    assert np.any(model.theta_e) and np.array_equal(back.policy.offset_e, model.theta_e)
