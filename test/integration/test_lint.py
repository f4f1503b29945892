"""Every Python source of the repository passes ruff with the repository's ``ruff.toml`` (line length, rule set
and the reasons for what it leaves out), as ament_python packages run flake8 from their tests."""
import importlib.util
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_every_source_passes_the_linter():
    if importlib.util.find_spec("ruff") is None:
        import pytest
        pytest.skip("ruff is not installed (it comes with the package's test extra: pip install -e '.[test]')")
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--config", str(REPO / "ruff.toml"),
                           str(REPO)], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
