"""The package's layers: no module imports a higher layer, and no modules import each other in a cycle.

Every ``import`` and ``from ... import`` of every module of ``dmp_learning`` is read with :mod:`ast` (also those
inside functions, which run later but are dependencies all the same), resolved to the module it loads, and
mapped to its layer, lowest first:

1. ``core``: the paper's mathematics (numpy / scipy only)
2. ``robot``: robot models and the simulator (Pinocchio)
3. ``bags``: reading and writing rosbag2 files (rosbags / mcap)
4. ``tasks``: the task interface and the built-in tasks (a task may read its reference from a bag)
5. ``runtime``: a learning run, dispatch, references, safety gate, wire format, checkpoints, summaries
6. ``nodes``: the ROS nodes
7. ``tools``: the command line, plots, analysis, the demo and the benchmarks' code

A module may import its own layer and lower ones, and a private module (``_name.py``, as in ``core/dmp/``) only
from inside its own package.  ``dmp_learning/__init__.py`` is below them all and imports
none of them.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "dmp_learning"
ROOT = Path(__file__).resolve().parents[2] / PACKAGE
LAYERS = ("core", "robot", "bags", "tasks", "runtime", "nodes", "tools")


def modules(root=ROOT, package=PACKAGE):
    """{module name: path} of every module of the package under ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = [package, *path.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_package(name, mods):
    return mods[name].name == "__init__.py"


def _known(name, mods):
    """The module ``name`` loads: itself if it is one of ``mods``, else its longest known prefix."""
    parts = name.split(".")
    while parts and ".".join(parts) not in mods:
        parts.pop()
    return ".".join(parts) if parts else None


def imports(mods, package=PACKAGE):
    """{module: {imported module: first line}} over every import statement, relative ones resolved."""
    graph = {}
    for name, path in mods.items():
        here = name if _is_package(name, mods) else name.rsplit(".", 1)[0]
        edges = {}
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[:len(here.split(".")) - (node.level - 1)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                # `from pkg import mod` loads pkg.mod; `from mod import name` loads mod
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in mods else source for a in node.names]
            for target in targets:
                if target == package or target.startswith(package + "."):
                    known = _known(target, mods)
                    if known is not None and known != name:
                        edges.setdefault(known, node.lineno)
        graph[name] = edges
    return graph


def _defined(tree):
    """Names a module defines at its top level (also inside top-level if / try / with blocks)."""
    names, todo = set(), list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            for target in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, (ast.If, ast.Try, ast.With)):
            todo += node.body + getattr(node, "orelse", []) + getattr(node, "finalbody", []) + \
                [s for h in getattr(node, "handlers", []) for s in h.body]
    return names


def missing(mods, files, package=PACKAGE):
    """``"file:line: ..."`` for every import of a module of the package, or of a name from one, that does not exist.

    Python would find some of them anyway: an editable install of another checkout of the package serves the
    modules this one lacks, so a forgotten old path can pass every other test."""
    defined = {name: _defined(ast.parse(path.read_text(), str(path))) for name, path in mods.items()}
    out, name_of = [], {p: n for n, p in mods.items()}
    for path in files:
        inside = path in name_of                  # relative imports only count inside the package
        if inside:
            name = name_of[path]
            here = name if _is_package(name, mods) else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            wanted = []
            if isinstance(node, ast.Import):
                wanted = [(a.name, None) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level and not inside:
                    continue
                base = here.split(".")[:len(here.split(".")) - (node.level - 1)] if node.level else []
                source = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module or ""
                wanted = [(source, a.name) for a in node.names]
            for module, attr in wanted:
                if not (module == package or module.startswith(package + ".")):
                    continue
                if module not in mods:
                    out.append(f"{path}:{node.lineno}: {module} does not exist")
                elif attr is not None and f"{module}.{attr}" not in mods and attr not in defined[module]:
                    out.append(f"{path}:{node.lineno}: {module} has no {attr}")
    return out


def layer_of(name, package=PACKAGE):
    """Index of the module's layer in :data:`LAYERS` (1-based); 0 for the package itself; None if in none."""
    parts = name.split(".")
    if parts == [package]:
        return 0
    return LAYERS.index(parts[1]) + 1 if len(parts) > 1 and parts[1] in LAYERS else None


def upward(graph, mods):
    """``"a:line -> b"`` for every import of a higher layer (and every module outside the layers)."""
    out = []
    for name, edges in sorted(graph.items()):
        own = layer_of(name)
        if own is None:
            out.append(f"{name} is in no layer: put it in one of {', '.join(LAYERS)}")
            continue
        for target, line in sorted(edges.items()):
            theirs = layer_of(target)
            if theirs is not None and theirs > own:
                out.append(f"{mods[name].relative_to(mods[name].parents[len(name.split('.')) - 1])}:{line}: "
                           f"{name} ({LAYERS[own - 1] if own else 'package'}) imports {target} "
                           f"({LAYERS[theirs - 1]}, a higher layer)")
    return out


def private(graph):
    """``"a:line -> p._m"`` for every import of a private module ``p._m`` from outside its package ``p``: a
    package of private modules (``core/dmp/``) is used through the names its ``__init__`` re-exports."""
    out = []
    for name, edges in sorted(graph.items()):
        for target, line in sorted(edges.items()):
            owner, _, last = target.rpartition(".")
            if last.startswith("_") and not last.startswith("__") and not (name == owner
                                                                           or name.startswith(owner + ".")):
                out.append(f"{name}:{line} -> {target} (private to {owner}: import it from {owner})")
    return out


def cycles(graph):
    """The import cycles: each strongly connected component of more than one module, with its edges."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):                                   # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                members = set(component)
                found.append(sorted(f"{a}:{graph[a][b]} -> {b}" for a in members for b in graph[a] if b in members))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_module_imports_a_higher_layer():
    mods = modules()
    bad = upward(imports(mods), mods)
    assert not bad, "imports of a higher layer (layers, lowest first: " + ", ".join(LAYERS) + "):\n" + "\n".join(bad)


def test_no_import_cycles():
    found = cycles(imports(modules()))
    assert not found, "import cycles:\n" + "\n".join("  " + "; ".join(c) for c in found)


def test_no_module_imports_another_package_s_private_module():
    bad = private(imports(modules()))
    assert not bad, "imports of private modules from outside their package:\n" + "\n".join(bad)


def test_the_private_check_finds_an_import_from_outside_only(tmp_path):
    pkg = tmp_path / PACKAGE
    files = {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/dmp/__init__.py": "from ._dmp import Dmp\n",
        "core/dmp/_dmp.py": "from ._fit import fit\n",
        "core/dmp/_fit.py": "def fit():\n    pass\n",
        "core/use.py": "from .dmp import Dmp\n\n\ndef f():\n    from .dmp._fit import fit\n",
    }
    for rel, text in files.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    assert private(imports(modules(pkg))) == [
        "dmp_learning.core.use:5 -> dmp_learning.core.dmp._fit (private to dmp_learning.core.dmp: import it from "
        "dmp_learning.core.dmp)"]


def test_every_import_of_the_package_exists():
    """In the package, the tests, the benchmarks, the launch files and the examples."""
    top = ROOT.parent
    files = [p for d in (PACKAGE, "test", "benchmarks", "launch", "examples") for p in sorted((top / d).rglob("*.py"))]
    mods = {n: p for n, p in modules().items()}
    bad = missing(mods, files)
    assert not bad, "imports of modules or names that do not exist:\n" + "\n".join(bad)


def test_every_layer_exists_and_the_package_root_imports_nothing():
    mods = modules()
    assert {n.split(".")[1] for n in mods if "." in n} == set(LAYERS)
    assert not imports(mods)[PACKAGE]


def test_the_checks_find_an_upward_import_a_cycle_and_a_module_outside_the_layers(tmp_path):
    """The checks on a small package of the same shape: each planted fault is reported, with its line."""
    pkg = tmp_path / PACKAGE
    files = {
        "__init__.py": "",
        "core/__init__.py": "",
        "core/a.py": "import numpy\n\ndef f():\n    from ..tools import cli      # upward, inside a function\n",
        "core/b.py": "from . import c\n\nx = 1\n",
        "core/c.py": "from .b import x\n",                                      # b <-> c
        "tools/__init__.py": "",
        "tools/cli.py": "from dmp_learning.core.a import f\n",
        "stray.py": "",
    }
    for rel, text in files.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    mods = modules(pkg)
    graph = imports(mods)
    bad = upward(graph, mods)
    assert any("core/a.py:4" in b and "dmp_learning.tools.cli" in b for b in bad), bad
    assert any("dmp_learning.stray is in no layer" in b for b in bad), bad
    assert len(bad) == 2, bad
    (pkg / "tools" / "old.py").write_text("from dmp_learning.analysis import load_run\nfrom ..core.a import g\n")
    assert missing(modules(pkg), sorted(pkg.rglob("*.py"))) == [
        f"{pkg / 'tools' / 'old.py'}:1: dmp_learning.analysis does not exist",
        f"{pkg / 'tools' / 'old.py'}:2: dmp_learning.core.a has no g"]
    assert sorted(cycles(graph)) == [["dmp_learning.core.a:4 -> dmp_learning.tools.cli",      # the upward one
                                      "dmp_learning.tools.cli:1 -> dmp_learning.core.a"],
                                     ["dmp_learning.core.b:1 -> dmp_learning.core.c",
                                      "dmp_learning.core.c:1 -> dmp_learning.core.b"]]
