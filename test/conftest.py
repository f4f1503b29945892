"""Session fixtures shared by test files: the package built with colcon into a temporary workspace."""
import shutil

import pytest

from ros2ws import BIN, ROS2_TOOLS, WHY_NO_ROS2, Workspace


@pytest.fixture(scope="session")
def colcon_workspace(tmp_path_factory):
    """dmp_learning built by ``colcon build`` into a temporary workspace (once per session): a
    :class:`ros2ws.Workspace` with ``.install`` and ``.env`` (after ``. install/setup.bash``)."""
    if shutil.which("colcon", path=str(BIN)) is None:
        pytest.fail("colcon is not installed in the test environment (make venv installs it)")
    return Workspace(tmp_path_factory.mktemp("colcon_ws")).build()


@pytest.fixture(scope="session")
def ros2_workspace(colcon_workspace):
    """The same workspace where the real ros2 CLI is installed; skipped with the reason where it is not.

    In CI ``make venv`` installs the CLI from ../shared/ros2-tools, so a missing CLI there is an error."""
    if colcon_workspace.ros2_path() is None:
        if ROS2_TOOLS.is_dir():
            pytest.fail(f"{ROS2_TOOLS} exists but ros2 is not installed in the venv: run `make venv`")
        pytest.skip(WHY_NO_ROS2)
    return colcon_workspace
