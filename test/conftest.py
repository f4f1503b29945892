"""Fixtures shared by both tiers: the package built with colcon into a temporary workspace; an isolated DDS
environment; a node built in-process; a short taught model.

The tests are in two tiers: ``unit/`` (no process started, no DDS: ``make test-fast``) and ``integration/``
(nodes, the ros2 CLI, the real ros2_control, colcon).  The helper modules both use are in ``support/``.
"""
import os
import shutil
import signal
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))

import ros2control
from ros2ws import BIN, ROS2_TOOLS, WHY_NO_ROS2, Workspace
from rosproc import left_running, pick_domain_id, ros_env, taught_model, wait_for


@pytest.fixture(autouse=True)
def nothing_left_running(request):
    """An integration test fails if a process it started with ROS_HOME in its temporary folder outlives it (its
    fixtures included); such processes are killed first, so they cannot disturb the tests after it."""
    watched = "integration" in request.node.path.parts and "tmp_path" in request.fixturenames
    root = request.getfixturevalue("tmp_path") if watched else None
    yield
    if root is None:
        return
    if not left_running(root) or wait_for(lambda: not left_running(root), 10, step=0.2):
        return                                                   # (one told to stop may take a moment)
    left = left_running(root)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if left:
        pytest.fail(f"left running after the test: {sorted(left.values())}")


@pytest.fixture
def env(tmp_path):
    """The environment for a test's processes: a DDS domain of its own, loopback discovery, ROS_HOME in tmp."""
    return ros_env(tmp_path, pick_domain_id())


@pytest.fixture
def ros(env, monkeypatch):
    """A node class built in this process: ``ros(NodeClass, "name:=value", ...)`` starts rclpy's default
    context in the test's own DDS domain with those parameters and returns the node (callbacks are called by
    the test, not spun); every node is destroyed and the context shut down afterwards."""
    import rclpy

    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_HOME", "ROS_LOG_DIR"):
        monkeypatch.setenv(key, env[key])
    nodes = []

    def start(node_class, *params):
        rclpy.init(args=["node", "--ros-args", *[a for p in params for a in ("-p", p)]])
        nodes.append(node_class())
        return nodes[-1]

    yield start
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture(scope="module")
def short_model(tmp_path_factory):
    """A 4 s taught circle fitted at 50 Hz with 15 kernels: the pipeline of the demo, but quick."""
    return taught_model(tmp_path_factory.mktemp("model") / "short.yaml")


@pytest.fixture(scope="session")
def colcon_workspace(tmp_path_factory):
    """dmp_learning built by ``colcon build`` into a temporary workspace (once per test run, also when
    pytest-xdist runs it in several processes): a :class:`ros2ws.Workspace` with ``.install`` and ``.env``
    (after ``. install/setup.bash``).  Tests must not change it."""
    if shutil.which("colcon", path=str(BIN)) is None:
        pytest.fail("colcon is not installed in the test environment (make venv installs it)")
    return Workspace.built_once(tmp_path_factory)


@pytest.fixture(scope="session")
def ros2_workspace(colcon_workspace):
    """The same workspace where the real ros2 CLI is installed; skipped with the reason where it is not.

    In CI ``make venv`` installs the CLI from ../shared/ros2-tools, so a missing CLI there is an error."""
    if colcon_workspace.ros2_path() is None:
        if ROS2_TOOLS.is_dir():
            pytest.fail(f"{ROS2_TOOLS} exists but ros2 is not installed in the venv: run `make venv`")
        pytest.skip(WHY_NO_ROS2)
    return colcon_workspace


@pytest.fixture(scope="session")
def ros2_control():
    """The prebuilt ros2_control tree (controller_manager, mock hardware, joint_trajectory_controller) in the
    venv; skipped with the reason where it is not installed, an error where ../shared/ros2-control is there to
    install it from (``make venv`` does)."""
    if not ros2control.installed():
        if (ros2control.SHARED / "install.sh").is_file():
            pytest.fail(f"{ros2control.SHARED} exists but ros2_control is not installed in the venv "
                        f"({ros2control.PREFIX}): run `make venv`")
        pytest.skip(ros2control.WHY_NO_CONTROL)
    return ros2control.PREFIX


@pytest.fixture
def mock_arm(ros2_control, env, tmp_path):
    """``ros2_control_node`` with the WAM on mock hardware in this test's DDS domain, joint_state_broadcaster and
    the JointTrajectoryController ``arm_controller`` active (:class:`ros2control.MockArm`); stopped after."""
    arm = ros2control.MockArm(env, tmp_path)
    yield arm
    arm.stop()


@pytest.fixture(scope="module")
def panda():
    from dmp_learning.robot.model import load_robot
    return load_robot("panda")


@pytest.fixture(scope="module")
def ur5():
    from dmp_learning.robot.model import load_robot
    return load_robot("ur5")
