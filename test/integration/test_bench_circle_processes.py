"""The benchmarks' command lines as a user runs them: a smoke run writes its tables with mm, the kernel list of
the via-point bench, bad arguments exit 2 in one line (the statistics: unit/test_bench_circle.py)."""

import numpy as np

from dmp_learning.tools.experiments import circle_bench as circle
from samples import read_csv, run_cli



# ---------------------------------------------------------------------------------------- Mann-Whitney U test
# ------------------------------------------------------------------------------- CMU's discontinuities, claims
# ------------------------------------------------------------------------------------------ null simulations
# ------------------------------------------------------------------------------------------------- progress
# ------------------------------------------------------------------------------------------ settings, variants
def test_bad_circle_arguments_exit_2_with_one_line(tmp_path):
    for args in (["--variants", "r=4,foo"], ["--variants", "r=9"], ["--eta-sweep", "5,-1"], ["--payload", "-1"]):
        proc = run_cli("bench", "circle", *args, "--out", str(tmp_path))
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()[-1]) > 0
        assert not (tmp_path / "circle.csv").exists()


# ------------------------------------------------------------------------------------------------ smoke runs
def test_bench_circle_smoke_writes_tables_with_mm(tmp_path):
    """1 rep x 2 updates x 3 rollouts of r=7 and cmu+dual, with the mismatched plant (r=7 and the best, i.e.
    cmu+dual) and a one-value eta sweep: 5 runs."""
    proc = run_cli("bench", "circle", "--reps", "1", "--updates", "2", "--rollouts", "3", "--variants", "r=7,cmu+dual",
                   "--mismatch", "--eta-sweep", "40", "--jobs", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    # one progress line per run with an ETA, although stderr is a pipe
    progress = [ln for ln in proc.stderr.splitlines() if ln.startswith("circle ") and "ETA" in ln]
    assert len(progress) == 5 and progress[-1].startswith("circle 5/5 runs")

    header, rows = read_csv(tmp_path / "circle.csv")
    assert header == ["variant", "eta", "plant", "rep", "update", "cost", "r", "rms_mm"]
    assert len(rows) == 5 * 3
    runs = {(r[0], r[1], r[2]) for r in rows}
    assert runs == {("r=7", "", "nominal"), ("cmu+dual", "20", "nominal"), ("cmu", "40", "nominal"),
                    ("r=7", "", "mismatch"), ("cmu+dual", "20", "mismatch")}
    mm = np.array([float(r[7]) for r in rows])
    assert np.all(np.isfinite(mm)) and np.all(mm > 0) and np.all(mm < 50)
    assert all(np.isfinite(float(r[5])) for r in rows)
    # the unmodelled payload and friction move the wrist further from the circle than the nominal plant
    mm_of = {(r[0], r[2], r[4]): float(r[7]) for r in rows}
    assert mm_of["r=7", "mismatch", "0"] > mm_of["r=7", "nominal", "0"]

    header, stats = read_csv(tmp_path / "circle_stats.csv")
    assert header == circle.STATS_COLUMNS
    assert len(stats) == 5 * 3
    assert all(np.isfinite(float(r[header.index("rms_mm_median")])) for r in stats)
    # median of one rep = its value
    row = next(r for r in stats if r[0] == "r=7" and r[2] == "nominal" and r[3] == "2")
    assert float(row[5]) == float(next(r for r in rows if r[:3] == ["r=7", "", "nominal"] and r[4] == "2")[5])

    md = (tmp_path / "circle.md").read_text()
    for section in ("## All runs", "## The paper's claims", "## CMU's discontinuities", "## Mismatched plant",
                    "## CMU threshold eta"):
        assert section in md
    summary = md.split("## All runs")[1].split("\n## ")[0]
    table = [ln for ln in summary.splitlines() if ln.startswith(("| r=7 | nominal |", "| cmu+dual | nominal |"))]
    assert len(table) == 2
    for line in table:
        cells = [c.strip() for c in line.strip("|").split("|")]
        for cell in (cells[4], cells[7]):                    # initial and final mm: "median [q1, q3]"
            assert np.isfinite(float(cell.split()[0]))
    assert "| r=7 | mismatch |" in md and "| cmu+dual | mismatch |" in md
    for picture in ("circle.png", "circle_mm.png", "circle_mismatch.png", "circle_eta.png", "circle_eta_r.png"):
        assert (tmp_path / picture).stat().st_size > 1000
        assert f"({picture})" in md
    # the paper's runs (here r=7 alone) were also written on their own as soon as they were in, with their time
    assert "the paper's protocol (1 runs) took" in proc.stdout and "the paper's protocol (1 runs) was done" in md
    fig5 = (tmp_path / "fig5" / "circle.md").read_text()
    assert "| r=7 | nominal |" in fig5 and not any(ln.startswith("| cmu") for ln in fig5.splitlines())
    _, fig5_rows = read_csv(tmp_path / "fig5" / "circle.csv")
    assert fig5_rows == [r for r in rows if r[:3] == ["r=7", "", "nominal"]]

    # the report rebuilt from circle.csv alone: the same tables (only the head's run times are not in the file)
    again = run_cli("bench", "circle", "--report-from", str(tmp_path / "circle.csv"), "--out", str(tmp_path / "re"))
    assert again.returncode == 0, again.stderr
    assert read_csv(tmp_path / "re" / "circle.csv") == read_csv(tmp_path / "circle.csv")
    assert read_csv(tmp_path / "re" / "circle_stats.csv") == read_csv(tmp_path / "circle_stats.csv")
    rebuilt = (tmp_path / "re" / "circle.md").read_text()
    assert "report rebuilt from" in rebuilt.splitlines()[0]
    assert rebuilt.split("\n", 1)[1] == md.split("\n", 1)[1]
    bad = run_cli("bench", "circle", "--report-from", str(tmp_path / "circle.md"), "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "not a circle.csv" in bad.stderr.strip().splitlines()[-1]


def test_bench_viapoint_kernel_list(tmp_path):
    proc = run_cli("bench", "viapoint", "--reps", "1", "--updates", "2", "--rollouts", "4", "--n-basis", "10,30",
                   "--strategies", "standard,relevant", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    header, rows = read_csv(tmp_path / "viapoint.csv")
    assert header == ["kernels", "strategy", "rep", "update", "cost"]
    assert len(rows) == 2 * 2 * 3
    assert {(r[0], r[1]) for r in rows} == {(k, s) for k in ("10", "30") for s in ("standard", "relevant")}
    md = (tmp_path / "viapoint.md").read_text()
    assert "| kernels | strategy |" in md
    assert sum(ln.startswith("| 30 | ") for ln in md.splitlines()) == 2
    for k in (10, 30):
        assert (tmp_path / f"viapoint_k{k}.png").stat().st_size > 1000
    assert not (tmp_path / "viapoint.png").exists()
