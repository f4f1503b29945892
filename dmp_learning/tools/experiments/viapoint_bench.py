"""Reproduction of the paper's Fig. 4: PI2 with four exploration strategies on the 10-DoF via-point task.

Settings follow Sec. IV-A: eliteness h = 10, 100 updates of 10 rollouts, exploration decay 0.995, 5
exploration parameters per DoF for ``relevant`` and ``dual``, 10 repetitions, and ``coordinated`` = the
standard strategy on a PCA coordination matrix of r = 5.  The paper does not give the main DMP's number of
kernels for this task; we use ``N_BASIS = 10`` per DoF (0.5 s at 50 Hz has 26 samples, so 10 kernels still
leave the fit over-determined and follow the minimum-jerk start to about 3e-4 rad).  Covariance adaptation
is off, as the paper uses it only for the circle task; :func:`config_for` passes these settings explicitly (the
:class:`LearnConfig` defaults are the learner node's, for the circle task).
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...core.dmp import Dmp
from ...core.learning import LearnConfig, Learner
from ...runtime.run import learn
from ...runtime.summary import markdown_table, plot_curves
from ...tasks.viapoint import ViaPointTask
from .report import Progress, first_reaching, quartiles, write_curves

N_BASIS = 10
STRATEGIES = ("standard", "relevant", "dual", "coordinated")
PAPER_EXPLORATION = {"standard": 1e4, "dual": 1e5, "relevant": 1e4, "coordinated": 1e4}
SWEEP_GRID = (1e0, 1e1, 1e2, 1e3, 1e4, 1e5)


@dataclass
class ViaPointSettings:
    strategies: tuple = STRATEGIES
    reps: int = 10
    updates: int = 100
    rollouts: int = 10
    seed: int = 0
    exploration: dict = None      # strategy -> initial variance; missing entries take the paper's values
    n_basis: int = N_BASIS        # or a sequence of counts, each run in turn (see main)

    def variance(self, strategy):
        return (self.exploration or {}).get(strategy, PAPER_EXPLORATION[strategy])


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
    """The DMP of the task's minimum-jerk demonstration, on the task's grid, with ``n_basis`` kernels per DoF.

    The fit is on the task's own samples while there are at least ``n_basis`` of them (10 and 20 kernels on
    0.5 s at 50 Hz = 26 samples).  With more kernels (30) that least-squares problem is under-determined, so the
    demonstration -- an analytic minimum-jerk trajectory -- is evaluated on a grid ``k`` times finer (``k`` the
    smallest integer giving at least ``2 n_basis`` intervals), fitted there, and the DMP is put back on the
    task's grid with the same weights and ``tau`` (the kernels are functions of the phase, not of the samples).
    On the task's grid it then follows the demonstration to 2.4e-4 rad for 30 kernels, as the grid fits do for
    10 (3.7e-4) and 20 (2.2e-4).
    """
    t, y, yd, ydd = task.demonstration()
    if t.size >= n_basis:
        return Dmp.fit(t, y, n_basis=n_basis, yd=yd, ydd=ydd)
    k = -(-2 * n_basis // (t.size - 1))
    fine = ViaPointTask(n_dof=task.n_dof, link_length=task.link_length, duration=task.duration, rate=task.rate * k)
    t_f, y_f, yd_f, ydd_f = fine.demonstration()
    dmp = Dmp.fit(t_f, y_f, n_basis=n_basis, yd=yd_f, ydd=ydd_f)
    return replace(dmp, dt=float(t[1] - t[0]), n_steps=t.size)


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


def kernel_counts(settings):
    """The kernel counts per DoF to run: ``settings.n_basis`` is one count or a sequence of them."""
    n = settings.n_basis
    counts = tuple(int(k) for k in n) if isinstance(n, (tuple, list)) else (int(n),)
    if not counts or any(k < 1 for k in counts):
        raise ValueError(f"n_basis must be a positive integer or a list of them, got {n!r}")
    return counts


def main(settings, out, do_sweep=False, echo=print):
    """Run the comparison (after a sweep if asked), write CSV, PNG and table into ``out``; return the curves.

    With one kernel count (``settings.n_basis`` an int) the files are ``viapoint.csv`` (``strategy,rep,update,
    cost``), ``viapoint.png`` and ``viapoint.md``.  With several (e.g. ``(10, 20, 30)``: Fig. 4 with more kernels
    per joint, where relevant directions keep a smaller share of each joint's directions) every count is run
    in turn (with its own sweep if asked), the CSV files get a leading ``kernels`` column, the table a
    ``kernels`` column, and each count its picture ``viapoint_k<n>.png``; the returned curves are keyed by
    ``(kernels, strategy)``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    counts = kernel_counts(settings)
    multi = len(counts) > 1
    sections, rows, heads, pictures = [], [], [], []
    all_curves, all_sweeps = {}, {}
    for n_basis in counts:
        s = replace(settings, n_basis=n_basis)
        tag = f", {n_basis} kernels per DoF" if multi else ""
        variances = {st: s.variance(st) for st in s.strategies}
        if do_sweep:
            prog = Progress(len(SWEEP_GRID) * len(s.strategies) * s.reps, "sweep" + tag)
            best, sweep_rows, sweep_curves = sweep(s, progress=prog)
            prog.close()
            all_sweeps.update({((n_basis,) + key if multi else key): c for key, c in sweep_curves.items()})
            sweep_table = markdown_table(("strategy",) + tuple(f"{v:g}" for v in SWEEP_GRID) + ("best",), sweep_rows)
            sections.append(f"Final median cost by initial exploration variance{tag}\n\n" + sweep_table)
            echo(sections[-1] + "\n")
            variances = best
        prog = Progress(len(s.strategies) * s.reps, "via-point" + tag)
        curves = run_curves(s, prog, variances)
        prog.close()
        picture = f"viapoint_k{n_basis}.png" if multi else "viapoint.png"
        label = {st: f"{st} ({variances[st]:g})" for st in curves}
        plot_curves({label[st]: c for st, c in curves.items()}, out / picture,
                    f"Via-point task{tag}, {s.reps} repetitions (exploration variance in brackets)")
        pictures.append(picture)
        rows += [((str(n_basis),) if multi else ()) + row for row in summary_rows(curves)]
        all_curves.update({((n_basis, st) if multi else st): c for st, c in curves.items()})
        heads.append((f"{n_basis} kernels: " if multi else "") + ", ".join(f"{st}={variances[st]:g}"
                                                                          for st in s.strategies))
    if multi:
        write_curves(out / "viapoint.csv", ["kernels", "strategy"], all_curves)
        if do_sweep:
            write_curves(out / "sweep.csv", ["kernels", "strategy", "exploration"], all_sweeps)
    else:
        write_csv(all_curves, out / "viapoint.csv")
        if do_sweep:
            write_sweep_csv(all_sweeps, out / "sweep.csv")
    table = markdown_table((("kernels",) if multi else ()) + TABLE_HEADER, rows)
    sections.append(f"Via-point comparison ({settings.reps} reps x {settings.updates} updates x "
                    f"{settings.rollouts} rollouts; exploration {'; '.join(heads)})\n\n" + table)
    echo(sections[-1])
    sections.append(" ".join(f"![{p}]({p})" for p in pictures))
    (out / "viapoint.md").write_text("\n\n".join(sections) + "\n")
    return all_curves
