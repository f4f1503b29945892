"""Every script of examples/ run as a user runs it, a process each, outputs in a temporary folder: the learned
cost below the initial one, PNG pictures, files that read back and agree with the package's own reading."""
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "examples").is_dir())
EXAMPLES = ROOT / "examples"
#: Stands in for ``python SCRIPT ARGS`` with dmp_learning impossible to import.
WITHOUT_PACKAGE = ("import runpy, sys; sys.modules['dmp_learning'] = None; sys.argv = sys.argv[1:]; "
                   "runpy.run_path(sys.argv[0], run_name='__main__')")


def run_example(name, *args, cwd, env=None, block_package=False):
    """Run ``examples/<name>`` with ``args`` in ``cwd``; returns its stdout (the test fails on a non-zero exit)."""
    env = dict(os.environ if env is None else env, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [env.get("PYTHONPATH")] if p])
    launch = [sys.executable, "-c", WITHOUT_PACKAGE] if block_package else [sys.executable]
    proc = subprocess.run(launch + [str(EXAMPLES / name), *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def number(text, label):
    """The number printed after ``label:`` (the last such line)."""
    found = re.findall(rf"^{re.escape(label)}: (\S+)", text, flags=re.M)
    assert found, f"no line '{label}: ...' in:\n{text}"
    return float(found[-1])


def assert_png(path):
    """``path`` is a PNG image the size of the example's picture in examples/images/ (a changed figure must be
    committed there again)."""
    import matplotlib.image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG file"
    shown = EXAMPLES / "images" / path.name
    assert shown.is_file(), f"examples/images/ lacks {path.name}, the picture examples/README.md shows"
    assert matplotlib.image.imread(path).shape == matplotlib.image.imread(shown).shape, \
        f"{path.name} no longer has the size of examples/images/{path.name}: commit the new picture there"


def test_learn_viapoint(tmp_path):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.tasks import Rollout
    from dmp_learning.tasks.viapoint import ViaPointTask

    out = run_example("learn_viapoint.py", "--out", tmp_path / "out", "--updates", 25, cwd=tmp_path)
    initial, learned = number(out, "initial cost"), number(out, "learned cost")
    assert learned < 0.5 * initial, out
    distances = [float(m) for m in re.findall(r"via 1 ([-0-9.]+)", out)]
    assert len(distances) == 2 and distances[1] < distances[0], out          # the tool got nearer the via-point
    # the saved model is the learned policy: its cost, recomputed here, is the one printed
    model = Dmp.load(tmp_path / "out" / "viapoint_learned.yaml")
    q, qd, qdd = model.rollout()
    cost = ViaPointTask().evaluate(Rollout(t=model.times(), q=q, qd=qd, qdd=qdd, q_cmd=q, qd_cmd=qd,
                                           qdd_cmd=qdd)).costs.sum()
    assert cost == pytest.approx(learned, rel=1e-5)
    assert_png(tmp_path / "out" / "learn_viapoint.png")


def test_learn_from_bag(tmp_path):
    from rosbags.highlevel import AnyReader

    from dmp_learning.core.dmp import Dmp
    from dmp_learning.robot.model import load_robot

    out_dir = tmp_path / "out"
    out = run_example("learn_from_bag.py", "--out", out_dir, "--updates", 10, cwd=tmp_path)
    assert number(out, "learned cost") < number(out, "initial cost"), out
    r = re.search(r"^coordination dimension r: 7 -> (\d+)$", out, flags=re.M)
    assert r and 1 <= int(r.group(1)) <= 7, out
    names = list(load_robot("wam7").joint_names)
    with AnyReader([out_dir / "demonstration"]) as reader:         # the bag it wrote, read by rosbags itself
        (connection,) = reader.connections
        assert (connection.topic, connection.msgtype) == ("/joint_states", "sensor_msgs/msg/JointState")
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(msgs) == 501 and all(list(m.name) == names for m in msgs)     # 4 s + 2 x 0.5 s still, 100 Hz
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    assert np.all(np.diff(stamps) == 10**7)
    model = Dmp.load(out_dir / "circle.yaml")
    assert model.joint_names == names and model.n_basis == 15 and model.dt == pytest.approx(0.02)
    assert_png(out_dir / "learn_from_bag.png")
    again = run_example("learn_from_bag.py", "--out", out_dir, "--updates", 10, cwd=tmp_path)   # reuses the bag
    assert number(again, "learned cost") == number(out, "learned cost")


def test_custom_task(tmp_path):
    out = run_example("custom_task.py", "--out", tmp_path / "out", "--updates", 25, cwd=tmp_path)
    assert number(out, "learned cost") < 0.1 * number(out, "initial cost"), out
    before, after = (float(m) for m in re.findall(r"^tool clearance \w+ learning: (\S+) mm$", out, flags=re.M))
    assert before < 0 < after, out                  # the initial swing hits the obstacle, the learned one not
    assert_png(tmp_path / "out" / "custom_task.png")


def check_read_run(out, run):
    """What read_run_bag.py printed about ``run`` agrees with the package's reader of the same bags."""
    from dmp_learning.bags.runs import load_run

    data = load_run(run)
    assert number(out, "updates") == data.update.size
    assert number(out, "initial cost") == pytest.approx(data.cost[0], rel=1e-5)
    assert number(out, "learned cost") == pytest.approx(data.cost[-1], rel=1e-5)
    counts = {topic: int(n) for topic, n in re.findall(r"^\S+\.mcap: (\S+) \(.*\): (\d+) messages$", out, flags=re.M)}
    assert counts["/updates"] == data.update.size and counts["/rollouts"] == data.logged_rollouts, out


def test_read_run_bag_of_its_own_run(tmp_path):
    out_dir = tmp_path / "out"
    out = run_example("read_run_bag.py", "--out", out_dir, cwd=tmp_path)
    check_read_run(out, out_dir / "run")
    assert number(out, "learned cost") < number(out, "initial cost")
    assert_png(out_dir / "read_run_bag.png")
    # given the run, the reading needs no dmp_learning at all
    again = run_example("read_run_bag.py", out_dir / "run", "--out", tmp_path / "again", cwd=tmp_path,
                        block_package=True)
    check_read_run(again, out_dir / "run")
    assert_png(tmp_path / "again" / "read_run_bag.png")


def test_read_run_bag_of_a_learner_node_run(tmp_path, env, short_model):
    from rosproc import Proc, batch_worker

    run = tmp_path / "run"
    worker = batch_worker(1, short_model, env, tmp_path)
    learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={short_model}", "-p", f"output:={run}",
                               "-p", "robot:=wam7", "-p", "workers:=[/generator_1]", "-p", "n_updates:=2",
                               "-p", "seed:=1"],
                   env, tmp_path)
    try:
        assert learner.wait(timeout=180) == 0, learner.log()
    finally:
        codes = [learner.stop()] + [p.stop() for p in worker]
    assert codes == [0, 0, 0], learner.log()
    out = run_example("read_run_bag.py", run, "--out", tmp_path / "out", cwd=tmp_path, env=env, block_package=True)
    check_read_run(out, run)
    assert number(out, "updates") == 3
    assert_png(tmp_path / "out" / "read_run_bag.png")
