"""Packaging contract: colcon build places the executables; the core runs without any ROS or robot library."""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PACKAGE_FILES = ("package.xml", "setup.py", "setup.cfg", "resource", "dmp_learning", "config", "msg_defs")


def console_scripts():
    """Executable names declared in setup.py (what ros2 run can start)."""
    namespace = {}
    source = (REPO / "setup.py").read_text()
    import setuptools
    calls = []
    original = setuptools.setup
    setuptools.setup = lambda **kw: calls.append(kw)
    try:
        exec(compile(source, "setup.py", "exec"), namespace)
    finally:
        setuptools.setup = original
    return [spec.split("=")[0].strip() for spec in calls[0]["entry_points"]["console_scripts"]]


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    if shutil.which("colcon", path=str(BIN)) is None:
        pytest.fail("colcon is not installed in the test environment (make venv installs it)")
    root = tmp_path_factory.mktemp("colcon")
    src = root / "src" / "dmp_learning"
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif (REPO / name).exists():
            shutil.copy(REPO / name, src / name)
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run([str(BIN / "colcon"), "build", "--base-paths", "src"], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root / "install"


def test_colcon_build_places_every_executable(colcon_install):
    lib = colcon_install / "dmp_learning" / "lib" / "dmp_learning"
    names = console_scripts()
    assert "dmp-learning" in names
    for name in names:
        exe = lib / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
    share = colcon_install / "dmp_learning" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "dmp_learning").is_file()
    assert (share / "dmp_learning" / "package.xml").is_file()


def test_colcon_installed_executable_runs_from_install_space(colcon_install, tmp_path):
    script = f"source {colcon_install}/setup.bash && {colcon_install}/dmp_learning/lib/dmp_learning/dmp-learning --help" \
             f" && python -c 'import dmp_learning, ament_index_python as a; print(dmp_learning.__file__);" \
             f" print(a.get_package_share_directory(\"dmp_learning\"))'"
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", AMENT_PREFIX_PATH=sys.prefix)
    proc = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "usage: dmp-learning" in proc.stdout
    module_path, share = proc.stdout.strip().splitlines()[-2:]
    assert module_path.startswith(str(colcon_install)), module_path
    assert share == str(colcon_install / "dmp_learning" / "share" / "dmp_learning")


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
    from dmp_learning import kernels, dmp, exploration, pi2, coordination, learning
    from dmp_learning.tasks.viapoint import ViaPointTask
    from dmp_learning.experiments.viapoint import config_for, demonstration_dmp
    task = ViaPointTask()
    hist = learning.learn(learning.Learner(demonstration_dmp(task), config_for("coordinated", 100.0, 5, 5, 0)), task)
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
