"""Topic names and QoS profiles live in one module (nodes/topics.py): no other node module spells a topic name
the module defines or builds a QoS profile of its own, so a publisher and its subscribers cannot drift apart."""
import ast
from pathlib import Path

import pytest

topics = pytest.importorskip("dmp_learning.nodes.topics")

NODES = Path(__file__).resolve().parents[2] / "dmp_learning" / "nodes"
NAMES = {value for key, value in vars(topics).items() if key.isupper() and isinstance(value, str)}


def offences(path):
    """``(line, what)`` of every topic-name literal and every QoS profile built in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    docstrings = {id(n.body[0].value) for n in ast.walk(tree) if isinstance(n, (ast.Module, ast.ClassDef,
                  ast.FunctionDef)) and n.body and isinstance(n.body[0], ast.Expr)}
    skip = set(docstrings)
    for n in ast.walk(tree):
        if isinstance(n, ast.JoinedStr):                     # fragments of messages and f-string names
            skip |= {id(v) for v in n.values}
        if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "Param" and n.args:
            skip.add(id(n.args[0]))                          # a parameter's own name
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            if node.value in NAMES or node.value.lstrip("/") in NAMES - {""}:
                found.append((node.lineno, f"topic name {node.value!r}"))
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "QoSProfile":
            found.append((node.lineno, "QoSProfile(...)"))
    return found


def test_no_node_spells_a_topic_name_or_builds_a_qos_profile_of_its_own():
    bad = [f"{p.name}:{line}: {what}" for p in sorted(NODES.rglob("*.py")) if p.name != "topics.py"
           for line, what in offences(p)]
    assert not bad, "use dmp_learning.nodes.topics:\n" + "\n".join(bad)


def test_names_under_a_namespace():
    assert topics.under("/w/", topics.BATCH_REQUEST) == "/w/batch/request"
    assert topics.under("", topics.BATCH_REQUEST) == "batch/request"
