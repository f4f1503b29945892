"""Each running node declares exactly its PARAMETERS table and loads its config/<node>.yaml; the learner starts
from its parameter file (the files against the tables without ROS: unit/test_config.py)."""
from pathlib import Path

import pytest

from ros2ws import node_class, node_modules
from rosproc import Proc, pick_domain_id, ros_env
from samples import config

REPO = Path(__file__).resolve().parents[2]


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
