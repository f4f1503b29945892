"""The soak benchmark's short run in CI: a recorder next to a learning job loses nothing.

The suite must pass while other processes keep both cores busy, and a recorder starved of CPU for seconds
overruns a publisher's history of 1 s (3,120 of 8,000 lost at 1 kHz in one such run): that is a limit of
the publisher, and what the recorder sustains with a driver's history is the benchmark's to measure.  Here
the publisher keeps the whole run (``--history 0``) and the benchmark waits for the recorder to handle its
end marker, so a message can only go missing in the recorder itself (its subscription queue holds 10,000, five
times this run's 2,000), at any load.  It records at 250 Hz, not 1 kHz, to keep the run short."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_short_soak_with_learner_loses_nothing(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_soak.py"), "--duration", "8",
                           "--rate", "250", "--history", "0", "--learner", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=240)
    report = (tmp_path / "soak_learner.md").read_text() if (tmp_path / "soak_learner.md").exists() else proc.stdout
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = dict(line.strip("|").split("|")[:2] for line in report.splitlines() if line.startswith("| ") and
                "---" not in line)
    rows = {k.strip(): v.strip() for k, v in rows.items()}
    assert rows["lost"] == "0" and rows["duplicates"] == "0"
    assert int(rows["joint states published"]) > 0
    assert int(rows["recorded"]) == int(rows["joint states published"])
