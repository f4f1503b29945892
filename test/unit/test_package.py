"""Packaging contract: colcon build places the executables; the core runs without any ROS or robot library."""
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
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
def colcon_install(colcon_workspace):
    return colcon_workspace.install


def test_colcon_build_places_every_executable(colcon_install):
    lib = colcon_install / "dmp_learning" / "lib" / "dmp_learning"
    names = console_scripts()
    assert "dmp-learning" in names
    for name in names:
        exe = lib / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
    launcher = colcon_install / "dmp_learning" / "bin" / "dmp-learning"
    assert launcher.is_file() and os.access(launcher, os.X_OK), f"{launcher} missing or not executable"
    share = colcon_install / "dmp_learning" / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / "dmp_learning").is_file()
    assert (share / "dmp_learning" / "package.xml").is_file()


ROSDEP = REPO.parent / "shared" / "reference" / "rosdep"


def package_keys():
    """(tag, key) of every <*depend> element of package.xml."""
    import xml.etree.ElementTree as ET

    root = ET.parse(REPO / "package.xml").getroot()
    return [(el.tag, el.text.strip()) for el in root if el.tag.endswith("depend")]


def test_every_package_xml_key_resolves_with_rosdep():
    """`rosdep install --from-paths src --ignore-src` resolves each key as a Jazzy package or a rosdep key."""
    if not ROSDEP.is_dir():
        pytest.skip(f"{ROSDEP} is not beside this clone: the snapshot of Jazzy's package names and rosdep keys "
                    f"that this test checks package.xml against is missing")
    known = set()
    for name in ("jazzy-packages.txt", "python.txt", "base.txt"):
        known.update(line.strip() for line in (ROSDEP / name).read_text().splitlines() if line.strip())
    keys = package_keys()
    assert len(keys) > 10 and ("exec_depend", "rclpy") in keys
    unknown = [f"<{tag}>{key}</{tag}>" for tag, key in keys if key not in known]
    assert not unknown, f"not a Jazzy package nor a rosdep key: {', '.join(unknown)}"
    for needed in ("control_msgs", "launch_ros", "ros2launch", "mcap-ros2-support"):
        assert ("exec_depend", needed) in keys, needed
