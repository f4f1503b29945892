"""Parameters through the real ros2 CLI on a colcon-built workspace: every node answers --help without
starting; `ros2 param set` of an invalid value or of a read-only parameter is refused while the node keeps
running and `ros2 param get` still shows the value in use; a valid run-time value is applied.

Needs the ros2 CLI (../shared/ros2-tools/install.sh, which `make venv` runs in CI); skipped with the reason
where it is absent.  Each test has its own ROS domain, loopback discovery and ROS_HOME; `ros2 param` runs
with --no-daemon, so no ros2 daemon is left behind.
"""
import pytest

from ros2ws import node_class, node_modules
from rosproc import wait_for


@pytest.mark.parametrize("module", node_modules())
def test_ros2_run_help_lists_the_parameters_and_starts_nothing(module, ros2_workspace, tmp_path):
    env = ros2_workspace.ros_env(tmp_path)
    proc = ros2_workspace.run(["ros2", "run", "dmp_learning", module, "--help"], env, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout
    out = proc.stdout
    assert f"ros2 run dmp_learning {module}" in out and "--ros-args -p" in out, out
    for p in node_class(module).PARAMETERS:
        assert p.name in out and p.description in out, (p.name, out)
    # nothing started: no ROS log line, no log folder, no file written where it ran
    assert "[INFO]" not in out and not (tmp_path / "ros_home" / "log").exists(), out
    assert sorted(x.name for x in tmp_path.iterdir()) == ["ros_home"]


def test_dmp_learning_through_ros2_run(ros2_workspace, tmp_path):
    proc = ros2_workspace.run(["ros2", "run", "dmp_learning", "dmp-learning", "--help"],
                              ros2_workspace.ros_env(tmp_path), timeout=120, cwd=tmp_path)
    assert proc.returncode == 0 and "usage: dmp-learning" in proc.stdout, proc.stdout


def test_param_set_is_validated_refused_or_applied(ros2_workspace, tmp_path):
    ws = ros2_workspace
    env = ws.ros_env(tmp_path)
    recorder = ws.start("recorder", ["ros2", "run", "dmp_learning", "recorder", "--ros-args",
                                     "-p", f"output:={tmp_path / 'bag'}", "-p", "topic:=/nobody/joint_states"],
                        env, tmp_path)

    def param(*args):
        """`ros2 param ...`, asked again while a fresh CLI process has not discovered the node yet (it sent
        nothing then); the last answer."""
        answers = []

        def ask():
            answers.append(ws.run(["ros2", "param", *args, "--no-daemon"], env, timeout=60, cwd=tmp_path))
            return "Node not found" not in answers[-1].stdout
        wait_for(ask, 90, step=0.2)
        return answers[-1]

    def get(name):
        return param("get", "/recorder", name).stdout.strip()

    try:
        # poll: right after start, or on a loaded machine, the node may not be discoverable yet
        assert wait_for(lambda: get("motion_threshold") == "Double value is: 0.05", 90, step=0.5), \
            recorder.log()
        # each ros2 CLI call costs a few seconds of start-up and discovery: one invalid value and one read-only
        # parameter here; the other checks and types are covered in-process by test_node_common.py
        out = param("set", "/recorder", "motion_threshold", "-1.0").stdout
        assert "Setting parameter failed: motion_threshold must be a positive number, got -1.0" in out, out
        out = param("set", "/recorder", "topic", "/other/joint_states").stdout
        assert "Setting parameter failed" in out and "read-only" in out, out
        assert recorder.running(), recorder.log()
        assert get("motion_threshold") == "Double value is: 0.05"

        out = param("set", "/recorder", "still_time", "0.25").stdout
        assert "Set parameter successful" in out, out
        assert get("still_time") == "Double value is: 0.25"
        assert wait_for(lambda: "parameter still_time set to 0.25" in recorder.log(), 30), recorder.log()
        # applied, not only stored: with no publisher, a no_data_timeout set now makes the recorder give up
        out = param("set", "/recorder", "no_data_timeout", "1.0").stdout
        assert "Set parameter successful" in out, out
        assert recorder.wait(timeout=60) == 1, recorder.log()
    finally:
        recorder.stop()
    log = recorder.log()
    assert "giving up" in log and "within 1.0 s" in log, log
