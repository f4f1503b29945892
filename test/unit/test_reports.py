"""Cost terms and distances in the rollout bag, old bags, and reports (analyse, summary, compare, info, export)
on NaN and empty data.  ROS-free and in-process: small runs on a 3-DoF DMP executed by DmpExecutor."""
import struct
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from dmp_learning.bags import records, types
from dmp_learning.bags.reader import Bag
from dmp_learning.bags.writer import BagWriter
from dmp_learning.tasks.base import Evaluation, Task

# The Rollout definition before term_names / terms / error_names / errors were added (a copy, kept here so that
# the test writes bags exactly as the learner did then).
OLD_ROLLOUT = """\
# One executed rollout of a learning run, written before the update that uses it.
builtin_interfaces/Time stamp
uint32 update                # index of the update this rollout feeds (0-based)
uint32 index                 # rollout index within the update
string strategy              # standard | relevant | dual
uint32 r                     # coordination dimension when the rollout was drawn
string status                # ok | refused (safety gate) | failed (worker lost)
string detail                # why, when status is not ok
string worker                # namespace of the simulator (or robot) that executed it
uint32 n_dof
uint32 n_steps
float64[] parameters         # explored latent parameters A + eps, r x P, row-major
float64[] noise              # eps, r x P, row-major
float64[] theta              # full-space DMP weights sent to the generator, d x n_basis
float64[] theta_e            # second-layer weights, d x n_exc (empty unless dual)
float64[] t                  # executed trajectory: times (s), n_steps
float64[] q                  # positions, n_steps x n_dof, row-major
float64[] qd
float64[] qdd
float64[] effort
float64[] cost               # immediate cost per timestep, n_steps
float64 total_cost
"""
GOAL = np.array([0.7, -0.3, 0.2])


class Reach(Task):
    """A task that is not the circle: reach GOAL at the last step, penalise accelerations; distance "goal"."""

    name = "reach"

    def evaluate(self, rollout):
        q = np.asarray(rollout.q, dtype=float)
        qdd = rollout.qdd_cmd if rollout.qdd_cmd is not None else rollout.qdd
        gap = np.linalg.norm(q[..., -1, :] - GOAL, axis=-1)
        reach = np.zeros(q.shape[:-1])
        reach[..., -1] = 10 * gap**2
        return Evaluation.of({"reach": reach, "accel": 1e-4 * np.sum(np.asarray(qdd) ** 2, axis=-1)},
                             errors={"goal": gap})


def demo_dmp():
    from dmp_learning.core.dmp import Dmp, minimum_jerk

    t = np.linspace(0, 1.0, 51)
    y, _, _ = minimum_jerk(np.zeros(3), np.array([0.6, -0.4, 0.2]), t)
    return Dmp.fit(t, y, n_basis=6, joint_names=["a", "b", "c"])


def old_store():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(OLD_ROLLOUT, types.ROLLOUT))
    return store


def write_old_rollouts(writer, jobs, outcomes, strategy, stamp, n_dof, store, definition=True):
    """What write_rollouts did with the old definition: the same fields, the old type, its definition (or
    only its hash, as a tool that drops definitions would leave it)."""
    key = (records.ROLLOUTS_TOPIC, types.ROLLOUT)
    if key not in writer._connections:
        extra = {"typestore": store} if definition else {"msgdef": "", "rihs01": store.hash_rihs01(types.ROLLOUT)}
        writer._connections[key] = writer._writer.add_connection(records.ROLLOUTS_TOPIC, types.ROLLOUT, **extra)
        writer.counts[records.ROLLOUTS_TOPIC] = 0
    cls = store.types[types.ROLLOUT]
    for job, outcome in zip(jobs, outcomes):
        new = records.rollout_message(job, outcome, strategy, stamp, n_dof)
        old = cls(**{name: getattr(new, name) for name in cls.__dataclass_fields__})
        writer.write_raw(records.ROLLOUTS_TOPIC, types.ROLLOUT, store.serialize_cdr(old, types.ROLLOUT), stamp)


def write_run(folder, task_name="reach", updates=3, rollouts=4, fail=lambda u, k, nf: False, old=None,
              finish=True, model=True):
    """A run folder as the learner writes it; returns {"run", "nf": [noise-free outcome per update], "jobs"}.

    ``fail(update, index, noise_free)`` marks rollouts as failed; ``old`` = "def" / "nodef" writes the
    rollouts with the old definition (with / without it in the bag); ``finish=False`` stops before the first
    update record (a learner killed during update 0).
    """
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.runtime.run import DmpExecutor, LearningRun, Outcome

    folder.mkdir(parents=True)
    dmp, task = demo_dmp(), Reach()
    if model:
        dmp.save(folder / "model.yaml")
    cfg = LearnConfig(coordination="none", variance=20.0, cma=False, n_updates=updates, n_rollouts=rollouts, seed=3)
    run = LearningRun(Learner(dmp, cfg), task)
    config = {"model": str(folder / "model.yaml"), "robot": "none", "task": task_name, **cfg.to_dict(),
              "coordination_param": "none", "joint_names": ["a", "b", "c"]}
    bag = BagWriter(folder / "rollouts")
    records.write_run_config(bag, config, 1)
    executor, store, nf = DmpExecutor(dmp), old_store(), []

    def log(jobs, outs, stamp):
        for o in outs:                                # what the learning run attaches (if it did not already)
            if o.status == "ok" and getattr(o, "terms", None) is None:
                ev = task.evaluate(SimpleNamespace(q=o.q, qd=o.qd, qdd=o.qdd, qdd_cmd=o.qdd_cmd))
                o.terms, o.errors = ev.terms, {k: float(v) for k, v in ev.errors.items()}
            elif o.status != "ok":
                o.terms = o.errors = None
        nf.append(outs[-1])
        if old:
            write_old_rollouts(bag, jobs, outs, cfg.strategy, stamp, 3, store, definition=old == "def")
        else:
            records.write_rollouts(bag, jobs, outs, cfg.strategy, stamp, 3)

    stamp = 10
    while not run.done:
        jobs = run.start_update()
        outs = executor.execute(jobs)
        outs = [Outcome("failed", "worker lost", "/w") if fail(j.update, j.index, j.noise_free) else o
                for j, o in zip(jobs, outs)]
        run.record_many(zip([j.id for j in jobs], outs))
        stamp += 10
        if not finish:
            log(jobs, [run._outcomes[j.id] for j in jobs][:2], stamp)
            break
        rec = run.finish_update(before_tell=lambda j, o, s=stamp: log(j, o, s))
        records.write_update(bag, rec, stamp)
        if rec.stalled:
            break
    bag.close()
    return {"run": run, "nf": nf, "config": config}


def cli(*args, capsys):
    from dmp_learning.tools.cli import main

    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def png(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def mm(value):
    from dmp_learning.runtime.summary import fmt_distance
    return fmt_distance("goal", value, unit=False)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    folder = tmp_path_factory.mktemp("good") / "run"
    return folder, write_run(folder)


# ------------------------------------------------------------------------------------------ the message
def test_rollouts_carry_their_cost_terms_and_distances(good):
    folder, made = good
    msgs = [m for *_, m in Bag(folder / "rollouts").messages([records.ROLLOUTS_TOPIC])]
    assert len(msgs) == 3 * 5 + 1
    nf0 = next(m for m in msgs if m.update == 0 and m.index == 4)
    o = made["nf"][0]
    assert list(nf0.term_names) == ["reach", "accel"] and list(nf0.error_names) == ["goal"]
    terms = records.rollout_terms(nf0)
    assert np.array_equal(terms["reach"], o.terms["reach"]) and np.array_equal(terms["accel"], o.terms["accel"])
    assert np.allclose(terms["reach"] + terms["accel"], nf0.cost)            # the cost is their sum
    assert records.rollout_errors(nf0) == {"goal": o.errors["goal"]}
    assert len(nf0.terms) == 2 * nf0.n_steps


def test_unscored_rollouts_log_no_terms_and_bad_terms_raise():
    from dmp_learning.runtime.run import Job, Outcome

    job = Job("j", 0, 0, np.ones((1, 2)), np.zeros((1, 2)), np.ones((1, 2)), None, False)
    failed = records.rollout_message(job, Outcome("failed", "lost", costs=np.ones(5)), "standard", 1, 1)
    assert list(failed.term_names) == [] and failed.terms.size == 0 and records.rollout_terms(failed) == {}
    assert records.rollout_errors(failed) == {}
    ok = Outcome("ok", t=np.arange(5.0), q=np.zeros((5, 1)), costs=np.ones(5))
    ok.terms, ok.errors = {"a": np.ones(5), "b": np.ones(4)}, {}
    with pytest.raises(ValueError, match=r"outcome.terms: expected one array of 5 .*b: 4"):
        records.rollout_message(job, ok, "standard", 1, 1)
    ok.terms, ok.errors = {"a": np.ones(5)}, {"goal": np.ones(3)}
    with pytest.raises(ValueError, match=r"outcome.errors\['goal'\]: expected one distance"):
        records.rollout_message(job, ok, "standard", 1, 1)


def test_the_old_definition_is_kept_for_bags_without_definitions():
    assert OLD_ROLLOUT in types.EARLIER[types.ROLLOUT]
    assert old_store().hash_rihs01(types.ROLLOUT) != types.typestore().hash_rihs01(types.ROLLOUT)


@pytest.mark.parametrize("old", ["def", "nodef"])
def test_old_bags_are_read_by_info_analyse_export_and_resume(tmp_path, capsys, old):
    from dmp_learning.runtime.checkpoint import logged_outcomes

    folder = tmp_path / "run"
    made = write_run(folder, old=old)
    bag = Bag(folder / "rollouts")
    assert bag.counts[records.ROLLOUTS_TOPIC] == 16 and not bag.warnings
    assert records.rollout_terms(next(m for *_, m in bag.messages([records.ROLLOUTS_TOPIC]))) == {}
    code, out, err = cli("info", folder, capsys=capsys)
    assert code == 0 and "updates 3 of 3" in out and "/rollouts" in out, err
    code, out, err = cli("analyse", folder, "--out", tmp_path / "a", capsys=capsys)
    assert code == 0, err
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| cost terms | not logged | not logged |" in report and "| tool distance | not logged |" in report
    assert f"| cost | {made['run'].noise_free_costs[0]:.4g} |" in report
    for fmt in ("csv", "npz"):
        code, _, err = cli("export", folder / "rollouts", "--topic", "/rollouts", "--format", fmt, "-o",
                           tmp_path / f"r.{fmt}", capsys=capsys)
        assert code == 0, err
    assert "term_names" not in np.load(tmp_path / "r.npz")
    reused = logged_outcomes(folder, 1, 3)
    assert sorted(reused) == [0, 1, 2, 3, 4]
    noise, o = reused[4]
    assert o.terms is None and o.errors is None and np.allclose(o.costs, made["nf"][1].costs)


def test_resume_gets_the_logged_terms_and_distances(good):
    from dmp_learning.runtime.checkpoint import logged_outcomes

    folder, made = good
    _, o = logged_outcomes(folder, 2, 3)[4]
    assert np.array_equal(o.terms["reach"], made["nf"][2].terms["reach"]) and o.errors == made["nf"][2].errors


def test_export_pads_ragged_rollouts_and_keeps_names(tmp_path, capsys):
    folder = tmp_path / "run"
    write_run(folder, updates=1, fail=lambda u, k, nf: k == 1)
    code, _, err = cli("export", folder / "rollouts", "--topic", "/rollouts", "--format", "csv", "-o",
                       tmp_path / "r.csv", capsys=capsys)
    assert code == 0, err
    import csv
    rows = list(csv.reader(open(tmp_path / "r.csv")))
    assert len({len(r) for r in rows}) == 1                  # a failed rollout (no q, no terms) is padded
    assert any(h.startswith("terms[") for h in rows[0]) and "errors[0]" in rows[0]
    code, _, err = cli("export", folder / "rollouts", "--topic", "/rollouts", "--format", "npz", "-o",
                       tmp_path / "r.npz", capsys=capsys)
    assert code == 0, err
    z = np.load(tmp_path / "r.npz")
    # the failed rollout logs no names, the others two: names of ragged rows are kept with their lengths
    assert list(z["term_names_len"]) == [2, 0, 2, 2, 2, 2] and list(z["term_names"][:2]) == ["reach", "accel"]


# ------------------------------------------------------------------------------------------ the reports
def test_error_line():
    from dmp_learning.runtime.summary import error_line

    assert error_line({"goal": 0.0123, "via 1": 0.0402}, {"goal": 0.0014, "via 1": 0.0031}) == \
        "tool distance: goal 12.3 -> 1.4 mm, via 1 40.2 -> 3.1 mm"
    assert error_line({"rms": 0.004}, {"rms": 0.00035, "max": np.nan}) == \
        "tool distance: rms 4.0 -> 0.35 mm, max n/a -> n/a mm"
    assert error_line(None, {"wrist (rad)": 0.0123}) == "tool distance: wrist n/a -> 0.0123 rad"
    assert error_line(None, {}).startswith("tool distance: not logged")


def test_analyse_reports_another_task_from_its_logged_terms_and_distances(good, tmp_path, monkeypatch, capsys):
    import dmp_learning.tools.experiments.circle_bench as circle

    def no_circle(*a, **k):
        raise AssertionError("analyse recomputed circle costs for a task that is not the circle")

    monkeypatch.setattr(circle, "circle_task", no_circle)
    folder, made = good
    code, out, err = cli("analyse", folder, "--out", tmp_path / "a", capsys=capsys)
    assert code == 0, err
    report = (tmp_path / "a" / "report.md").read_text()
    first, last = made["nf"][0], made["nf"][-1]
    assert first.errors["goal"] != last.errors["goal"]
    assert f"| tool distance: goal (mm) | {mm(first.errors['goal'])} | {mm(last.errors['goal'])} |" in report
    for name in ("reach", "accel"):
        shares = [f"{o.terms[name].sum():.4g} ({100 * o.terms[name].sum() / o.costs.sum():.0f} %)"
                  for o in (first, last)]
        assert f"| cost term: {name} | {shares[0]} | {shares[1]} |" in report
    assert "| task | reach |" in report and "Tracking of the circle" not in report
    assert "after 3 update(s)" in report and "Not drawn" not in report
    assert {p.name for p in (tmp_path / "a").glob("*.png")} == {"learning_curve.png", "exploration.png",
                                                               "covariance.png"}


def summary_run(costs, dims=None):
    return SimpleNamespace(noise_free_costs=list(costs), dims=list(dims if dims is not None else [3] * len(costs)),
                           update=len(costs), n_updates=max(len(costs) - 1, 0))


CONFIG = {"model": "m.yaml", "robot": "wam7", "task": "reach", "strategy": "standard", "coordination_param": "cmu",
          "variance": 1.0, "cma": True}


def test_write_summary_shows_distances_and_terms_before_and_after(tmp_path):
    from dmp_learning.runtime.summary import write_summary

    path = write_summary(tmp_path, summary_run([250.0, 40.0, 12.5]), CONFIG, 90.0,
                         errors=({"goal": 0.0123, "via 1": 0.0402}, {"goal": 0.0014, "via 1": 0.0031}),
                         terms=({"track": np.full(10, 20.0), "accel": 50.0}, {"track": 10.0, "accel": 2.5}))
    text = path.read_text()
    assert "- tool distance: goal 12.3 -> 1.4 mm, via 1 40.2 -> 3.1 mm" in text
    assert "| cost | 250 | 12.5 |" in text
    assert "| cost term: track | 200 (80 %) | 10 (80 %) |" in text
    assert "| cost term: accel | 50 (20 %) | 2.5 (20 %) |" in text
    assert "| tool distance: via 1 (mm) | 40.2 | 3.1 |" in text
    assert "after 2 update(s)" in text and "cost of the noise-free policy: 250 -> 12.5" in text
    assert png(tmp_path / "learning_curve.png") == (700, 450)


@pytest.mark.parametrize("costs, says", [
    ([np.nan, np.nan], "never executed"),
    ([np.nan], "never executed"),
    ([np.nan, 5.0, 2.0], "not executed -> 2 (not executed at update(s) 0)"),
    ([], "none yet (no update finished)"),
])
def test_write_summary_on_nan_and_empty_costs(tmp_path, costs, says):
    from dmp_learning.runtime.summary import write_summary

    text = write_summary(tmp_path, summary_run(costs), CONFIG, 1.0).read_text()
    assert says in text and "nan" not in text.lower()
    assert (not costs) == ("no update yet" in text)
    if costs:
        assert "| tool distance | not logged | not logged |" in text
    png(tmp_path / "learning_curve.png")


@pytest.fixture
def axes_calls(monkeypatch):
    """What figures write with Axes.text and the y scales they set."""
    from matplotlib.axes import Axes

    seen = SimpleNamespace(text=[], yscale=[])
    text, yscale = Axes.text, Axes.set_yscale
    monkeypatch.setattr(Axes, "text",
                        lambda self, x, y, s, *a, **k: (seen.text.append(s), text(self, x, y, s, *a, **k))[1])
    monkeypatch.setattr(Axes, "set_yscale", lambda self, v, **k: (seen.yscale.append(v), yscale(self, v, **k))[1])
    return seen


@pytest.mark.parametrize("curve, says, log", [
    (np.full((1, 4), np.nan), "no finite cost", False),
    (np.full((1, 1), np.nan), "no finite cost", False),
    (np.zeros((1, 0)), "no cost recorded yet", False),
    (np.array([[np.nan, 3.0, 2.0, 1.0]]), None, True),
    (np.array([[np.nan, 3.0], [2.0, np.nan]]), None, True),      # no update where every rep executed
    (np.array([[1.0, 0.0, 0.5]]), None, False),                   # a zero cost: a linear axis shows it
    (np.array([[0.0, 0.0]]), None, False),
])
def test_plot_curves_on_nan_and_empty_data(tmp_path, axes_calls, curve, says, log):
    from dmp_learning.runtime.summary import plot_curves

    plot_curves({"x": curve}, tmp_path / "c.png", "t")
    assert png(tmp_path / "c.png") == (700, 450)
    assert [s for s in axes_calls.text if says in s] if says else not axes_calls.text
    assert ("log" in axes_calls.yscale) == log


def test_analyse_info_compare_when_every_rollout_failed(tmp_path, capsys):
    folder = tmp_path / "run"
    write_run(folder, fail=lambda u, k, nf: True)
    code, out, err = cli("analyse", folder, "--out", tmp_path / "a", capsys=capsys)
    assert code == 0, err
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| initial cost | not executed |" in report and "| best cost | not executed |" in report
    assert "No noise-free rollout executed" in report and "| failed | worker lost | 5 |" in report
    assert "- learning curve: the noise-free policy never executed" in report
    assert "- exploration samples: the initial policy's noise-free rollout (update 0) did not execute" in report
    assert report.count("- The noise-free rollout of update 0 was failed (worker lost).") == 1
    code, out, err = cli("info", folder, capsys=capsys)
    assert code == 0 and "never executed" in out, err
    code, out, err = cli("compare", folder, folder, "--out", tmp_path / "c", capsys=capsys)
    assert code == 0 and "| run | 2 | not executed | not executed | - |" in out, err
    png(tmp_path / "c" / "compare.png")


def test_analyse_with_the_first_noise_free_rollout_failed(tmp_path, capsys):
    folder = tmp_path / "run"
    made = write_run(folder, fail=lambda u, k, nf: u == 0 and nf)
    code, out, err = cli("analyse", folder, "--out", tmp_path / "a", capsys=capsys)
    assert code == 0, err
    report = (tmp_path / "a" / "report.md").read_text()
    last = made["nf"][-1]
    assert "| initial cost | not executed |" in report and f"| final cost | {last.costs.sum():.4g} |" in report
    assert f"| tool distance: goal (mm) | n/a | {mm(last.errors['goal'])} |" in report
    assert "learning_curve.png" in report and "exploration samples: the initial policy's" in report
    code, out, err = cli("info", folder, capsys=capsys)
    assert code == 0 and "initial not executed" in out and "did not execute at update(s) 0" in out, err


def test_run_without_an_update_or_without_rollouts(tmp_path, capsys):
    killed = tmp_path / "killed"
    write_run(killed, finish=False)                       # a config and two rollouts of update 0, no update
    code, out, err = cli("info", killed, capsys=capsys)
    assert code == 0 and "no update finished yet: no update record, 2 rollout(s) logged" in out, err
    code, out, err = cli("analyse", killed, "--out", tmp_path / "a", capsys=capsys)
    assert code == 0, err
    report = (tmp_path / "a" / "report.md").read_text()
    assert "No update finished" in report and "| ok | - | 2 |" in report
    code, out, err = cli("compare", killed, "--out", tmp_path / "c", capsys=capsys)
    assert code == 0 and "| killed | 1 | no update | no update | - |" in out, err
    empty = tmp_path / "empty"                             # only a run configuration: no rollout at all
    empty.mkdir()
    bag = BagWriter(empty / "rollouts")
    records.write_run_config(bag, {"task": "reach"}, 1)
    bag.close()
    code, out, err = cli("analyse", empty, "--out", tmp_path / "e", capsys=capsys)
    assert code == 0 and "0 rollout(s) logged" in (tmp_path / "e" / "report.md").read_text(), err
    (tmp_path / "bare").mkdir()                            # a run folder without rollouts/
    for command in ("info", "analyse"):
        code, out, err = cli(command, tmp_path / "bare", capsys=capsys)
        assert code == 2 and "a run folder holding rollouts/" in err and len(err.strip().splitlines()) == 1


def test_rollouts_of_an_update_not_in_the_run_is_a_value_error(good):
    from dmp_learning.bags.runs import load_run, rollouts_of

    with pytest.raises(ValueError, match=r"update 9 is not in the run \(updates 0\.\.3\)"):
        rollouts_of(load_run(good[0]), 9)
