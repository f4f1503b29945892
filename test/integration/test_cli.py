import csv
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np

CLI = str(Path(sys.executable).parent / "dmp-learning")


def run(*args, cwd=None):
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def png_size(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def test_bench_viapoint_writes_csv_plot_and_table(tmp_path):
    proc = run("bench", "viapoint", "--reps", "2", "--updates", "5", "--rollouts", "6",
               "--exploration", "standard=10,relevant=100,dual=100,coordinated=100", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    with open(tmp_path / "viapoint.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["strategy", "rep", "update", "cost"]
    body = rows[1:]
    assert len(body) == 4 * 2 * 6
    assert {r[0] for r in body} == {"standard", "relevant", "dual", "coordinated"}
    # the printed table's final medians are those of the CSV
    for strategy in ("standard", "dual"):
        finals = [float(r[3]) for r in body if r[0] == strategy and r[2] == "5"]
        line = next(ln for ln in proc.stdout.splitlines() if ln.startswith(f"| {strategy} |"))
        assert float(line.split("|")[3]) == float(f"{np.median(finals):.4g}")
    assert png_size(tmp_path / "viapoint.png") == (700, 450)
    assert (tmp_path / "viapoint.md").read_text().count("| coordinated |") == 1


def test_bench_viapoint_sweep_reports_best(tmp_path):
    proc = run("bench", "viapoint", "--reps", "1", "--updates", "3", "--strategies", "dual", "--sweep",
               "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "best" in proc.stdout
    with open(tmp_path / "sweep.csv") as fh:
        header = next(csv.reader(fh))
    assert header == ["strategy", "exploration", "rep", "update", "cost"]


def test_bad_arguments_exit_2_with_one_line_error(tmp_path):
    for args in (["--strategies", "standard,greedy"], ["--exploration", "standard=-1"], ["--reps", "0"]):
        proc = run("bench", "viapoint", *args, "--out", str(tmp_path))
        assert proc.returncode == 2
        assert "expected" in proc.stderr
        assert not (tmp_path / "viapoint.csv").exists()
