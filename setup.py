"""ament_python package definition for dmp_learning.

Runtime dependencies that exist on PyPI under the same distribution name on a ROS install are listed in
``install_requires``; the ROS client libraries and the robot/bag stack are extras, because on a Jazzy
machine they come from apt (see package.xml) under other distribution names.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dmp_learning"

EXTRAS = {
    "ros": [
        "ros-jazzy-rclpy[fastrtps]",
        "ros-jazzy-builtin-interfaces",
        "ros-jazzy-std-msgs",
        "ros-jazzy-std-srvs",
        "ros-jazzy-sensor-msgs",
        "ros-jazzy-trajectory-msgs",
    ],
    "robot": ["pin>=3", "example-robot-data", "xacro>=2"],
    "bags": ["rosbags>=0.10", "mcap>=1.1", "mcap-ros2-support>=0.5"],
    "plot": ["matplotlib>=3.6"],
    # pytest-xdist: `make test` runs the tests in parallel (each test has its own DDS domain and ROS_HOME)
    # ruff: the lint test (test/integration/test_lint.py) with the rules of ruff.toml
    "test": ["pytest>=7", "pytest-xdist>=3.2", "hypothesis>=6", "colcon-common-extensions", "ruff>=0.5"],
}
EXTRAS["all"] = sorted({req for name in ("ros", "robot", "bags", "plot") for req in EXTRAS[name]})

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*")),
        (f"share/{PACKAGE}/msg_defs", glob("msg_defs/*.msg")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        # `dmp-learning` on PATH in a colcon install space (ament_python puts console scripts in lib/<package>)
        ("bin", ["scripts/dmp-learning"]),
    ],
    python_requires=">=3.10",
    install_requires=["setuptools", "numpy>=2", "scipy>=1.10", "PyYAML>=6"],
    extras_require=EXTRAS,
    zip_safe=True,
    maintainer="dmp_learning maintainers",
    maintainer_email="dmp-learning@example.com",
    description="DMP learning from demonstration with PI2, exploration strategies and coordination matrices",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dmp-learning = dmp_learning.tools.cli:main",
            "sim = dmp_learning.nodes.sim:main",
            "recorder = dmp_learning.nodes.recorder:main",
            "generator = dmp_learning.nodes.generator:main",
            "learner = dmp_learning.nodes.learner:main",
            "replay = dmp_learning.nodes.replay:main",
            "player = dmp_learning.nodes.player:main",
        ],
    },
)
