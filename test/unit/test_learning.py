import numpy as np
import pytest

from dmp_learning.core import coordination as coord
from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime.run import learn
from dmp_learning.tasks.viapoint import ViaPointTask
from dmp_learning.tools.experiments.viapoint_bench import config_for, demonstration_dmp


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
    """Eq. 12 on poses and accelerations worked out by hand (not with the task's own formula).

    The grid is t_i = i / 50 s, so the via-point term (t = 0.3 s) falls on i = 15 and the goal term (t = 0.5 s)
    on i = 25.  Links are 0.1 m; joint angles are relative to the previous link.
    """
    task = ViaPointTask()
    n, d = 26, 10
    still = np.zeros((n, d))

    def pose(**angles):                      # the same pose at every step, e.g. pose(q1=pi/2)
        q = np.zeros(d)
        for name, value in angles.items():
            q[int(name[1:]) - 1] = value
        return np.tile(q, (n, 1))

    expected = {
        # straight along x: tip at (1, 0); via 0.5^2 + 0.5^2, goal 1^2 + 0.6955^2
        "straight": (pose(), 0.5, 1.0 + 0.48372025),
        # straight up: tip at (0, 1); via 0.5^2 + 0.5^2, goal (1 - 0.6955)^2 = 0.3045^2
        "up": (pose(q1=np.pi / 2), 0.5, 0.09272025),
        # five links up, then five along x: tip at (0.5, 0.5), the via point itself; goal 0.5^2 + 0.1955^2
        "elbow": (pose(q1=np.pi / 2, q6=-np.pi / 2), 0.0, 0.25 + 0.03822025),
    }
    for name, (y, via, goal) in expected.items():
        c = task.costs(y, None, still)
        assert c.shape == (n,)
        assert c[15] == pytest.approx(via, abs=1e-12), name
        assert c[25] == pytest.approx(goal, abs=1e-12), name
        assert np.all(np.delete(c, [15, 25]) == 0.0), name          # no position cost at any other time

    # acceleration term: 1e-6 * sum_s (11 - s) a_s^2 / 55, with 55 = 10 + 9 + ... + 1
    ydd = np.zeros((n, d))
    ydd[3, 0] = 1000.0                       # joint 1 alone: 1e-6 * 10 * 1e6 / 55
    ydd[4, 9] = 1000.0                       # joint 10 alone: 1e-6 * 1 * 1e6 / 55
    ydd[5, [0, 9]] = 1000.0                  # both: the sum, 11 / 55 = 0.2
    ydd[15, 4] = -2000.0                     # joint 5 at the via time: 1e-6 * 6 * 4e6 / 55, added to the via term
    c = task.costs(pose(), None, ydd)
    assert c[3] == pytest.approx(10 / 55, rel=1e-12) and c[4] == pytest.approx(1 / 55, rel=1e-12)
    assert c[5] == pytest.approx(0.2, rel=1e-12)
    assert c[15] == pytest.approx(0.5 + 24 / 55, rel=1e-12)
    assert c[25] == pytest.approx(1.48372025, rel=1e-12) and c[0] == 0.0
    # a batch of rollouts is costed rollout by rollout
    batch = task.costs(np.stack([pose(), pose(q1=np.pi / 2)]), None, np.stack([ydd, still]))
    assert batch.shape == (2, n) and np.array_equal(batch[0], c) and batch[1, 25] == pytest.approx(0.09272025)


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


def four_joint_demonstration():
    """Four joints, each a small bump of its own shape (starting and ending at rest at 0), scaled so that every
    joint's centred forcing term has the same RMS: the demonstration has full rank and favours no joint."""
    t = np.linspace(0, 1, 101)
    y = np.stack([np.sin(np.pi * t) ** 2 * np.sin(k * np.pi * t + phase)
                  for k, phase in ((1, 0.0), (2, 0.3), (3, 0.7), (4, 1.1))], axis=1)
    f = Dmp.fit(t, y, n_basis=10).forcing()
    rms = (f - f.mean(axis=0)).std(axis=0)
    return t, 0.02 * y * rms.min() / rms


class JointsOneAndTwoTask:
    """Only joints 1 and 2 (columns 0, 1) matter: joint 1 must reach +0.4 rad at step 30, joint 2 -0.4 rad at
    step 70, far from the demonstration's 0.02 rad bumps.  Joints 3 and 4 appear nowhere in the cost."""

    def costs(self, y, yd, ydd):
        c = 1e-6 * np.sum(ydd[..., :2] ** 2, axis=-1)
        c[..., 30] += 100 * (y[..., 30, 0] - 0.4) ** 2
        c[..., 70] += 100 * (y[..., 70, 1] + 0.4) ** 2
        return c


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_cmu_keeps_the_directions_of_the_joints_the_cost_depends_on(seed):
    """CMU (Algorithm 1) drops the directions the task does not need: of the four joints, whose demonstration
    forcing terms are equally strong, only joints 1 and 2 enter the cost, so K_co must end with two columns
    spanning exactly those two joints (principal angles to span(e1, e2) near zero)."""
    from scipy.linalg import subspace_angles

    t, y = four_joint_demonstration()
    dmp = Dmp.fit(t, y, n_basis=10)
    _, sigma = coord.pca(dmp.forcing().T, 4)
    assert sigma[0] / sigma[3] < 5          # nothing is dropped on the demonstration's account (eta = 10)
    cfg = LearnConfig(coordination="cmu", variance=100.0, cma=False, eliteness=3.0, eta=10.0, alpha=0.5, n_updates=80,
                      n_rollouts=40, seed=seed)
    learner = Learner(dmp, cfg)
    assert learner.r == 4
    hist = learn(learner, JointsOneAndTwoTask())
    assert hist.cost[-1] < 1e-3 * hist.cost[0]                          # the task was learned
    assert hist.r[0] == 4 and np.all(np.diff(hist.r) <= 0) and np.all(np.diff(hist.r) >= -1)
    k_co = learner.policy.k_co
    assert hist.r[-1] == 2 and k_co.shape == (4, 2), hist.r
    angles = np.degrees(subspace_angles(k_co, np.eye(4)[:, :2]))
    assert angles.max() < 25.0, angles         # a random plane is typically > 45 deg from span(e1, e2)
    theta, _ = learner.weights()
    assert theta.shape == (4, 10) and learner.to_dmp().metadata["r"] == 2


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="coordination must be"):
        LearnConfig(coordination="auto")
    with pytest.raises(ValueError, match="strategy must be one of"):
        LearnConfig(strategy="best")
    with pytest.raises(ValueError, match="n_rollouts"):
        LearnConfig(n_rollouts=1)
    with pytest.raises(ValueError, match="^off_span must be one of 'project', 'keep'; got 'drop'$"):
        LearnConfig(off_span="drop")
    t = np.linspace(0, 1, 50)
    dmp = Dmp.fit(t, minimum_jerk(np.zeros(2), np.ones(2), t)[0], n_basis=5)
    with pytest.raises(ValueError, match=r"coordination must be an integer in \[1, 2\]"):
        Learner(dmp, LearnConfig(coordination=3))
