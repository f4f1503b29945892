"""Packaging with processes: colcon installs the executables and they run from the install space, the core
imports and runs with every ROS and robot library blocked (the package files: unit/test_package.py)."""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def colcon_install(colcon_workspace):
    return colcon_workspace.install


def test_colcon_installed_executable_runs_from_install_space(colcon_workspace, tmp_path):
    colcon_install = colcon_workspace.install
    script = f"{colcon_install}/dmp_learning/lib/dmp_learning/dmp-learning --help" \
             f" && python -c 'import dmp_learning, ament_index_python as a; print(dmp_learning.__file__);" \
             f" print(a.get_package_share_directory(\"dmp_learning\"))'"
    proc = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=colcon_workspace.env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "usage: dmp-learning" in proc.stdout
    module_path, share = proc.stdout.strip().splitlines()[-2:]
    assert module_path.startswith(str(colcon_install)), module_path
    assert share == str(colcon_install / "dmp_learning" / "share" / "dmp_learning")


def test_dmp_learning_is_on_path_after_sourcing_the_install_space(colcon_workspace, tmp_path):
    """After ``. install/setup.bash``, plain ``dmp-learning`` is the install space's (not the venv's)."""
    env = dict(colcon_workspace.env)
    # the venv's own console script must not be what answers: only the install space and system folders
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if Path(p) != BIN)
    found = shutil.which("dmp-learning", path=env["PATH"])
    assert found == str(colcon_workspace.install / "dmp_learning" / "bin" / "dmp-learning"), found
    proc = subprocess.run(["dmp-learning", "fit", "--help"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "usage: dmp-learning fit" in proc.stdout


BLOCKER = textwrap.dedent("""
    import importlib.abc, sys
    BLOCKED = {"rclpy", "rosidl_runtime_py", "std_msgs", "sensor_msgs", "trajectory_msgs", "builtin_interfaces",
               "pinocchio", "example_robot_data", "rosbags", "mcap", "mcap_ros2", "matplotlib"}
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked: the core must not need it")
    sys.meta_path.insert(0, Block())
""")

CORE_RUN = textwrap.dedent("""
    try:
        import rclpy
    except ImportError:
        pass
    else:
        raise SystemExit("the blocker did not block rclpy")
    import importlib, pkgutil
    import dmp_learning.core
    core = [m.name for m in pkgutil.walk_packages(dmp_learning.core.__path__, "dmp_learning.core.")]
    for name in core:                                  # every module of the core layer, whatever is added
        importlib.import_module(name)
    assert {"dmp_learning.core.dmp", "dmp_learning.core.learning", "dmp_learning.core.geometry"} <= set(core), core
    from dmp_learning.core.learning import Learner
    from dmp_learning.runtime.run import learn
    from dmp_learning.tasks.viapoint import ViaPointTask
    from dmp_learning.tools.experiments.viapoint_bench import config_for, demonstration_dmp
    task = ViaPointTask()
    hist = learn(Learner(demonstration_dmp(task), config_for("coordinated", 100.0, 5, 5, 0)), task)
    assert hist.cost.shape == (6,)
    print("core ok", hist.cost[-1] < hist.cost[0])
""")


def test_core_imports_and_runs_without_ros():
    proc = subprocess.run([sys.executable, "-c", BLOCKER + CORE_RUN], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "core ok" in proc.stdout


def test_blocker_really_blocks():
    proc = subprocess.run([sys.executable, "-c", BLOCKER + "import rclpy"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode != 0 and "blocked" in proc.stderr
