"""Reproduction of the seed's Fig. 4: PI2 with four exploration strategies on the 10-DoF via-point task.

Settings follow Sec. IV-A: eliteness h = 10, 100 updates of 10 rollouts, exploration decay 0.995, 5
exploration parameters per DoF for ``relevant`` and ``dual``, 10 repetitions, and ``coordinated`` = the
standard strategy on a PCA coordination matrix of r = 5.  The seed does not give the main DMP's number of
kernels for this task; we use ``N_BASIS = 10`` per DoF (0.5 s at 50 Hz has 26 samples, so 10 kernels still
leave the fit over-determined and follow the minimum-jerk start to about 3e-4 rad).  Covariance adaptation
is off, as the seed uses it only for the circle task; :func:`config_for` passes these settings explicitly (the
:class:`LearnConfig` defaults are the learner node's, for the circle task).
"""
from __future__ import annotations

import csv
import itertools
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..dmp import Dmp
from ..learning import LearnConfig, Learner, learn
from ..tasks.viapoint import ViaPointTask
from .report import Progress, first_reaching, markdown_table, plot_curves, quartiles

N_BASIS = 10
STRATEGIES = ("standard", "relevant", "dual", "coordinated")
SEED_EXPLORATION = {"standard": 1e4, "dual": 1e5, "relevant": 1e4, "coordinated": 1e4}
SWEEP_GRID = (1e0, 1e1, 1e2, 1e3, 1e4, 1e5)


@dataclass
class ViaPointSettings:
    strategies: tuple = STRATEGIES
    reps: int = 10
    updates: int = 100
    rollouts: int = 10
    seed: int = 0
    exploration: dict = None      # strategy -> initial variance; missing entries take the seed's values
    n_basis: int = N_BASIS

    def variance(self, strategy):
        return (self.exploration or {}).get(strategy, SEED_EXPLORATION[strategy])


def config_for(strategy, variance, updates, rollouts, seed):
    """The :class:`LearnConfig` of one named strategy of the comparison."""
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}; got {strategy!r}")
    base = "standard" if strategy == "coordinated" else strategy
    return LearnConfig(strategy=base, n_explore=5, coordination=5 if strategy == "coordinated" else "none",
                       variance=variance, cma=False, n_updates=updates, n_rollouts=rollouts, seed=seed)


def run_seed(base_seed, strategy, rep, stream="compare"):
    """A seed per (strategy, repetition, stream), independent across all three, reproducible from ``base_seed``.

    The sweep draws from its own stream, so the comparison that follows it is measured on fresh noise rather
    than on the runs that chose the exploration values.
    """
    return [int(base_seed), int(rep), zlib.crc32(strategy.encode()), zlib.crc32(stream.encode())]


def demonstration_dmp(task, n_basis=N_BASIS):
    t, y, yd, ydd = task.demonstration()
    return Dmp.fit(t, y, n_basis=n_basis, yd=yd, ydd=ydd)


def run_curves(settings, progress=None, variances=None, stream="compare"):
    """Learning curves {strategy: array (reps, updates + 1)} for the given (or the settings') variances."""
    task = ViaPointTask()
    dmp = demonstration_dmp(task, settings.n_basis)
    curves = {}
    for strategy in settings.strategies:
        var = settings.variance(strategy) if variances is None else variances[strategy]
        runs = []
        for rep in range(settings.reps):
            cfg = config_for(strategy, var, settings.updates, settings.rollouts,
                             run_seed(settings.seed, strategy, rep, stream))
            runs.append(learn(Learner(dmp, cfg), task).cost)
            if progress:
                progress.step(note=strategy)
        curves[strategy] = np.array(runs)
    return curves


def summary_rows(curves):
    """Rows of the printed table: initial, final median and IQR, first update reaching 1.1 x standard."""
    ref = curves.get("standard")
    level = 1.1 * np.median(ref[:, -1]) if ref is not None else None
    rows = []
    for strategy, c in curves.items():
        med, iqr = quartiles(c)
        reach = first_reaching(med, level) if level is not None else None
        rows.append((strategy, f"{np.median(c[:, 0]):.4g}", f"{med[-1]:.4g}", f"{iqr[-1]:.3g}",
                     "-" if reach is None else str(reach)))
    return rows


TABLE_HEADER = ("strategy", "initial cost", "final median", "final IQR", "first update <= 1.1 x standard final")


def write_curves(path, key_columns, curves):
    """CSV of learning curves: the ``key_columns`` of each curve's key, then ``rep, update, cost`` per sample.

    ``curves`` maps a key (a value, or a tuple matching ``key_columns``) to an array (reps, updates + 1).
    """
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(key_columns) + ["rep", "update", "cost"])
        for key, c in curves.items():
            key = list(key) if isinstance(key, tuple) else [key]
            for rep, upd in itertools.product(range(c.shape[0]), range(c.shape[1])):
                w.writerow(key + [rep, upd, repr(float(c[rep, upd]))])
    return path


def write_csv(curves, path):
    """``viapoint.csv``: columns exactly ``strategy,rep,update,cost``."""
    return write_curves(path, ["strategy"], curves)


def sweep(settings, grid=SWEEP_GRID, progress=None):
    """Final median cost per (strategy, initial variance); returns ({strategy: best}, rows, all curves)."""
    finals, best, all_curves = {}, {}, {}
    for var in grid:
        curves = run_curves(settings, progress, variances={s: var for s in settings.strategies}, stream="sweep")
        for strategy, c in curves.items():
            finals[strategy, var] = float(np.median(c[:, -1]))
            all_curves[strategy, var] = c
    for strategy in settings.strategies:
        best[strategy] = min(grid, key=lambda v: finals[strategy, v])
    rows = [(s,) + tuple(f"{finals[s, v]:.3g}" for v in grid) + (f"{best[s]:g}",) for s in settings.strategies]
    return best, rows, all_curves


def write_sweep_csv(all_curves, path):
    """``sweep.csv``: ``strategy,exploration,rep,update,cost``."""
    return write_curves(path, ["strategy", "exploration"], all_curves)


def main(settings, out, do_sweep=False, echo=print):
    """Run the comparison (after a sweep if asked), write CSV, PNG and table into ``out``; return the table."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    variances = {s: settings.variance(s) for s in settings.strategies}
    if do_sweep:
        prog = Progress(len(SWEEP_GRID) * len(settings.strategies) * settings.reps, "sweep")
        best, rows, all_curves = sweep(settings, progress=prog)
        prog.close()
        write_sweep_csv(all_curves, out / "sweep.csv")
        sweep_table = markdown_table(("strategy",) + tuple(f"{v:g}" for v in SWEEP_GRID) + ("best",), rows)
        sections.append("Final median cost by initial exploration variance\n\n" + sweep_table)
        echo(sections[-1] + "\n")
        variances = best
    prog = Progress(len(settings.strategies) * settings.reps, "via-point")
    curves = run_curves(settings, prog, variances)
    prog.close()
    write_csv(curves, out / "viapoint.csv")
    label = {s: f"{s} ({variances[s]:g})" for s in curves}
    plot_curves({label[s]: c for s, c in curves.items()}, out / "viapoint.png",
                f"Via-point task, {settings.reps} repetitions (exploration variance in brackets)")
    table = markdown_table(TABLE_HEADER, summary_rows(curves))
    head = ", ".join(f"{s}={variances[s]:g}" for s in settings.strategies)
    sections.append(f"Via-point comparison ({settings.reps} reps x {settings.updates} updates x "
                    f"{settings.rollouts} rollouts; exploration {head})\n\n" + table)
    echo(sections[-1])
    (out / "viapoint.md").write_text("\n\n".join(sections) + "\n")
    return curves
