"""What the learner node builds from its parameters, without ROS (dmp_learning.runtime.setup)."""
from types import SimpleNamespace

import numpy as np
import pytest

from dmp_learning.core.learning import LearnConfig
from dmp_learning.runtime import setup
from samples import three_joint_dmp


@pytest.fixture
def dmp():
    return three_joint_dmp()


def params(**kw):
    d = LearnConfig()
    base = dict(model="m.yaml", optimizer=d.optimizer, strategy=d.strategy, n_explore=d.n_explore, variance=1.0,
                eliteness=d.eliteness, cma=d.cma, decay=d.decay, floor=-1.0, eta=d.eta, alpha=d.alpha, r_min=d.r_min,
                n_updates=3, n_rollouts=4, seed=0, coordination="none", off_span=d.off_span)
    base.update(kw)
    return SimpleNamespace(**base)


def test_text_parameters_are_checked_with_the_expected_form():
    assert setup.coordination_value(" cmu ") == "cmu" and setup.coordination_value("3") == 3
    with pytest.raises(ValueError, match="expected none, cmu, model or a positive integer r, got '0'"):
        setup.coordination_value("0")
    assert setup.task_spec("my_pkg.tasks:Reach") == "my_pkg.tasks:Reach"
    with pytest.raises(ValueError, match="expected a built-in task name"):
        setup.task_spec("my task")
    assert setup.floor_value(-1) is None and setup.floor_value(0.5) == 0.5


def test_the_learner_takes_k_co_from_the_model_or_says_it_is_missing(dmp):
    learner = setup.make_learner(dmp, params(coordination="cmu", variance=2.0, floor=0.1))
    assert (learner.config.coordination, learner.config.variance, learner.config.floor) == ("cmu", 2.0, 0.1)
    with pytest.raises(ValueError, match="coordination=model but m.yaml holds no k_co"):
        setup.make_learner(dmp, params(coordination="model"))
    k_co = np.linalg.qr(np.random.default_rng(0).normal(size=(dmp.n_dof, dmp.n_dof)))[0][:, :2]
    dmp.metadata["k_co"] = k_co.tolist()
    learner = setup.make_learner(dmp, params(coordination="model"))
    assert learner.config.coordination == 2 and learner.r == 2 and np.allclose(learner.policy.k_co, k_co)


def test_a_folder_without_a_checkpoint_starts_a_new_run(tmp_path):
    out = tmp_path / "new" / "run"
    assert setup.resume(out, run=None, n_dof=3) == (False, {}, None) and out.is_dir()
