"""The optimiser comparison run as commands (smoke runs of the via-point and circle benchmarks, bad arguments)
and in one or two processes (the statistics on hand-made curves: unit/test_bench_optimizers.py)."""
import math

import numpy as np

from dmp_learning.tools.experiments import optimizers as opt
from samples import read_csv, run_cli



def settings(**kw):
    base = dict(optimizers=("pi2", "pibb", "cmaes"), strategies=("standard",), reps=5, updates=3, sweep=False)
    base.update(kw)
    return opt.OptimizerSettings(**base)


def test_groups_give_the_same_curves_on_one_or_two_processes():
    s = settings(reps=2, updates=3)
    groups = [("pibb", "standard", 100.0, "sweep"), ("cmaes", "relevant", 1000.0, "compare")]
    one, cpu = opt.run_groups(groups, s, jobs=1)
    two, _ = opt.run_groups(groups, s, jobs=2)
    assert set(one) == set(two) == set(groups) and set(cpu) == {"pibb", "cmaes"}
    for key in groups:
        assert one[key].shape == (2, 4) and np.array_equal(one[key], two[key])


def test_bench_viapoint_optimizers_smoke(tmp_path):
    proc = run_cli("bench", "viapoint", "--optimizers", "pi2,cmaes", "--strategies", "standard,dual", "--reps", "2",
                   "--updates", "2", "--rollouts", "4", "--sweep", "--jobs", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    header, rows = read_csv(tmp_path / "viapoint_optimisers.csv")
    assert header == ["optimizer", "strategy", "rep", "update", "cost"]
    assert len(rows) == 2 * 2 * 2 * 3
    assert {(r[0], r[1]) for r in rows} == {(o, s) for o in ("pi2", "cmaes") for s in ("standard", "dual")}
    header, rows = read_csv(tmp_path / "viapoint_optimisers_sweep.csv")
    assert header == ["optimizer", "strategy", "exploration", "rep", "update", "cost"]
    assert len(rows) >= 2 * 2 * len(opt.GRID) * 2 * 3 and len(rows) % (2 * 3) == 0    # more if the grid was extended
    md = (tmp_path / "viapoint_optimisers.md").read_text()
    for section in ("## Sweep", "## Comparison on fresh seeds", "## Tests between optimisers: final cost",
                    "## Tests between optimisers: updates to level"):
        assert section in md
    comparison = md.split("## Comparison")[1].split("\n## ")[0]
    assert sum(ln.startswith(("| pi2 | ", "| cmaes | ")) for ln in comparison.splitlines()) == 4
    # the comparison ran each pair at the variance its sweep found best (the sweep table's last column)
    sweep_rows = [ln for ln in md.split("## Sweep")[1].split("\n## ")[0].splitlines() if ln.startswith("| pi2 | dual")]
    cells = [c.strip() for c in sweep_rows[0].strip("|").split("|")]
    best, finals = cells[-1], [float(c) for c in cells[2:-1]]
    assert finals[[f"{v:.3g}" for v in opt.GRID].index(best)] == min(finals)     # the lowest median final
    assert any(ln.startswith(f"| pi2 | dual | {best} |") for ln in comparison.splitlines())
    assert (tmp_path / "viapoint_optimisers.png").stat().st_size > 5000
    assert "runs in" in md.splitlines()[2] and "s CPU" in md.splitlines()[2]


def test_bad_optimizer_arguments_exit_2_with_one_line(tmp_path):
    for args in (("viapoint", "--optimizers", "pi2,adam"), ("viapoint", "--optimizers", "pi2,pi2"),
                 ("circle", "--optimizer", "pi2,cmaes"), ("circle", "--optimizer", "bfgs")):
        proc = run_cli("bench", *args, "--out", str(tmp_path))
        assert proc.returncode == 2, (args, proc.stderr)
        assert "optimizer" in proc.stderr.strip().splitlines()[-1]


def test_bench_circle_with_cmaes_smoke(tmp_path):
    proc = run_cli("bench", "circle", "--optimizer", "cmaes", "--variants", "cmu", "--reps", "1", "--updates", "2",
                   "--rollouts", "3", "--variance", "0.5", "--jobs", "1", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    _, rows = read_csv(tmp_path / "circle.csv")
    assert len(rows) == 3 and all(math.isfinite(float(r[5])) for r in rows)
    md = (tmp_path / "circle.md").read_text()
    assert "cmaes" in md.splitlines()[0]


def test_the_benchmarks_pool_is_safe_from_a_caller_with_threads():
    """A thread of the caller holds a lock when the pool starts its worker (as rclpy's or DDS's threads may): a
    forked worker would inherit the lock held and wait forever; the benchmarks' workers start clean."""
    import multiprocessing
    import threading
    from concurrent.futures import TimeoutError as Timeout

    from samples import HELD, held_lock_value

    from dmp_learning.tools.experiments.pool import process_pool

    taken, release = threading.Event(), threading.Event()
    holder = threading.Thread(target=lambda: (HELD.acquire(), taken.set(), release.wait(), HELD.release()))
    holder.start()
    pool = process_pool(1)
    try:
        assert taken.wait(10)
        try:
            value = pool.submit(held_lock_value).result(timeout=60)
        except Timeout:
            value = "the worker waited for a lock its caller's thread held"
        assert value == 1
    finally:
        release.set()
        holder.join()
        for child in multiprocessing.active_children():        # a worker stuck on the lock never ends itself
            child.kill()
        pool.shutdown(wait=True, cancel_futures=True)
