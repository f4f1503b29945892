"""What tests of both tiers build: a probe node class, a WAM model, renamed robot descriptions, the config
files, example-robot-data paths; the package's command line run as a user runs it, and the CSV it writes."""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.robot.model import EXAMPLE_ROBOT_DATA, _example_robot_data_dir, load_robot

REPO = Path(__file__).resolve().parents[2]
CLI = str(Path(sys.executable).parent / "dmp-learning")
WAM = [f"wam_j{i}" for i in range(1, 8)]


def three_joint_dmp(cut=0):
    """The unit tests' small model: a minimum-jerk move of 3 joints (a, b, c) with a bump, 1 s on 101 samples,
    8 kernels per joint; ``cut`` drops that many samples at the start (a demonstration starting late)."""
    t = np.linspace(0, 1.0, 101)
    y, _, _ = minimum_jerk(np.zeros(3), np.array([0.6, -0.4, 0.2]), t)
    y = y + 0.05 * np.sin(np.pi * t)[:, None] ** 2 * np.array([1.0, -1.0, 0.5])
    return Dmp.fit(t[cut:] - t[cut], y[cut:], n_basis=8, joint_names=["a", "b", "c"])


class ViaCosts:
    """A costs-only task of :func:`three_joint_dmp`: a small acceleration penalty plus a via point halfway, off
    the demonstration in every joint."""

    def __init__(self, dmp):
        self.via = dmp.rollout()[0][50] + np.array([0.1, -0.1, 0.05])

    def costs(self, y, yd, ydd):
        c = 1e-6 * np.sum(ydd**2, axis=-1)
        c[..., 50] += 10 * np.sum((y[..., 50, :] - self.via) ** 2, axis=-1)
        return c


def probe_node_class():
    """A node class with one parameter of each kind the nodes' tables use (nodes/common.py)."""
    from rclpy.node import Node

    from dmp_learning.nodes import common
    from dmp_learning.nodes.common import Param, declare_all, one_of, positive

    class Probe(Node):
        NODE_NAME = "probe"
        INTERFACES = ("joint_states (subscribed, sensor_msgs/JointState)",)
        PARAMETERS = (
            Param("kp", 900.0, "proportional gain (1/s^2)", check=positive, apply="set_kp"),
            Param("mode", "batch", "batch | realtime", check=one_of("batch", "realtime")),
            Param("joints", [""], "joints of interest"),
            Param("depth", 10, "queue depth", check=common.positive_int),
        )

        def __init__(self, context):
            super().__init__("probe", context=context)
            self.applied = []
            self.values = declare_all(self)
            self.kp = self.values.kp

        def set_kp(self, value):
            if value > 5000:
                raise ValueError("a gain above 5000 would make the controller unstable")
            self.applied.append(value)
            self.kp = value

    return Probe


def wam_model():
    """A 7-joint movement of the WAM about its working pose, slow enough for every limit."""
    t = np.linspace(0.0, 3.0, 301)
    q0 = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])
    q, _, _ = minimum_jerk(q0, q0 + np.array([0.2, -0.1, 0.15, 0.2, -0.3, 0.1, 0.25]), t)
    q = q + 0.05 * np.sin(2 * np.pi * t / 3.0)[:, None] * np.arange(1, 8) / 7
    dmp = Dmp.fit(t, q, n_basis=15, joint_names=WAM)
    dmp.metadata["k_co"] = np.linalg.qr(np.random.default_rng(1).normal(size=(7, 3)))[0].tolist()
    return dmp


def renamed_wam_text(prefix="arm_"):
    """The bundled WAM's URDF with its joints named <prefix>j1..j7 and the robot named my_arm."""
    text = load_robot("wam7").urdf_text.replace("wam_j", f"{prefix}j").replace('<robot name="wam7">',
                                                                              '<robot name="my_arm">')
    assert text.count(f'"{prefix}j1"') == 1
    return text


def config(module):
    """``(path, parameters)`` of config/<module>.yaml."""
    path = REPO / "config" / f"{module}.yaml"
    assert path.is_file(), f"{module}: no config/{module}.yaml"
    return path, yaml.safe_load(path.read_text())["/**"]["ros__parameters"]


def panda_urdf():
    """The URDF file of example-robot-data's panda."""
    return _example_robot_data_dir() / EXAMPLE_ROBOT_DATA["panda"][0]


#: A lock a test holds in a thread of its own while a pool's worker needs it (see held_lock_value).
HELD = __import__("threading").Lock()


def held_lock_value():
    """1, once :data:`HELD` can be taken: at once in a fresh process; never in a fork of a process where
    another thread holds it."""
    with HELD:
        return 1


def run_cli(*args, timeout=600):
    """``dmp-learning ARGS`` as its own process: the CompletedProcess, with text output."""
    return subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def read_csv(path):
    """``(header, rows)`` of a CSV file."""
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]
