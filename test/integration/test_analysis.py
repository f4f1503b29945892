"""Offline commands: info, analyse, compare, export on bags made by the nodes' own writers; replay over DDS."""
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rosproc import BIN, Proc, pick_domain_id, ros_env


def cli(*args):
    return subprocess.run([str(BIN / "dmp-learning"), *map(str, args)], capture_output=True, text=True, timeout=300)


def png_size(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    return struct.unpack(">II", data[16:24])


def make_run(folder, coordination="cmu", updates=4, seed=0):
    """A learning run folder written exactly as the learner node writes it, driven in-process."""
    from dmp_learning.bags import records
    from dmp_learning.bags.writer import BagWriter
    from dmp_learning.core.demonstration import fit_recording
    from dmp_learning.core.learning import LearnConfig, Learner
    from dmp_learning.robot.model import load_robot
    from dmp_learning.robot.simulator import ComputedTorqueSim
    from dmp_learning.robot.teach import circle_demonstration
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.run import LearningRun
    from dmp_learning.runtime.safety import Limits
    from dmp_learning.tools.experiments.circle_bench import circle_task

    folder.mkdir(parents=True)
    robot = load_robot("wam7")
    t, q = circle_demonstration(robot, duration=4.0, hold=0.5, seed=seed)
    with BagWriter(folder / "demonstration") as w:
        from dmp_learning.bags import types
        store = types.typestore()
        hdr = store.types["std_msgs/msg/Header"]
        for ti, qi in zip(t, q):
            ns = int(ti * 1e9) + 1
            msg = types.make(types.JOINT_STATE, header=hdr(stamp=types.time_msg(ns), frame_id=""),
                             name=list(robot.joint_names), position=qi, velocity=np.zeros(0), effort=np.zeros(0))
            w.write("/joint_states", types.JOINT_STATE, msg, ns)
    dmp = fit_recording(t, q, n_basis=12, rate=50.0, joint_names=list(robot.joint_names)).dmp
    dmp.save(folder / "demonstration.yaml")
    cfg = LearnConfig(coordination=coordination, variance=4.0, cma=True, n_updates=updates, seed=seed)
    run = LearningRun(Learner(dmp, cfg), circle_task(dmp, robot))
    config = {"model": str(folder / "demonstration.yaml"), "robot": "wam7", "task": "circle",
              **cfg.to_dict(), "coordination_param": str(coordination), "joint_names": list(robot.joint_names)}
    bag = BagWriter(folder / "rollouts")
    records.write_run_config(bag, config, 1)
    gen = ReferenceGenerator(dmp, Limits.from_robot(robot))
    sim = ComputedTorqueSim(robot, rate=500.0)
    from dmp_learning.runtime.run import Outcome
    stamp = 10
    while not run.done:
        for job in run.start_update():
            ref = gen.reference(job.theta, job.theta_e)
            res = sim.run(ref.t, ref.q, ref.qd, ref.qdd)
            run.record(job.id, Outcome("ok", worker="/sim", t=res.t, q=res.q, qd=res.qd, qdd=res.qdd, effort=res.effort,
                                       q_cmd=ref.q, qd_cmd=ref.qd, qdd_cmd=ref.qdd))
        stamp += 10
        rec = run.finish_update(before_tell=lambda j, o, s=stamp: records.write_rollouts(bag, j, o, cfg.strategy, s, 7))
        records.write_update(bag, rec, stamp)
    bag.close()
    return run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    return {name: (base / name, make_run(base / name, coord, seed=seed))
            for name, coord, seed in (("cmu0", "cmu", 0), ("cmu1", "cmu", 1), ("r4", 4, 0))}


def test_info_reports_the_run(runs):
    folder, run = runs["cmu0"]
    proc = cli("info", folder)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "/rollouts" in out and "dmp_learning/msg/Rollout" in out and " 45" in out     # 4 x 11 + 1
    assert "strategy standard" in out and "coordination cmu" in out
    assert f"initial {run.noise_free_costs[0]:.4g}" in out and f"final {run.noise_free_costs[-1]:.4g}" in out
    demo = cli("info", folder / "demonstration")
    assert demo.returncode == 0 and "joint states on /joint_states: joints wam_j1" in demo.stdout


def test_analyse_writes_figures_and_report_matching_the_bag(runs, tmp_path):
    folder, run = runs["cmu0"]
    proc = cli("analyse", folder, "--out", tmp_path / "a")
    assert proc.returncode == 0, proc.stderr
    sizes = {p.name: png_size(p) for p in (tmp_path / "a").glob("*.png")}
    assert sizes == {"learning_curve.png": (800, 500), "exploration.png": (800, 500), "wrist_paths.png": (800, 500),
                     "dmp_fit.png": (1000, 700), "coordination.png": (800, 500), "covariance.png": (800, 500)}
    report = (tmp_path / "a" / "report.md").read_text()
    assert f"| initial cost | {run.noise_free_costs[0]:.4g} |" in report
    assert f"| final cost | {run.noise_free_costs[-1]:.4g} |" in report
    from dmp_learning.bags.runs import load_run
    data = load_run(folder)
    # r in the cost's count: the r of the policy each noise-free cost was executed with
    assert np.array_equal(data.r_policy, run.dims)
    assert data.drops == [(u, int(run.dims[u])) for u in range(1, len(run.dims)) if run.dims[u] < run.dims[u - 1]]
    assert f"| r | {run.dims[0]} -> {run.dims[-1]} |" in report
    assert np.allclose(data.cost, run.noise_free_costs)
    assert "| demonstrated |" in report and "| final (update 4) |" in report


def test_compare_groups_repetitions(runs, tmp_path):
    (a, ra), (b, rb), (c, rc) = runs["cmu0"], runs["cmu1"], runs["r4"]
    proc = cli("compare", a, b, c, "--labels", "cmu,cmu,r=4", "--out", tmp_path / "c")
    assert proc.returncode == 0, proc.stderr
    assert png_size(tmp_path / "c" / "compare.png") == (800, 500)
    table = (tmp_path / "c" / "compare.md").read_text()
    assert "| cmu | 2 |" in table
    assert f"| r=4 | 1 | {rc.noise_free_costs[0]:.4g} | {rc.noise_free_costs[-1]:.4g} |" in table
    assert f"{np.median([ra.noise_free_costs[-1], rb.noise_free_costs[-1]]):.4g}" in table
    bad = cli("compare", a, b, "--labels", "x", "--out", tmp_path / "c2")
    assert bad.returncode == 2 and "--labels must name each" in bad.stderr


def test_export_csv_and_npz(runs, tmp_path):
    folder, run = runs["cmu0"]
    proc = cli("export", folder / "rollouts", "--topic", "/updates", "--format", "npz", "-o", tmp_path / "u.npz")
    assert proc.returncode == 0, proc.stderr
    z = np.load(tmp_path / "u.npz")
    assert np.allclose(z["noise_free_cost"], run.noise_free_costs) and list(z["update"]) == list(range(5))
    proc = cli("export", folder / "demonstration", "--topic", "/joint_states", "--format", "csv",
               "-o", tmp_path / "q.csv")
    assert proc.returncode == 0, proc.stderr
    rows = (tmp_path / "q.csv").read_text().splitlines()
    from dmp_learning.bags.reader import Bag
    n = Bag(folder / "demonstration").counts["/joint_states"]
    assert rows[0].split(",")[3] == "position[wam_j1]" and len(rows) == 1 + n and n > 2000


def test_bad_input_is_one_line_exit_2(runs, tmp_path):
    folder, _ = runs["cmu0"]
    (tmp_path / "empty").mkdir()
    cases = [("info", tmp_path / "empty"), ("analyse", folder / "demonstration"),
             ("export", folder / "rollouts", "--topic", "/nope", "-o", tmp_path / "x.csv")]
    for args in cases:
        proc = cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and proc.stderr.startswith("dmp-learning: error:")
    assert "no learning records" in cli("analyse", folder / "demonstration").stderr


def test_truncated_bag_reads_what_it_can(runs, tmp_path):
    folder, _ = runs["cmu0"]
    import shutil
    cut = tmp_path / "cut"
    shutil.copytree(folder / "rollouts", cut)
    (cut / "metadata.yaml").unlink()                     # as if the learner had been killed
    mcap = next(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])
    proc = cli("info", cut)
    assert proc.returncode == 0, proc.stderr
    assert "warning:" in proc.stdout and "truncated" in proc.stdout


def test_replay_republishes_every_message(runs, tmp_path):
    """The recorder stops by itself on the stamp of the bag's last message (replayed with its own stamps), so
    the test waits for that, not for a time, before comparing every message."""
    from dmp_learning.bags.reader import Bag, joint_states

    folder, _ = runs["cmu0"]
    stamps, _, q_in, _, _ = joint_states(Bag(folder / "demonstration"), absolute=True)
    steps_ns = np.diff(np.asarray(stamps, dtype=np.int64))
    duration = float(int(stamps[-1]) - int(stamps[0]) - steps_ns.min() / 2) * 1e-9    # reached by the last stamp only
    env = ros_env(tmp_path, pick_domain_id())
    out = tmp_path / "again"
    rec = Proc("recorder", ["recorder", "--ros-args", "-p", f"output:={out}", "-p", "topic:=/replayed",
                            "-p", "start_mode:=immediate", "-p", f"duration:={duration!r}"], env, tmp_path)
    rep = Proc("replay", ["replay", "--ros-args", "-p", f"bag:={folder / 'demonstration'}", "-p",
                          "output_topic:=/replayed", "-p", "speed:=4.0", "-p", "restamp:=false"], env, tmp_path)
    try:
        assert rep.wait(timeout=60) == 0, rep.log()
        assert rec.wait(timeout=60) == 0, rec.log()
    finally:
        codes = rep.stop(), rec.stop()
    assert codes == (0, 0), rec.log()
    _, _, q_out, _, _ = joint_states(Bag(out))
    assert q_out.shape == q_in.shape and np.array_equal(q_out, q_in)
