"""The soak benchmark's short run in CI: recorder at 1 kHz next to a learning job, nothing lost."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_short_soak_with_learner_loses_nothing(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_soak.py"), "--duration", "8",
                           "--learner", "--out", str(tmp_path)], capture_output=True, text=True, timeout=240)
    report = (tmp_path / "soak_learner.md").read_text() if (tmp_path / "soak_learner.md").exists() else proc.stdout
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = dict(line.strip("|").split("|")[:2] for line in report.splitlines() if line.startswith("| ") and
                "---" not in line)
    rows = {k.strip(): v.strip() for k, v in rows.items()}
    assert rows["lost"] == "0" and rows["duplicates"] == "0"
    assert int(rows["joint states published"]) > 7000
    assert int(rows["recorded"]) == int(rows["joint states published"])
