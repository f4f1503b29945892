"""config/<node>.yaml lists exactly the parameters of the node's PARAMETERS table, with its defaults, and the
running node declares exactly that table (names, descriptions, read-only flags) and loads the file.

Every module in dmp_learning/nodes/ (but the shared ones: ros2ws.SHARED_MODULES) is a node
and must have a table and a config file.
"""
from pathlib import Path

import pytest

from ros2ws import node_class, node_modules
from samples import config

REPO = Path(__file__).resolve().parents[2]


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
