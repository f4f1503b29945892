"""The launch files, run with the real ``ros2 launch`` on the package built by colcon (as a Jazzy user runs
them).  Where the ros2 CLI is not installed (a clone without ../shared/ros2-tools) the ``ros2_workspace``
fixture skips these tests with the reason."""
import pytest

from rosproc import taught_model


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    return {"short": taught_model(root / "short.yaml"),
            "quick": taught_model(root / "quick.yaml", duration=2.5, n_basis=10, seed=4, hold=0.3, ramp=0.8)}


def launch(ws, tmp_path, *args, timeout=240):
    env = ws.ros_env(tmp_path)
    proc = ws.run(["ros2", "launch", "dmp_learning", *args], env, timeout=timeout, cwd=tmp_path)
    return proc.returncode, proc.stdout


def logged_rollouts(out):
    from dmp_learning.bags.reader import Bag
    return [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]


def test_sim_learning_launch_runs_a_short_job_and_leaves_its_bag(ros2_workspace, tmp_path, models):
    out = tmp_path / "run"
    code, log = launch(ros2_workspace, tmp_path, "sim_learning.launch.py", f"model:={models['short']}",
                       "workers:=2", "n_updates:=2", f"output:={out}")
    assert code == 0, log
    rolls = logged_rollouts(out)
    assert len(rolls) == 2 * 11 + 1 and all(r.status == "ok" for r in rolls)
    assert {r.worker for r in rolls} == {"/generator_1", "/generator_2"}
    assert (out / "learned.yaml").is_file() and (out / "summary.md").is_file()
    import yaml
    from dmp_learning.bags.reader import Bag
    cfg = yaml.safe_load(next(m for *_, m in Bag(out / "rollouts").messages(["/run_config"])).yaml)
    assert cfg["max_in_flight"] == 6                 # each worker holds its share of an update: one sim batch
    assert "process has died" not in log                              # every process ended cleanly


def test_sim_learning_launch_on_another_robot_with_a_task_and_its_settings(ros2_workspace, tmp_path):
    """The panda given as its URDF file, gripper fingers included (9 joints for a 7-joint model), named once,
    with the via-point task and its settings on the launch line: sims and generators take the model's joints."""
    from dmp_learning.robot.model import EXAMPLE_ROBOT_DATA, _example_robot_data_dir

    urdf = _example_robot_data_dir() / EXAMPLE_ROBOT_DATA["panda"][0]
    model = taught_model(tmp_path / "panda.yaml", robot="panda")
    out = tmp_path / "panda_run"
    code, log = launch(ros2_workspace, tmp_path, "sim_learning.launch.py", f"model:={model}", f"robot:={urdf}",
                       "workers:=1", "n_updates:=1", "n_rollouts:=3", "task:=viapoint",
                       "task_params:=points=[[0.45, 0.05, 0.45]], times=[2.0], tolerance=0.01", f"output:={out}")
    assert code == 0, log
    rolls = logged_rollouts(out)
    assert len(rolls) == 4 + 1 and all(r.status == "ok" for r in rolls), [r.detail for r in rolls]
    assert list(rolls[0].error_names) == ["via 1"] and "via" in rolls[0].term_names, rolls[0].term_names
    import yaml
    from dmp_learning.bags.reader import Bag
    cfg = yaml.safe_load(next(m for *_, m in Bag(out / "rollouts").messages(["/run_config"])).yaml)
    assert cfg["robot"] == str(urdf) and cfg["task"] == "viapoint" and cfg["task_settings"]["tolerance"] == 0.01


def test_robot_learning_launch_drives_the_simulated_controller(ros2_workspace, tmp_path, models):
    """The file for a real arm, with ``simulate:=true`` standing in for the arm's controller."""
    out = tmp_path / "arm"
    code, log = launch(ros2_workspace, tmp_path, "robot_learning.launch.py", f"model:={models['quick']}",
                       "simulate:=true", "n_updates:=1", "n_rollouts:=2", "approach_time:=0.5", f"output:={out}")
    assert code == 0, log
    rolls = logged_rollouts(out)
    # every rollout went through the simulated controller; on a starved machine a real-time rollout may fail
    # with its reason (a gap in the joint states), which the run survives, so only most must succeed
    seen = [(r.status, r.worker, r.detail) for r in rolls]
    assert len(rolls) == 3 + 1 and all(r.worker == "/generator" for r in rolls), seen
    assert all(r.status == "ok" or (r.status == "failed" and r.detail) for r in rolls), seen
    assert sum(r.status == "ok" for r in rolls) >= 3, seen


def test_a_failing_learner_makes_the_launch_fail(ros2_workspace, tmp_path):
    code, log = launch(ros2_workspace, tmp_path, "sim_learning.launch.py", f"model:={tmp_path / 'missing.yaml'}",
                       "workers:=1", f"output:={tmp_path / 'x'}", timeout=90)
    assert code != 0 and "the learner exited with code 2" in log, log


def test_record_launch_records_a_taught_demonstration(ros2_workspace, tmp_path):
    env = ros2_workspace.ros_env(tmp_path)
    teacher = ros2_workspace.start("teacher", ["ros2", "run", "dmp_learning", "sim", "--ros-args", "-p", "mode:=teach",
                                               "-p", "teach_duration:=5.0", "-p", "publish_rate:=100.0"], env, tmp_path)
    bag = tmp_path / "demo"
    try:
        proc = ros2_workspace.run(["ros2", "launch", "dmp_learning", "record.launch.py", f"output:={bag}",
                                   "start_mode:=immediate", "duration:=2.0"], env, timeout=90, cwd=tmp_path)
    finally:
        teacher.stop()
    assert proc.returncode == 0, proc.stdout
    from dmp_learning.bags.reader import Bag
    reader = Bag(bag)
    assert reader.counts.get("/joint_states", 0) > 0, reader.counts
    *_, first = next(iter(reader.messages(["/joint_states"])))
    assert list(first.name)[:2] == ["wam_j1", "wam_j2"]
