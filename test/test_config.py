"""config/<node>.yaml lists exactly the parameters of the node's PARAMETERS table, with its defaults, and the
running node declares exactly that table (names, descriptions, read-only flags) and loads the file.

Every module in dmp_learning/nodes/ (but common.py) is a node and must have a table and a config file.
"""
from pathlib import Path

import pytest
import yaml

from ros2ws import node_class, node_modules
from rosproc import Proc, pick_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]


def config(module):
    path = REPO / "config" / f"{module}.yaml"
    assert path.is_file(), f"{module}: no config/{module}.yaml"
    return path, yaml.safe_load(path.read_text())["/**"]["ros__parameters"]


@pytest.mark.parametrize("module", node_modules())
def test_config_file_matches_the_parameters_table(module):
    table = {p.name: p for p in node_class(module).PARAMETERS}
    _, params = config(module)
    assert set(params) == set(table), f"only in the file: {set(params) - set(table)}, " \
                                      f"only in the node: {set(table) - set(params)}"
    for name, value in params.items():
        default = table[name].default
        # a ROS params file types the value as written: 900 for a double parameter is refused at start
        assert type(value) is type(default) and value == default, (module, name, value, default)
        table[name].validate(value)


@pytest.mark.parametrize("module", node_modules())
def test_running_node_declares_its_table_and_loads_the_file(module, tmp_path):
    """The node built in-process from its config file: declared parameters are exactly the table (plus those
    rclpy declares on every node), with the table's descriptions and read-only flags and the file's values."""
    import rclpy
    from rclpy.node import Node

    from dmp_learning.nodes.common import ParameterError

    cls = node_class(module)
    path, params = config(module)
    names = {p.name for p in cls.PARAMETERS}
    overrides = ["-p", f"output:={tmp_path / 'out'}"] if "output" in names else []   # no files in the repo
    # the node classes take the default context: this test owns it for its duration
    rclpy.init(args=["probe", "--ros-args", "--params-file", str(path), *overrides], domain_id=pick_domain_id())

    class Probe(cls):
        def __init__(self):
            try:
                super().__init__()
            except ParameterError as exc:       # e.g. a required model or bag that the file leaves empty
                self.error = exc
            else:
                self.error = None

    try:
        node = Probe()
        plain = Node("plain_probe")
        try:
            own = set(plain.list_parameters([], 0).names)            # use_sim_time & co: rclpy's, not ours
            declared = set(node.list_parameters([], 0).names) - own
            assert declared == names, f"declared but not in the table: {declared - names}, " \
                                      f"in the table but not declared: {names - declared}"
            for p, d in zip(cls.PARAMETERS, node.describe_parameters([p.name for p in cls.PARAMETERS])):
                assert d.description == p.description and d.read_only == (p.apply is None), (module, p.name, d)
            loaded = {p.name: node.get_parameter(p.name).value for p in cls.PARAMETERS}
            for name, value in params.items():
                if name != "output":
                    assert loaded[name] == value, (module, name, loaded[name], value)
            if node.error is None and hasattr(node, "close"):
                node.close()
        finally:
            node.destroy_node()
            plain.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_learner_starts_from_its_params_file(tmp_path):
    env = ros_env(tmp_path, pick_domain_id())
    from rosproc import taught_model
    taught_model(tmp_path / "m.yaml")                 # a circle: the parameter file's task
    proc = Proc("learner", ["learner", "--ros-args", "--params-file", str(REPO / "config" / "learner.yaml"),
                            "-p", f"model:={tmp_path / 'm.yaml'}", "-p", f"output:={tmp_path / 'out'}",
                            "-p", "no_worker_timeout:=1.0", "-p", "robot:=wam7"], env, tmp_path)
    code = proc.wait(timeout=30)
    proc.stop()
    log = proc.log()
    assert code == 1 and "invalid parameter" not in log, log      # 1: it started, then found no worker
    assert "200 updates x 10 rollouts" in log and "coordination cmu" in log
