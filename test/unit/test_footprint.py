"""The learner's ``rollout_record`` choice: a run written with each choice is read back, analysed, resumed from and
replayed; records kept without velocities get them recomputed within a stated tolerance; the parameter is
checked at start and when set at run time."""
import numpy as np
import pytest

from dmp_learning.bags import records
from rosproc import taught_model

CHOICES = ("full", "positions", "noise_free")
# Recomputed from positions sampled at 100 Hz (the grid the demo fits on) by the cubic Savitzky-Golay
# differentiator over 5 samples: every velocity within 1 % of the rollout's peak recorded speed, every
# acceleration within 2 % of its peak recorded acceleration (the simulator's own, sample by sample).
VELOCITY_TOLERANCE = 0.01
ACCELERATION_TOLERANCE = 0.02


def simulate_run(base, updates=2, rollouts=4):
    """One circle run executed by the simulator, logged as the learner logs it into one run folder per choice
    (the same outcomes in each); returns {choice: folder} and {(update, index): outcome}."""
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.run import LearningRun, Outcome
    from dmp_learning.runtime.safety import Limits
    from dmp_learning.tools.experiments.circle_bench import circle_task

    robot = load_robot("wam7")
    model = taught_model(base / "model.yaml", rate=100.0, n_basis=12)
    dmp = Dmp.load(model)
    cfg = LearnConfig(coordination="none", variance=4.0, cma=True, n_updates=updates, n_rollouts=rollouts, seed=1)
    run = LearningRun(Learner(dmp, cfg), circle_task(dmp, robot))
    folders, bags = {}, {}
    for keep in CHOICES:
        folders[keep] = base / keep
        folders[keep].mkdir()
        bags[keep] = BagWriter(folders[keep] / "rollouts")
        config = {"model": str(model), "robot": "wam7", "task": "circle", **cfg.to_dict(),
                  "coordination_param": "none", "joint_names": list(robot.joint_names), "rollout_record": keep}
        records.write_run_config(bags[keep], config, 1)
    gen = ReferenceGenerator(dmp, Limits.from_robot(robot))
    sim = ComputedTorqueSim(robot, rate=500.0)
    outcomes, stamp = {}, 10
    while not run.done:
        for job in run.start_update():
            ref = gen.reference(job.theta, job.theta_e)
            res = sim.run(ref.t, ref.q, ref.qd, ref.qdd)
            out = Outcome("ok", worker="/sim", t=res.t, q=res.q, qd=res.qd, qdd=res.qdd, effort=res.effort,
                          q_cmd=ref.q, qd_cmd=ref.qd, qdd_cmd=ref.qdd)
            run.record(job.id, out)
            outcomes[job.update, job.index] = out
        stamp += 10

        def log(jobs, outs, s=stamp):
            for keep in CHOICES:
                records.write_rollouts(bags[keep], jobs, outs, cfg.strategy, s, 7, keep=keep)

        rec = run.finish_update(before_tell=log)
        for keep in CHOICES:
            records.write_update(bags[keep], rec, stamp)
    for bag in bags.values():
        bag.close()
    return folders, outcomes, run


@pytest.fixture(scope="module")
def footprints(tmp_path_factory):
    return simulate_run(tmp_path_factory.mktemp("footprints"))


def all_rollouts(folder):
    from dmp_learning.bags.runs import load_run, rollouts_of

    data = load_run(folder)
    return {(int(m.update), int(m.index)): m for u in data.update for m in rollouts_of(data, int(u))}


def test_each_choice_keeps_what_it_says(footprints):
    from dmp_learning.bags.runs import has_trajectory

    folders, outcomes, _ = footprints
    read = {keep: all_rollouts(folders[keep]) for keep in CHOICES}
    assert all(set(r) == set(outcomes) for r in read.values())
    last = {u: max(i for uu, i in outcomes if uu == u) for u, _ in outcomes}   # the noise-free rollout's index
    for key, out in outcomes.items():
        full, pos, nf = (read[k][key] for k in CHOICES)
        n = out.t.size
        assert all(int(m.n_steps) == n for m in (full, pos, nf))
        for name in ("q", "qd", "qdd", "effort"):
            assert np.array_equal(np.reshape(getattr(full, name), (n, 7)), getattr(out, name))
        assert np.array_equal(np.reshape(pos.q, (n, 7)), out.q) and np.array_equal(pos.t, out.t)
        assert all(np.size(getattr(pos, name)) == 0 for name in ("qd", "qdd", "effort"))
        if key[1] == last[key[0]]:
            assert all(np.array_equal(getattr(nf, name), getattr(full, name)) for name in ("t", "q", "qd", "qdd"))
        else:
            assert not has_trajectory(nf) and has_trajectory(pos) and has_trajectory(full)
            assert all(np.size(getattr(nf, name)) == 0 for name in ("t", "q", "qd", "qdd", "effort"))
        # what PI2 and a resumed run need is kept whatever the choice
        for name in ("noise", "parameters", "theta", "cost", "terms", "errors"):
            assert np.array_equal(getattr(pos, name), getattr(full, name))
            assert np.array_equal(getattr(nf, name), getattr(full, name))
        assert list(nf.term_names) == list(full.term_names) and nf.total_cost == full.total_cost
    size = {keep: sum(f.stat().st_size for f in (folders[keep] / "rollouts").glob("*.mcap")) for keep in CHOICES}
    assert size["full"] > 2 * size["positions"] > 2 * size["noise_free"], size


def test_recomputed_velocities_match_the_recorded_ones(footprints):
    from dmp_learning.bags.runs import executed

    folders, outcomes, _ = footprints
    full, pos = all_rollouts(folders["full"]), all_rollouts(folders["positions"])
    worst = []
    for key in outcomes:
        rec, est = executed(full[key]), executed(pos[key])
        assert not rec.recomputed and est.recomputed and est.effort is None
        assert np.array_equal(est.q, rec.q) and est.qd.shape == rec.qd.shape == est.qdd.shape
        worst.append((np.abs(est.qd - rec.qd).max() / np.abs(rec.qd).max(),
                      np.abs(est.qdd - rec.qdd).max() / np.abs(rec.qdd).max()))
    worst = np.array(worst)
    assert worst[:, 0].max() < VELOCITY_TOLERANCE and worst[:, 1].max() < ACCELERATION_TOLERANCE, worst.max(axis=0)


def test_derivatives_on_a_non_uniform_grid_come_from_the_spline():
    from dmp_learning.bags.runs import derivatives

    t = np.sort(np.random.default_rng(0).uniform(0.0, 2.0, 400))
    q = np.column_stack([np.sin(t), t**3])
    qd, qdd = derivatives(t, q)
    inner = slice(20, -20)                               # the spline's natural ends are not the true ones
    assert np.allclose(qd[inner], np.column_stack([np.cos(t), 3 * t**2])[inner], atol=1e-4)
    assert np.allclose(qdd[inner], np.column_stack([-np.sin(t), 6 * t])[inner], atol=1e-2)


def cli(*args, capsys):
    from dmp_learning.tools.cli import main

    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_analyse_and_info_work_on_each_choice(footprints, tmp_path, capsys):
    folders, _, run = footprints
    reports = {}
    for keep in CHOICES:
        code, _, err = cli("analyse", folders[keep], "--out", tmp_path / keep, capsys=capsys)
        assert code == 0, err
        reports[keep] = (tmp_path / keep / "report.md").read_text()
        assert f"| initial cost | {run.noise_free_costs[0]:.4g} |" in reports[keep]
        assert f"| final cost | {run.noise_free_costs[-1]:.4g} |" in reports[keep]
        assert (tmp_path / keep / "wrist_paths.png").is_file() and (tmp_path / keep / "learning_curve.png").is_file()
        code, out, err = cli("info", folders[keep], capsys=capsys)
        assert code == 0 and f"rollout_record={keep}" in out, err
    # the noise-free rollouts' tables are the same whatever the explorations kept
    table = lambda text: text[text.index("## Noise-free policy"):text.index("## Figures")]
    assert table(reports["full"]) == table(reports["positions"]) == table(reports["noise_free"])
    assert (tmp_path / "full" / "exploration.png").is_file() and (tmp_path / "positions" / "exploration.png").is_file()
    assert not (tmp_path / "noise_free" / "exploration.png").exists()
    assert "exploration samples: the exploration rollouts of update(s) 0, 1 were recorded without their " \
           "trajectories (rollout_record: noise_free)" in reports["noise_free"]


def test_resume_reuses_the_records_of_each_choice(footprints):
    from dmp_learning.runtime.checkpoint import logged_outcomes

    folders, outcomes, _ = footprints
    for keep in CHOICES:
        found = logged_outcomes(folders[keep], 1, 7)
        assert sorted(found) == sorted(i for u, i in outcomes if u == 1)
        for index, (_, out) in found.items():
            assert np.array_equal(out.costs, outcomes[1, index].costs) and out.terms
            kept = keep == "full" or (keep == "noise_free" and index == max(found))
            assert (out.qd is not None) == kept and (out.q is not None) == (keep != "noise_free" or kept)


def test_replay_plays_recomputed_velocities_and_refuses_a_rollout_without_trajectory(footprints):
    from dmp_learning.nodes.replay import load_samples

    folders, outcomes, _ = footprints
    stamps, names, q, qd, effort = load_samples(folders["positions"], "", 1, 0)
    assert np.array_equal(q, outcomes[1, 0].q) and effort is None and len(names) == 7
    assert np.abs(qd - outcomes[1, 0].qd).max() < VELOCITY_TOLERANCE * np.abs(outcomes[1, 0].qd).max()
    with pytest.raises(ValueError, match="rollout 0 of update 1 holds no trajectory: the run recorded the "
                                         r"trajectories of its noise-free rollouts only "
                                         r"\(rollout_record: noise_free\)"):
        load_samples(folders["noise_free"], "", 1, 0)
    n = max(i for _, i in outcomes)
    assert np.array_equal(load_samples(folders["noise_free"], "", 1, n)[3], outcomes[1, n].qd)


def test_a_record_choice_that_does_not_exist_is_refused_in_one_line(footprints):
    with pytest.raises(ValueError) as err:
        records.kept_trajectory(next(iter(footprints[1].values())), False, "everything")
    assert str(err.value) == "keep must be one of 'full', 'positions', 'noise_free'; got 'everything'"
