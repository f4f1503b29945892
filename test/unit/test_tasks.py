"""The task loader (make_task, task_settings) and how LearningRun scores a Task (evaluate, batches, terms)."""
import sys
import textwrap
import types as pytypes

import numpy as np
import pytest

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.core.learning import LearnConfig, Learner
from dmp_learning.runtime.run import DmpExecutor, LearningRun, Outcome, learn
from dmp_learning.tasks import BUILTIN, make_task, task_settings
from dmp_learning.tasks.base import Evaluation, Rollout, Task, TaskContext
from samples import three_joint_dmp

D = 3


def demo_dmp():
    return three_joint_dmp()


def one_line_error(excinfo):
    text = str(excinfo.value)
    assert "\n" not in text, text
    return text


class Reach(Task):
    """Joint-space reach with an acceleration penalty, counting its calls; ``batched`` is set per instance."""

    name = "reach"

    def __init__(self, target=(0.7, -0.3, 0.2), batched=True, fail_on=None):
        self.target, self.batched, self.calls, self.fail_on = np.array(target), batched, [], fail_on

    def evaluate(self, rollout):
        self.calls.append(rollout)
        q = np.asarray(rollout.q)
        if self.fail_on is not None and np.any(np.isclose(q[..., 0, 0], self.fail_on)):
            raise ValueError("rollout the task cannot score")
        reach = np.zeros(q.shape[:-1])
        reach[..., -1] = 10 * np.sum((q[..., -1, :] - self.target) ** 2, axis=-1)
        return Evaluation.of({"reach": reach, "accel": 1e-4 * np.sum(rollout.qdd_cmd ** 2, axis=-1)},
                             {"end": np.linalg.norm(q[..., -1, :] - self.target, axis=-1)})


# ------------------------------------------------------------------------------------------------- make_task
def test_unknown_task_names_are_one_line_errors():
    ctx = TaskContext()
    for spec, words in [("nope", "one of 'circle', 'viapoint', 'track', 'external'"), ("", "package.module:Name"),
                        ("a:b:c", "package.module:Name"), (":X", "package.module:Name")]:
        with pytest.raises(ValueError) as exc:
            make_task(spec, ctx)
        assert words in one_line_error(exc), spec


USER_MODULE = """
    import numpy as np
    from dmp_learning.tasks.base import Evaluation, Task

    class KeepStill(Task):
        name = "keep_still"

        def __init__(self, weight=1.0, seen=None):
            self.weight, self.seen = float(weight), seen

        @classmethod
        def from_params(cls, context, **params):
            return cls(seen=context.joint_names, **params)

        def evaluate(self, rollout):
            c = self.weight * np.sum(np.asarray(rollout.qd_cmd) ** 2, axis=-1)
            return Evaluation.of({"still": c}, {"peak (rad)": np.abs(rollout.q).max(axis=(-1, -2))})

    class NoEvaluate(Task):
        pass

    class Plain:
        pass

    not_a_class = 3
"""


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    name = f"my_tasks_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(USER_MODULE))
    (tmp_path / f"{name}_broken.py").write_text("import no_such_package_for_dmp_learning_tests\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return name


def test_a_task_class_of_ones_own_from_a_module_on_the_path(user_module):
    dmp = demo_dmp()
    task = make_task(f"{user_module}:KeepStill", TaskContext.from_dmp(dmp), task_settings("{weight: 2.5}"))
    assert type(task).__name__ == "KeepStill" and task.weight == 2.5 and task.seen == ["a", "b", "c"]
    # and the learning loop scores with it
    hist = learn(Learner(dmp, LearnConfig(coordination="none", variance=20.0, cma=False, n_updates=2,
                                          n_rollouts=3, seed=0)), task)
    y, yd, _ = dmp.rollout()
    assert hist.cost[0] == pytest.approx(2.5 * np.sum(yd ** 2), rel=1e-12)


def test_errors_of_a_task_class_of_ones_own(user_module):
    ctx = TaskContext()
    cases = [(f"{user_module}_missing:X", f"module '{user_module}_missing' cannot be imported "
                                          f"(ModuleNotFoundError: No module named '{user_module}_missing')"),
             (f"{user_module}_broken:X", "No module named 'no_such_package_for_dmp_learning_tests'"),
             (f"{user_module}:Absent", f"module '{user_module}' has no attribute 'Absent'"),
             (f"{user_module}:Plain", "Plain is not a Task subclass (it has no evaluate method)"),
             (f"{user_module}:NoEvaluate", "NoEvaluate does not implement evaluate"),
             (f"{user_module}:not_a_class", "is a int, not a class")]
    for spec, words in cases:
        with pytest.raises(ValueError) as exc:
            make_task(spec, ctx)
        assert words in one_line_error(exc), spec
    with pytest.raises(ValueError) as exc:        # a setting its constructor does not take
        make_task(f"{user_module}:KeepStill", TaskContext(), {"wieght": 1})
    assert "do not fit KeepStill" in one_line_error(exc) and "wieght" in str(exc.value)


def test_external_is_imported_only_when_asked_for(monkeypatch):
    assert BUILTIN["external"] == "dmp_learning.tasks.external:ExternalTask"
    monkeypatch.setitem(sys.modules, "dmp_learning.tasks.external", None)       # the module is missing
    with pytest.raises(ValueError) as exc:
        make_task("external", TaskContext())
    text = one_line_error(exc)
    assert "task 'external' needs dmp_learning.tasks.external:ExternalTask" in text and "cannot be loaded" in text

    fake = pytypes.ModuleType("dmp_learning.tasks.external")

    class ExternalTask(Reach):
        @classmethod
        def from_params(cls, context, **params):
            return cls(**params)

    fake.ExternalTask = ExternalTask
    monkeypatch.setitem(sys.modules, "dmp_learning.tasks.external", fake)
    task = make_task("external", TaskContext(), {"target": [1, 2, 3]})
    assert isinstance(task, ExternalTask) and task.target.tolist() == [1, 2, 3]


@pytest.mark.parametrize("spec, accepted", [("circle", "mode, smoothing, track_weight"),
                                            ("viapoint", "points, times, tolerance, goal"),
                                            ("track", "file, bag, topic, start, outside")])
def test_a_builtin_refuses_an_unknown_setting_naming_it_and_the_accepted_ones(spec, accepted):
    with pytest.raises(ValueError) as exc:
        make_task(spec, TaskContext(), {"tolerence": 0.01})
    text = one_line_error(exc)
    assert f"task {spec!r}: unknown setting 'tolerence'" in text and f"accepted: {accepted}" in text


# --------------------------------------------------------------------------------------------- task_settings
def test_task_settings_from_text_and_file(tmp_path):
    assert task_settings() == {} and task_settings("", "") == {} and task_settings("  ") == {}
    assert task_settings("{points: [[0.5, 0, 0.6]], times: [1.0]}") == {"points": [[0.5, 0, 0.6]], "times": [1.0]}
    f = tmp_path / "task.yaml"
    f.write_text("points:\n  - [0.5, 0, 0.6]\ntimes: [1.0]\ntolerance: 0.01\n")
    assert task_settings(task_file=str(f)) == {"points": [[0.5, 0, 0.6]], "times": [1.0], "tolerance": 0.01}
    # task_params entries override the file's, the others stay
    assert task_settings("{tolerance: 0.02, goal: [0, 0, 1]}", str(f)) == {
        "points": [[0.5, 0, 0.6]], "times": [1.0], "tolerance": 0.02, "goal": [0, 0, 1]}


def test_task_settings_errors_name_their_source(tmp_path):
    f = tmp_path / "list.yaml"
    f.write_text("- 1\n- 2\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("points: [1, 2\n")
    cases = [(("{a: [1,}",), "task_params is not valid YAML at line 1"),
             (("[1, 2]",), "task_params must be YAML text of a mapping"),
             (("7",), "task_params must be YAML text of a mapping"),
             (("", str(tmp_path / "absent.yaml")), "task_file"),
             (("", str(f)), f"task_file '{f}' must be a YAML mapping"),
             (("", str(bad)), f"task_file '{bad}' is not valid YAML"),
             (("{1: 2}",), "task_params: setting names must be strings")]
    for args, words in cases:
        with pytest.raises(ValueError) as exc:
            task_settings(*args)
        assert words in one_line_error(exc), args


# -------------------------------------------------------------------------------------- LearningRun scoring
def run_one_update(task, n_rollouts=4, seed=1, outcomes=None):
    dmp = demo_dmp()
    run = LearningRun(Learner(dmp, LearnConfig(coordination="none", variance=20.0, cma=False, n_updates=1,
                                               n_rollouts=n_rollouts, seed=seed)), task)
    jobs = run.start_update()
    outs = DmpExecutor(dmp).execute(jobs) if outcomes is None else outcomes(dmp, jobs)
    run.record_many(zip([j.id for j in jobs], outs))
    return run, outs


def test_a_batched_task_scores_an_update_in_one_call_and_one_by_one_alike():
    batched, single = Reach(batched=True), Reach(batched=False)
    _, outs_b = run_one_update(batched)
    _, outs_s = run_one_update(single)
    assert len(batched.calls) == 1 and batched.calls[0].q.shape == (5, 101, D)
    assert len(single.calls) == 5 and single.calls[0].q.shape == (101, D)
    for ob, os_ in zip(outs_b, outs_s):
        assert ob.status == os_.status == "ok"
        assert np.array_equal(ob.costs, os_.costs)
        assert ob.terms.keys() == {"reach", "accel"} and ob.errors.keys() == {"end"}
        for name in ob.terms:
            assert np.array_equal(ob.terms[name], os_.terms[name])
        assert ob.errors == os_.errors and isinstance(ob.errors["end"], float)
        assert np.array_equal(ob.costs, ob.terms["reach"] + ob.terms["accel"])


def test_the_task_sees_the_executed_and_the_commanded_trajectories():
    rng = np.random.default_rng(0)
    task = Reach()

    def outcomes(dmp, jobs):
        n = dmp.n_steps
        return [Outcome("ok", t=dmp.times(), q=rng.normal(size=(n, D)), qd=rng.normal(size=(n, D)),
                        qdd=rng.normal(size=(n, D)), q_cmd=rng.normal(size=(n, D)), qd_cmd=rng.normal(size=(n, D)),
                        qdd_cmd=rng.normal(size=(n, D))) for _ in jobs]

    run, outs = run_one_update(task, outcomes=outcomes)
    (seen,) = task.calls
    for name in ("q", "qd", "qdd", "q_cmd", "qd_cmd", "qdd_cmd"):
        assert np.array_equal(getattr(seen, name), np.stack([getattr(o, name) for o in outs])), name
    assert np.array_equal(seen.t, outs[0].t) and seen.joint_names == ["a", "b", "c"]
    assert np.array_equal(outs[0].terms["accel"], 1e-4 * np.sum(outs[0].qdd_cmd ** 2, axis=-1))


def test_rollouts_of_other_shapes_or_that_fail_are_scored_one_by_one():
    task = Reach()

    def outcomes(dmp, jobs):
        outs = DmpExecutor(dmp).execute(jobs)
        short = outs[1]
        for name in ("q", "qd", "qdd", "q_cmd", "qd_cmd", "qdd_cmd"):
            setattr(short, name, getattr(short, name)[:50])
        return outs

    _, outs = run_one_update(task, outcomes=outcomes)
    assert all(call.q.ndim == 2 for call in task.calls) and len(task.calls) == 5
    assert all(o.status == "ok" for o in outs) and outs[1].costs.shape == (50,)

    failing = Reach(fail_on=0.0)          # every rollout starts at q = 0: the whole batch fails, then each one
    _, outs = run_one_update(failing)
    assert [c.q.ndim for c in failing.calls] == [3] + [2] * 5
    assert all(o.status == "failed" and o.detail == "cannot score: rollout the task cannot score" and o.terms is None
               for o in outs)


def test_a_bug_in_a_users_task_fails_its_rollouts_not_the_run():
    """Any exception from a task of one's own (here an IndexError) fails the rollout with its type and text;
    the learner, which scores from its result callback, keeps running."""
    class Buggy(Reach):
        def evaluate(self, rollout):
            return super().evaluate(rollout) if np.ndim(rollout.q) == 2 and rollout.q[0, 1] > 1e9 else [][0]

    _, outs = run_one_update(Buggy())
    assert all(o.status == "failed" and o.costs is None for o in outs)
    assert outs[0].detail == "cannot score: the task raised IndexError: list index out of range", outs[0].detail


def test_plain_objects_without_evaluate_still_score_with_costs():
    class Plain:
        def costs(self, y, yd, ydd):
            return 1e-4 * np.sum(ydd ** 2, axis=-1)

    _, outs = run_one_update(Plain())
    assert all(o.status == "ok" and o.costs is not None and o.terms is None and o.errors is None for o in outs)
    assert np.array_equal(outs[0].costs, 1e-4 * np.sum(outs[0].qdd_cmd ** 2, axis=-1))


def test_a_task_gets_the_robot_of_the_run():
    task = Reach(batched=False)
    robot = object()
    dmp = demo_dmp()
    run = LearningRun(Learner(dmp, LearnConfig(coordination="none", n_updates=1, n_rollouts=2)), task, robot=robot)
    jobs = run.start_update()
    run.record_many(zip([j.id for j in jobs], DmpExecutor(dmp).execute(jobs)))
    assert all(call.robot is robot for call in task.calls)
    assert Rollout(t=None, q=np.zeros((3, 2))).robot is None


def test_task_params_as_name_value_pairs_as_rcl_lets_them_through():
    """``-p task_params:={a: 1}`` is refused by rcl (it parses the value as a mapping), so the command line
    form is name=value pairs; commas inside brackets do not split."""
    from dmp_learning.tasks import task_settings

    assert task_settings("points=[[0.5, 0, 0.6], [0.4, 0.1, 0.5]], times=[1.0, 2.0], cost_topic=/score") == {
        "points": [[0.5, 0, 0.6], [0.4, 0.1, 0.5]], "times": [1.0, 2.0], "cost_topic": "/score"}
    assert task_settings("timeout=3") == {"timeout": 3}
    for bad in ("timeout", "=3", "a b=1"):
        with pytest.raises(ValueError, match="name=value pairs"):
            task_settings(bad)


def test_the_task_guides_example_task_runs_as_a_users_own(tmp_path, monkeypatch):
    """The complete example of docs/tasks.md, copied out of the page as a user would, loaded by name and scored."""
    import re
    from pathlib import Path

    from dmp_learning.robot.model import forward_kinematics, load_robot

    guide = (Path(__file__).resolve().parents[2] / "docs" / "tasks.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", guide, re.S) if "class KeepHigh(Task)" in b]
    assert len(blocks) == 1, "docs/tasks.md must hold the KeepHigh example once"
    module = f"guide_tasks_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{module}.py").write_text(blocks[0])
    monkeypatch.syspath_prepend(str(tmp_path))

    wam = load_robot("wam7")
    t = np.linspace(0.0, 1.0, 51)
    q, _, qdd = minimum_jerk(wam.q_default, wam.q_default + 0.3, t)
    dmp = Dmp.fit(t, q, n_basis=8, joint_names=list(wam.joint_names))
    task = make_task(f"{module}:KeepHigh", TaskContext.from_dmp(dmp, wam), task_settings("height=0.9"))
    ev = task.evaluate(Rollout(t=t, q=q, qdd_cmd=qdd, robot=wam))
    below = np.maximum(0.9 - forward_kinematics(wam, q)[:, 2], 0.0)
    assert below.max() > 0.01                                  # the example is exercised, not trivially zero
    np.testing.assert_allclose(ev.terms["height"], 1e4 * below**2, rtol=1e-12)
    np.testing.assert_allclose(ev.costs, 1e4 * below**2 + 1e-3 * np.sum(qdd**2, axis=1), rtol=1e-12)
    assert ev.errors["max below"] == pytest.approx(below.max())
