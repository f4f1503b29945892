"""A task that only gives costs is adapted once, when the run is built, and then scored like any task."""
import numpy as np
import pytest

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime import run as run_module
from dmp_learning.runtime.run import DmpExecutor, LearningRun
from dmp_learning.tasks.base import CostsTask, Evaluation, Rollout, Task, as_task

D = 3


def demo_dmp():
    t = np.linspace(0, 1.0, 61)
    y, _, _ = minimum_jerk(np.zeros(D), np.array([0.6, -0.4, 0.2]), t)
    return Dmp.fit(t, y, n_basis=6, joint_names=["a", "b", "c"])


class Plain:
    """Costs only; remembers the arrays of every call."""

    def __init__(self, error=None):
        self.calls, self.error = [], error

    def costs(self, y, yd, ydd):
        self.calls.append((y, yd, ydd))
        if self.error is not None:
            raise self.error
        return np.sum(y**2, axis=-1) + 2.0 * np.sum(yd**2, axis=-1) + 3.0 * np.sum(ydd**2, axis=-1)


def test_as_task_keeps_a_task_adapts_a_costs_object_and_refuses_anything_else():
    class Full(Task):
        def evaluate(self, rollout):
            return Evaluation(costs=np.zeros(np.shape(rollout.q)[:-1]))

    full, plain = Full(), Plain()
    assert as_task(full) is full
    adapted = as_task(plain)
    assert isinstance(adapted, CostsTask) and adapted.source is plain and adapted.batched
    with pytest.raises(ValueError, match=r"^task: expected a Task \(with evaluate\(rollout\)\) or an object with "
                                         r"costs\(y, yd, ydd\), got object$"):
        as_task(object())


def test_the_adapter_scores_executed_positions_and_commanded_derivatives_with_no_terms():
    rng = np.random.default_rng(0)
    q, qd, qdd, q_cmd, qd_cmd, qdd_cmd = (rng.normal(size=(4, 20, D)) for _ in range(6))
    plain = Plain()
    ev = CostsTask(plain).evaluate(Rollout(t=None, q=q, qd=qd, qdd=qdd, q_cmd=q_cmd, qd_cmd=qd_cmd, qdd_cmd=qdd_cmd))
    ((y, yd, ydd),) = plain.calls
    assert y is q and yd is qd_cmd and ydd is qdd_cmd
    assert ev.costs.shape == (4, 20) and ev.terms is None and ev.errors is None
    expected = np.sum(q**2, axis=-1) + 2.0 * np.sum(qd_cmd**2, axis=-1) + 3.0 * np.sum(qdd_cmd**2, axis=-1)
    assert np.array_equal(ev.costs, expected)


def test_a_run_adapts_its_task_once_and_scores_each_update_in_one_call(monkeypatch):
    adapted = []
    real = run_module.as_task
    monkeypatch.setattr(run_module, "as_task", lambda task: adapted.append(task) or real(task))
    dmp, plain = demo_dmp(), Plain()
    run = LearningRun(Learner(dmp, LearnConfig(coordination="none", variance=5.0, cma=False, n_updates=3,
                                               n_rollouts=4)), plain)
    run.drive(DmpExecutor(dmp))
    assert adapted == [plain] and run.task is plain
    # one call per update, the update's rollouts (K + 1 = 5, then the last noise-free one alone) stacked
    assert [np.shape(y) for y, _, _ in plain.calls] == [(5, dmp.n_steps, D)] * 3 + [(dmp.n_steps, D)]


def test_a_costs_object_that_raises_fails_the_update_s_rollouts_not_the_run():
    """Whatever a costs-only task raises, as for a task with ``evaluate``: the whole update is tried, then each
    rollout, and each fails with the exception's type and text."""
    dmp = demo_dmp()
    plain = Plain(error=TypeError("unsupported operand"))
    run = LearningRun(Learner(dmp, LearnConfig(coordination="none", n_updates=1, n_rollouts=3)), plain)
    jobs = run.start_update()
    outs = DmpExecutor(dmp).execute(jobs)
    assert all(run.record_many([(j.id, o) for j, o in zip(jobs, outs)]))
    assert [np.ndim(y) for y, _, _ in plain.calls] == [3] + [2] * len(jobs)
    assert all(o.status == "failed" and o.costs is None and o.terms is None for o in outs)
    assert outs[0].detail == "cannot score: the task raised TypeError: unsupported operand"
    assert run.finish_update().stalled


def test_costs_the_adapter_cannot_use_fail_the_rollout_with_the_reason():
    dmp = demo_dmp()

    class Wrong(Plain):
        def costs(self, y, yd, ydd):
            return super().costs(y, yd, ydd)[..., None]           # one axis too many, in a batch and alone

    for task, detail in ((Wrong(), f"cannot score: costs of shape ({dmp.n_steps}, 1), expected (N,)"),
                         (Plain(), "cannot score: the executed trajectory gives NaN or infinite costs")):
        run = LearningRun(Learner(dmp, LearnConfig(coordination="none", n_updates=1, n_rollouts=2)), task)
        jobs = run.start_update()
        outs = DmpExecutor(dmp).execute(jobs)
        n_bad = len(outs) if isinstance(task, Wrong) else 1
        if not isinstance(task, Wrong):
            outs[0].q = np.full_like(outs[0].q, np.nan)
        run.record_many([(j.id, o) for j, o in zip(jobs, outs)])
        assert all(o.status == "failed" and o.detail == detail and o.costs is None for o in outs[:n_bad])
        assert all(o.status == "ok" and o.costs.shape == (dmp.n_steps,) for o in outs[n_bad:])
