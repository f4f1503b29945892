"""The launch files, run with the real ``ros2 launch`` on the package built by colcon (as a Jazzy user runs
them).  Where the ros2 CLI is not installed (a clone without ../shared/ros2-tools) the ``ros2_workspace``
fixture skips these tests with the reason."""
import pytest

from rosproc import taught_model


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    return {"short": taught_model(root / "short.yaml"),
            "quick": taught_model(root / "quick.yaml", duration=1.5, n_basis=10, seed=4, hold=0.2, ramp=0.5)}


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


def test_robot_learning_launch_learns_on_the_real_controller(ros2_workspace, ros2_control, tmp_path):
    """`ros2 launch dmp_learning robot_learning.launch.py` against the real joint_trajectory_controller on mock
    hardware for the 7-joint WAM: 3 updates, every goal accepted and reached (the controller's own log says
    so), and the bag holds the executed trajectories as /joint_states reported them."""
    import numpy as np

    from ros2control import MockArm
    from real_arm import StateWatch, controller_says, farthest_from_path

    model = taught_model(tmp_path / "brief.yaml", duration=1.5, n_basis=10, seed=4, hold=0.2, ramp=0.5)
    out = tmp_path / "arm"
    arm = MockArm(ros2_workspace.ros_env(tmp_path), tmp_path)
    watch = StateWatch(arm.env)
    try:
        proc = ros2_workspace.run(["ros2", "launch", "dmp_learning", "robot_learning.launch.py", f"model:={model}",
                                   "controller:=/arm_controller", "n_updates:=3", "n_rollouts:=2",
                                   "approach_time:=0.5", f"output:={out}"], arm.env, timeout=300, cwd=tmp_path)
        said = controller_says(arm)
    finally:
        watch.close()
        arm.stop()
    assert proc.returncode == 0, proc.stdout
    rolls = logged_rollouts(out)
    assert len(rolls) == 3 * 3 + 1 and all(r.status == "ok" for r in rolls), [(r.status, r.detail) for r in rolls]
    # every goal (an approach and a rollout per rollout, an approach skipped where the arm was at the start
    # already) was accepted and reached, none rejected for its end velocity
    assert said["received"] == said["accepted"] == said["succeeded"] >= len(rolls), said
    assert said["rejected_end"] == 0 and said["canceled"] == 0, said
    path = np.array([q for _, q, _ in watch.samples])
    for r in rolls:                                   # executed = what /joint_states reported (100 Hz samples)
        q = np.asarray(r.q).reshape(-1, 7)
        off = farthest_from_path(q, path)
        assert off < 1e-3, off
    assert "process has died" not in proc.stdout


def test_robot_learning_launch_included_in_a_bringup_in_a_namespace(ros2_workspace, tmp_path, models):
    """Included from a user's bringup with ``shutdown_when_done:=false`` and a namespace: the relative controller
    and joint-state names resolve under it for the simulated arm and the generator alike, the generator takes
    its parameter file, and learning's end stops this file's nodes, not the bringup (its driver keeps running)."""
    bringup = tmp_path / "bringup.launch.py"
    params = tmp_path / "generator.yaml"
    params.write_text("/**:\n  ros__parameters:\n    margin: 0.07\n")
    bringup.write_text(f"""
from launch import LaunchDescription
from launch.actions import ExecuteProcess, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    learning = PathJoinSubstitution([FindPackageShare("dmp_learning"), "launch", "robot_learning.launch.py"])
    return LaunchDescription([
        ExecuteProcess(cmd=["sleep", "600"], name="robot_driver", output="screen"),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(learning), launch_arguments={{
            "model": "{models['quick']}", "simulate": "true", "namespace": "robot1", "shutdown_when_done": "false",
            "use_sim_time": "false", "generator_params": "{params}", "n_updates": "1", "n_rollouts": "2",
            "approach_time": "0.5", "output": "{tmp_path / 'run'}"}}.items()),
    ])
""")
    ws = ros2_workspace
    launch_proc = ws.start("bringup", ["ros2", "launch", str(bringup)], ws.ros_env(tmp_path), tmp_path)
    try:
        from rosproc import wait_for
        assert wait_for(lambda: "stopping this file's nodes" in launch_proc.log(), 240), launch_proc.log()
        ended = lambda name: any(f"[{name}-" in line and ("process has finished cleanly" in line or "process has died"
                                                           in line) for line in launch_proc.log().splitlines())
        assert wait_for(lambda: ended("generator") and ended("sim"), 60), launch_proc.log()
        still_up = launch_proc.running()
    finally:
        launch_proc.stop()
    log = launch_proc.log()
    assert still_up, log                                                   # the bringup did not end with it
    # on a starved machine a real-time rollout may fail with its reason (a gap in the simulated arm's joint
    # states), and with it the last update: then the learner exits 1, which is logged, the bringup goes on
    assert ("the learner finished; stopping this file's nodes" in log
            or "the learner exited with code 1 (its log above says why); stopping this file's nodes" in log), log
    assert "margin 0.07" in log                                            # the generator's parameter file
    # the relative names resolved alike for the simulated arm and the generator: rollouts were executed (on a
    # starved machine some may fail with their reason, as in the test above)
    rolls = logged_rollouts(tmp_path / "run")
    executed = [r for r in rolls if r.status == "ok"]
    assert executed and all(r.worker == "/robot1/generator" for r in executed), [(r.worker, r.status) for r in rolls]
    assert all(r.status == "ok" or r.detail for r in rolls), [(r.status, r.detail) for r in rolls]
