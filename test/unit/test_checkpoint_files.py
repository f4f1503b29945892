"""Reference checkpoint files kept in ``data/``: they must keep restoring, the run resumed from them learns what
the uninterrupted run learned, and a checkpoint written by the package has the same layout.

``python test/unit/test_checkpoint_files.py`` (with the package to pin on ``PYTHONPATH``) writes the files again.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from samples import ViaCosts, three_joint_dmp

DATA = Path(__file__).resolve().parent / "data"
CASES = {   # name: LearnConfig settings; a CMU run in both, so r has dropped and the updater was remapped
    "pi2_standard": dict(strategy="standard", optimizer="pi2", cma=True, off_span="project"),
    "cmaes_dual_keep": dict(strategy="dual", n_explore=4, optimizer="cmaes", cma=False, off_span="keep"),
}
CUT = 3          # the checkpoint is taken after this many updates
UPDATES = 6


def demo_dmp():
    return three_joint_dmp()


ViaTask = ViaCosts


def make_run(dmp, case):
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.runtime.run import LearningRun

    cfg = LearnConfig(coordination="cmu", eta=2.0, variance=30.0, n_updates=UPDATES, n_rollouts=5, seed=4,
                      **CASES[case])
    return LearningRun(Learner(dmp, cfg), ViaTask(dmp), run_id=f"pinned-{case}")


def run_to_cut(dmp, case):
    from dmp_learning.runtime.run import DmpExecutor

    run = make_run(dmp, case)
    for _ in range(CUT):
        jobs = run.start_update()
        run.record_many([(j.id, o) for j, o in zip(jobs, DmpExecutor(dmp).execute(jobs))])
        run.finish_update()
    return run


def write_files(folder=DATA):
    """The checkpoint after ``CUT`` updates of each case and what the uninterrupted run ends with."""
    from dmp_learning.runtime.checkpoint import save_checkpoint
    from dmp_learning.runtime.run import DmpExecutor

    folder.mkdir(parents=True, exist_ok=True)
    dmp = demo_dmp()
    for case in CASES:
        save_checkpoint(folder / f"checkpoint_{case}.npz", run_to_cut(dmp, case))
        whole = make_run(dmp, case).drive(DmpExecutor(dmp))
        np.savez(folder / f"uninterrupted_{case}.npz", noise_free_costs=np.array(whole.noise_free_costs),
                 dims=np.array(whole.dims), mean=whole.learner.mean)


@pytest.mark.parametrize("case", CASES)
def test_a_kept_checkpoint_resumes_to_the_uninterrupted_runs_result(case):
    from dmp_learning.runtime.checkpoint import load_checkpoint
    from dmp_learning.runtime.run import DmpExecutor

    dmp = demo_dmp()
    run = load_checkpoint(DATA / f"checkpoint_{case}.npz", make_run(dmp, case))
    assert run.update == CUT and len(run.noise_free_costs) == CUT and run.learner.r < 3
    run.drive(DmpExecutor(dmp))
    want = np.load(DATA / f"uninterrupted_{case}.npz")
    assert run.update == UPDATES + 1
    np.testing.assert_allclose(run.noise_free_costs, want["noise_free_costs"], rtol=1e-10, atol=0)
    assert run.dims == list(want["dims"])
    np.testing.assert_allclose(run.learner.mean, want["mean"], rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("case", CASES)
def test_a_checkpoint_written_now_has_the_kept_files_layout_and_values(case, tmp_path):
    from dmp_learning.runtime.checkpoint import save_checkpoint

    path = save_checkpoint(tmp_path / "now.npz", run_to_cut(demo_dmp(), case))
    with np.load(DATA / f"checkpoint_{case}.npz") as kept, np.load(path) as now:
        assert sorted(now.files) == sorted(kept.files)
        assert json.loads(str(now["meta"])).keys() == json.loads(str(kept["meta"])).keys()
        meta_now, meta_kept = json.loads(str(now["meta"])), json.loads(str(kept["meta"]))
        assert meta_now["rng"] == meta_kept["rng"] and meta_now["updater"].keys() == meta_kept["updater"].keys()
        assert meta_now["optimizer"] == meta_kept["optimizer"] == CASES[case]["optimizer"]
        for name in kept.files:
            if name != "meta":
                assert now[name].shape == kept[name].shape, name
                np.testing.assert_allclose(now[name], kept[name], rtol=1e-10, atol=1e-14, err_msg=name)


if __name__ == "__main__":
    write_files(Path(sys.argv[1]) if len(sys.argv) > 1 else DATA)
    print(f"wrote {len(CASES)} checkpoints and their uninterrupted results to {DATA}")
