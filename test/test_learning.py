import numpy as np
import pytest

from dmp_learning.dmp import Dmp, minimum_jerk
from dmp_learning.experiments.viapoint import config_for, demonstration_dmp
from dmp_learning.learning import LearnConfig, Learner, learn
from dmp_learning.tasks.viapoint import ViaPointTask


@pytest.fixture(scope="module")
def task_and_dmp():
    task = ViaPointTask()
    return task, demonstration_dmp(task)


def test_via_point_geometry():
    task = ViaPointTask()
    assert np.allclose(task.end_effector(np.zeros(10)), [1.0, 0.0])
    assert np.allclose(task.end_effector(task.goal_angles), [0.0, 0.6955], atol=2e-5)
    t, y, _, _ = task.demonstration()
    assert t.size == 26 and t[-1] == pytest.approx(0.5)


def test_via_point_cost_terms():
    task = ViaPointTask()
    t, y, yd, ydd = task.demonstration()
    c = task.costs(y, yd, ydd)
    assert c.shape == (26,)
    w = np.arange(10, 0, -1)
    accel = 1e-6 * (ydd**2 @ w) / w.sum()
    assert np.allclose(np.delete(c, [15, 25]), np.delete(accel, [15, 25]))
    via = np.sum((task.end_effector(y[15]) - [0.5, 0.5]) ** 2)
    assert c[15] == pytest.approx(accel[15] + via)
    assert c[25] == pytest.approx(accel[25] + np.sum((task.end_effector(y[25]) - [0, 0.6955]) ** 2))


@pytest.mark.parametrize("strategy, variance", [("standard", 10.0), ("relevant", 100.0), ("dual", 100.0),
                                                ("coordinated", 100.0)])
def test_pi2_lowers_via_point_cost(task_and_dmp, strategy, variance):
    task, dmp = task_and_dmp
    hist = learn(Learner(dmp, config_for(strategy, variance, 30, 10, seed=[0, 1])), task)
    assert hist.cost.shape == (31,)
    assert hist.cost[-1] < 0.7 * hist.cost[0]


def test_identical_seeds_identical_results(task_and_dmp):
    task, dmp = task_and_dmp
    runs = [learn(Learner(dmp, config_for("dual", 100.0, 10, 10, seed=s)), task).cost for s in (4, 4, 5)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_cmu_drops_irrelevant_dof():
    """Two joints matter, two do not: CMU should leave the task-irrelevant directions."""
    t = np.linspace(0, 1, 101)
    y, yd, ydd = minimum_jerk(np.zeros(4), np.array([0.5, -0.3, 0.0, 0.0]), t)
    dmp = Dmp.fit(t, y, n_basis=8, yd=yd, ydd=ydd)

    class Task:
        target = np.array([0.8, -0.1])

        def costs(self, y, yd, ydd):
            c = 1e-6 * np.sum(ydd**2, axis=-1)
            c[..., 50] += 100 * np.sum((y[..., 50, :2] - self.target) ** 2, axis=-1)
            return c

    cfg = LearnConfig(coordination="cmu", variance=50.0, cma=True, eta=5.0, alpha=0.5, n_updates=40, seed=3)
    learner = Learner(dmp, cfg)
    assert learner.r == 4
    hist = learn(learner, Task())
    assert hist.r[0] == 4 and hist.r[-1] < 4
    assert np.all(np.diff(hist.r) <= 0) and np.all(np.diff(hist.r) >= -1)
    assert hist.cost[-1] < hist.cost[0]
    theta, _ = learner.weights()
    assert theta.shape == (4, 8)
    assert learner.to_dmp().metadata["r"] == hist.r[-1]


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="coordination must be"):
        LearnConfig(coordination="auto")
    with pytest.raises(ValueError, match="strategy must be one of"):
        LearnConfig(strategy="best")
    with pytest.raises(ValueError, match="n_rollouts"):
        LearnConfig(n_rollouts=1)
    t = np.linspace(0, 1, 50)
    dmp = Dmp.fit(t, minimum_jerk(np.zeros(2), np.ones(2), t)[0], n_basis=5)
    with pytest.raises(ValueError, match=r"coordination must be an integer in \[1, 2\]"):
        Learner(dmp, LearnConfig(coordination=3))
