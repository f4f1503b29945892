"""config/*.yaml name exactly the parameters each node declares, with the same defaults, and load in the node."""
import ast
import re
from pathlib import Path

import pytest
import yaml

from rosproc import Proc, pick_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]
NODES = {"sim": "sim", "recorder": "recorder", "generator": "generator", "learner": "learner"}


def declared(node):
    """(name, default literal) of every parameter declared in the node's source."""
    src = (REPO / "dmp_learning" / "nodes" / f"{node}.py").read_text()
    return dict(re.findall(r'(?:declare\(self, |\bp\()"(\w+)", ([^,]+(?:\[[^\]]*\])?)', src))


@pytest.mark.parametrize("node", sorted(NODES))
def test_config_matches_declared_parameters(node):
    params = yaml.safe_load((REPO / "config" / f"{node}.yaml").read_text())["/**"]["ros__parameters"]
    decl = declared(node)
    assert set(params) == set(decl), (set(params) ^ set(decl))
    checked = 0
    for name, literal in decl.items():
        try:
            default = ast.literal_eval(literal.strip())
        except ValueError:
            continue                                   # a module constant such as safety.MARGIN
        assert params[name] == default, (node, name, params[name], default)
        checked += 1
    assert checked >= len(decl) - 2


def test_learner_starts_from_its_params_file(tmp_path):
    env = ros_env(tmp_path, pick_domain_id())
    from dmp_learning.dmp import Dmp, minimum_jerk
    import numpy as np
    t = np.linspace(0, 2, 101)
    q0 = np.array([0, 0.6, 0, 1.8, 0, 0, 0.0])
    Dmp.fit(t, minimum_jerk(q0, q0 + 0.1, t)[0], n_basis=10,
            joint_names=[f"wam_j{i}" for i in range(1, 8)]).save(tmp_path / "m.yaml")
    proc = Proc("learner", ["learner", "--ros-args", "--params-file", str(REPO / "config" / "learner.yaml"),
                            "-p", f"model:={tmp_path / 'm.yaml'}", "-p", f"output:={tmp_path / 'out'}",
                            "-p", "no_worker_timeout:=1.0"], env, tmp_path)
    code = proc.wait(timeout=30)
    proc.stop()
    log = proc.log()
    assert code == 1 and "invalid parameter" not in log, log      # 1: it started, then found no worker
    assert "200 updates x 10 rollouts" in log and "coordination cmu" in log
