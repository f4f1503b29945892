"""Every Python source of the repository compiles with warnings as errors (the linter: integration/test_lint.py).

An invalid escape sequence in a string or docstring (``"\\ "``) is a DeprecationWarning in Python 3.11 and a
SyntaxWarning from 3.12, printed at every import that compiles the file; with warnings as errors, compiling
raises a SyntaxError naming the file and line.  The sources are compiled from their text, so no cached bytecode
hides a warning.
"""
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FOLDERS = ("dmp_learning", "launch", "benchmarks", "test", "examples")


def sources():
    files = [REPO / "setup.py"]
    for folder in FOLDERS:
        files += sorted((REPO / folder).rglob("*.py"))
    return files


def test_the_sources_are_found():
    names = {str(p.relative_to(REPO)) for p in sources()}
    assert {"setup.py", "dmp_learning/runtime/run.py", "dmp_learning/nodes/learner.py",
            "test/unit/test_sources.py", "test/support/rosproc.py"} <= names
    assert sum(n.startswith("dmp_learning/") for n in names) >= 60


def test_every_source_compiles_without_warnings():
    errors = []
    for path in sources():
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                compile(path.read_text(encoding="utf-8"), str(path), "exec", dont_inherit=True)
            except SyntaxError as exc:
                errors.append(f"{path.relative_to(REPO)}:{exc.lineno}: {exc.msg}")
    assert not errors, "\n".join(errors)
