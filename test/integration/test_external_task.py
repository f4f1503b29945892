"""The external task: rollouts scored by a separate node of the user's own (test/support/external_scorer.py),
over DDS."""
import sys
from pathlib import Path

import numpy as np
import pytest

from rosproc import Proc, batch_worker, wait_for_workers

SCORER = Path(__file__).resolve().parents[1] / "support" / "external_scorer.py"
TARGET = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 0.0, 0.0])


def scorer(env, cwd, *options):
    return Proc("scorer", [sys.executable, str(SCORER), "--target", ",".join(map(str, TARGET)), *options], env, cwd)


def learner(env, cwd, model, out, *params):
    args = ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}", "-p", "task:=external",
            "-p", "n_rollouts:=4", "-p", "seed:=1", "-p", "robot:=wam7"]
    for p in params:
        args += ["-p", p]
    return Proc("learner", args, env, cwd)


def test_costs_come_from_the_users_node_and_a_missing_or_bad_answer_fails_only_that_rollout(tmp_path, env,
                                                                                             short_model):
    out = tmp_path / "run"
    procs = [scorer(env, tmp_path, "--silent", "1", "--short", "2", "--total", "3")]
    procs += batch_worker(1, short_model, env, tmp_path)
    wait_for_workers(env, ["/generator_1"])
    learn = learner(env, tmp_path, short_model, out, "n_updates:=2", "task_params:=timeout=3.0")
    try:
        assert learn.wait(timeout=120) == 0, learn.log()
    finally:
        codes = [learn.stop()] + [p.stop() for p in procs]
    assert codes == [0] * 4, learn.log() + procs[0].log()

    from dmp_learning.bags.reader import Bag
    rollouts = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rollouts) == 2 * 5 + 1
    by_index = {}
    for r in rollouts:
        by_index.setdefault(r.index, []).append(r)
    for r in by_index[1]:                                   # the scorer never answers index 1
        assert r.status == "failed" and "no cost for" in r.detail and "within 3 s" in r.detail, r.detail
        assert len(r.q) == r.n_steps * 7                      # its executed trajectory is kept
    for r in by_index[2]:                                   # answered with 3 values for N steps
        assert r.status == "failed" and f"1 value (a total) or {r.n_steps}" in r.detail, r.detail
    for k in (0, 3, 4):                                     # 4: the noise-free rollout of updates 0 and 1
        for r in by_index[k]:
            assert r.status == "ok", r.detail
            q = np.asarray(r.q).reshape(r.n_steps, 7)
            expected = np.sum((q - TARGET) ** 2, axis=1)    # the scorer's rule, on what the bag says was executed
            if k == 3:                                      # one total, counted at the last step
                assert np.allclose(r.cost[:-1], 0.0) and r.cost[-1] == pytest.approx(expected.sum(), rel=1e-9)
            else:
                assert np.allclose(r.cost, expected, rtol=1e-9, atol=1e-12)
    log = learn.log()
    assert "no cost for" in log and "task/cost" in log      # the reasons reach the learner's log


def test_no_answer_at_all_stops_the_run_with_the_reason(tmp_path, env, short_model):
    out = tmp_path / "run"
    procs = [scorer(env, tmp_path, "--silent", "0,1,2,3,4")]
    procs += batch_worker(1, short_model, env, tmp_path)
    wait_for_workers(env, ["/generator_1"])
    learn = learner(env, tmp_path, short_model, out, "n_updates:=3", "task_params:=timeout=2.0")
    try:
        code = learn.wait(timeout=90)
    finally:
        codes = [learn.stop()] + [p.stop() for p in procs]
    assert code == 1 and codes[1:] == [0, 0, 0], learn.log()
    log = learn.log()
    assert "no rollout of update 0 executed" in log and "no cost for" in log, log
    from dmp_learning.bags.reader import Bag
    bag = Bag(out / "rollouts")
    assert bag.counts["/rollouts"] == 5 and bag.counts["/updates"] == 1     # closed, nothing lost


def test_bad_task_settings_are_one_line_errors(tmp_path, env, short_model):
    learn = learner(env, tmp_path, short_model, tmp_path / "run", "task_params:=timeout=-1")
    assert learn.wait(timeout=30) == 2
    learn.stop()
    lines = [ln for ln in learn.log().splitlines() if "invalid parameter" in ln]
    assert lines and "timeout" in lines[0] and "positive" in lines[0], learn.log()
