"""Optimisers beside the paper's PI2 on the via-point task (Fig. 4): PI2, PI2-CMA, PIBB and CMA-ES.

Every (optimiser, strategy) pair is run at its own best initial exploration: a sweep over :data:`GRID` picks,
for each pair, the variance with the lowest median final cost on its own seed stream (``sweep``), and the
comparison then runs each pair at that variance on fresh seeds (``compare``), so no run that chose a setting
is also one that measures it.  Seeds differ per optimiser, strategy, repetition and stream: the samples the
tests compare are independent.

Settings other than the optimiser are the via-point benchmark's (:func:`viapoint_bench.config_for`: h = 10,
gamma_e = 0.995, 1 % floor, 5 exploration parameters per DoF, ``coordinated`` = standard on a PCA matrix of
r = 5, 100 updates of 10 rollouts).  The optimisers (:mod:`dmp_learning.core.updaters`):

``pi2``       PI2 without covariance adaptation: the paper's Fig. 4
``pi2-cma``   PI2-CMA (the paper's choice for the circle task)
``pibb``      PIBB without covariance adaptation (decay and floor only)
``pibb-cma``  PIBB with covariance adaptation
``cmaes``     CMA-ES (its own step size and covariance; no decay)

What is measured, with the run as the unit (one value per run):

- the final cost (noise-free policy after the last update);
- the updates a run needs to reach a fixed level: per strategy, :data:`LEVEL_FACTOR` times the median final
  cost of PI2 (``pi2``, the paper's optimiser) at that strategy; a run that never gets there counts as
  ``updates + 1`` (worse than every run that does; the tests are rank tests) and the table says how many did.

Between every two optimisers at each strategy: a two-sided Mann-Whitney U test
(:func:`~dmp_learning.tools.experiments.report.mann_whitney`) of each measure, Holm's adjustment over the
table's family (all pairs and strategies of one measure), and a verdict from the adjusted p.
"""
from __future__ import annotations

import itertools
import textwrap
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ...core.learning import Learner
from ...runtime.run import learn
from ...runtime.summary import markdown_table
from ...tasks.viapoint import ViaPointTask
from .pool import process_pool
from .report import Progress, curve_stats, first_reaching, format_p, holm, mann_whitney, write_curves
from .viapoint_bench import N_BASIS, STRATEGIES, config_for, demonstration_dmp, run_seed

#: The optimisers by name: (LearnConfig.optimizer, LearnConfig.cma).
OPTIMIZERS = {"pi2": ("pi2", False), "pi2-cma": ("pi2", True), "pibb": ("pibb", False),
              "pibb-cma": ("pibb", True), "cmaes": ("cmaes", False)}
DEFAULT_OPTIMIZERS = ("pi2", "pi2-cma", "pibb", "cmaes")
REFERENCE = "pi2"            # the optimiser whose final median sets each strategy's level
#: Initial exploration variances of the sweep: half decades from 10 to 1e6 (the via-point benchmark sweeps
#: decades from 1 to 1e5); where a pair's best lands on an end, the sweep goes on past it (EXTEND).
GRID = tuple(float(10 ** (k / 2)) for k in range(2, 13))
#: A pair whose best variance is at an end of the values tried gets one more half decade beyond it, up to
#: this many times, so that no optimiser is measured at a setting the grid cut off.
EXTEND = 4
STEP = float(10 ** 0.5)
LEVEL_FACTOR = 1.1
ALPHA = 0.05


def check_optimizer(name):
    """``name`` if it is a key of :data:`OPTIMIZERS`; ValueError listing them otherwise."""
    if name not in OPTIMIZERS:
        raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}; got {name!r}")
    return name


def optimizer_config(cfg, name):
    """``cfg`` (a LearnConfig) with the optimiser ``name`` of :data:`OPTIMIZERS`."""
    optimizer, cma = OPTIMIZERS[check_optimizer(name)]
    return replace(cfg, optimizer=optimizer, cma=cma)


def stream_of(optimizer, stream):
    """The seed stream of an optimiser: PI2's are the via-point benchmark's own (``sweep``, ``compare``), so its
    runs are those of ``dmp-learning bench viapoint``; every other optimiser has streams of its own."""
    return stream if optimizer == REFERENCE else f"{stream}-{optimizer}"


@dataclass
class OptimizerSettings:
    """Settings of ``dmp-learning bench viapoint --optimizers``."""

    optimizers: tuple = DEFAULT_OPTIMIZERS
    strategies: tuple = STRATEGIES
    reps: int = 10
    updates: int = 100
    rollouts: int = 10
    seed: int = 0
    n_basis: int = N_BASIS
    grid: tuple = GRID
    sweep: bool = True
    exploration: dict = field(default_factory=dict)   # strategy -> variance, used for every optimiser without sweep

    def validate(self):
        from .viapoint_bench import PAPER_EXPLORATION

        if not self.optimizers or len(set(self.optimizers)) != len(self.optimizers):
            raise ValueError(f"optimizers must be distinct names of {', '.join(OPTIMIZERS)}, got {self.optimizers!r}")
        for name in self.optimizers:
            check_optimizer(name)
        bad = [s for s in self.strategies if s not in STRATEGIES]
        if bad or not self.strategies:
            raise ValueError(f"strategies must be a subset of {', '.join(STRATEGIES)}, got {self.strategies!r}")
        if not self.sweep:
            self.exploration = {s: self.exploration.get(s, PAPER_EXPLORATION[s]) for s in self.strategies}


_SETUP = {}


def _setup(n_basis):
    """The via-point task and its demonstration DMP (built once per process and kernel count)."""
    if n_basis not in _SETUP:
        task = ViaPointTask()
        _SETUP[n_basis] = task, demonstration_dmp(task, n_basis)
    return _SETUP[n_basis]


def run_group(optimizer, strategy, variance, s, stream):
    """Learning curves (reps, updates + 1) of one (optimiser, strategy, variance) on seed stream ``stream``."""
    task, dmp = _setup(s.n_basis)
    runs = []
    for rep in range(s.reps):
        cfg = config_for(strategy, variance, s.updates, s.rollouts,
                         run_seed(s.seed, strategy, rep, stream_of(optimizer, stream)))
        runs.append(learn(Learner(dmp, optimizer_config(cfg, optimizer)), task).cost)
    return np.array(runs)


def _group(args):
    """:func:`run_group` in a worker process: (args, curves, CPU seconds it took)."""
    c0 = time.process_time()
    curves = run_group(*args)
    return args, curves, time.process_time() - c0


def run_groups(groups, s, progress=None, jobs=1):
    """{(optimiser, strategy, variance, stream): curves} and {optimiser: CPU seconds} for ``groups`` of
    (optimiser, strategy, variance, stream), on ``jobs`` processes (the results do not depend on it)."""
    out, cpu = {}, {}
    args = [(opt, st, var, s, stream) for opt, st, var, stream in groups]

    def take(result):
        (opt, st, var, _, stream), curves, seconds = result
        out[opt, st, var, stream] = curves
        cpu[opt] = cpu.get(opt, 0.0) + seconds
        if progress:
            progress.step(s.reps, note=f"{stream} {opt} {st} {var:g}")

    if jobs <= 1:
        for a in args:
            take(_group(a))
    else:
        with process_pool(jobs) as pool:
            for result in pool.map(_group, args):
                take(result)
    return out, cpu


# ---------------------------------------------------------------------------------------------- statistics
def final_median(curves):
    """The median final cost of a group of runs; a run whose last noise-free rollout did not execute (NaN)
    counts as the worst, so a setting under which runs stall never looks best."""
    finals = np.asarray(curves, dtype=float)[:, -1]
    return float(np.median(np.where(np.isnan(finals), np.inf, finals)))


def levels(curves, strategies, reference=REFERENCE):
    """Per strategy: :data:`LEVEL_FACTOR` x the reference optimiser's median final cost (NaN if it did not run)."""
    out = {}
    for strategy in strategies:
        ref = curves.get((reference, strategy))
        out[strategy] = LEVEL_FACTOR * final_median(ref) if ref is not None else float("nan")
    return out


def reach_updates(costs, level):
    """Per run, the first update whose cost is at most ``level``; ``updates + 1`` for a run that never gets
    there (censored: worse than every run that does), and whether it got there."""
    costs = np.asarray(costs, dtype=float)
    n = costs.shape[1]
    first = [first_reaching(c, level) if np.isfinite(level) else None for c in costs]
    reached = np.array([u is not None for u in first])
    return np.array([n if u is None else u for u in first], dtype=float), reached


def _median_reach(values, updates):
    """The median of updates-to-level values, ``>updates`` when more than half the runs never got there."""
    med = float(np.median(values))
    return f">{updates}" if med > updates else f"{med:g}"


def summary_rows(curves, variances, s, lv):
    rows = []
    for opt, strategy in itertools.product(s.optimizers, s.strategies):
        c = curves[opt, strategy]
        st = curve_stats(c)
        reach, reached = reach_updates(c, lv[strategy])
        rows.append((opt, strategy, f"{variances[opt, strategy]:.3g}", f"{st.median[0]:.4g}", f"{st.median[-1]:.4g}",
                     f"[{st.q1[-1]:.3g}, {st.q3[-1]:.3g}]", f"{lv[strategy]:.4g}",
                     _median_reach(reach, s.updates), f"{int(reached.sum())}/{len(reached)}",
                     _median_reach(reach * s.rollouts, s.updates * s.rollouts)))
    return rows


def summary_header(reference=REFERENCE, key="strategy"):
    return ("optimizer", key, "exploration", "initial cost", "final cost (median)", "final [q1, q3]",
            f"level ({LEVEL_FACTOR:g} x {reference} final)", "updates to level (median)", "runs reaching",
            "rollouts to level (median)")



def verdict(p_holm, effect, alpha=ALPHA):
    """Wording of a test from Holm's p and ``effect`` = U / (n_A n_B), the probability that a run of A has the
    higher value (below one half: A's runs tend to be lower; medians can tie where many runs never reach)."""
    if not np.isfinite(p_holm):
        return "not tested"
    if p_holm >= alpha:
        return "no significant difference"
    return "A lower" if effect < 0.5 else "B lower"


def pair_tests(curves, s, lv):
    """Two tables of pairwise tests (final cost; updates to the level): rows with Holm's p over each table."""
    tables = {}
    for measure in ("final cost", "updates to level"):
        rows, ps = [], []
        for strategy in s.strategies:
            for a, b in itertools.combinations(s.optimizers, 2):
                ca, cb = curves[a, strategy], curves[b, strategy]
                if measure == "final cost":
                    xa, xb = ca[:, -1], cb[:, -1]
                    ma, mb = f"{np.median(xa):.4g}", f"{np.median(xb):.4g}"
                else:
                    xa, xb = reach_updates(ca, lv[strategy])[0], reach_updates(cb, lv[strategy])[0]
                    ma, mb = _median_reach(xa, s.updates), _median_reach(xb, s.updates)
                t = mann_whitney(xa, xb)
                rows.append([strategy, f"{a} vs {b}", ma, mb, f"{t.u:g}", f"{t.effect:.2f}", format_p(t.p), None,
                             t.effect])
                ps.append(t.p)
        for row, p in zip(rows, holm(ps)):
            row[7] = format_p(p)
            row[-1] = verdict(p, row[-1])
        tables[measure] = rows
    return tables


TEST_HEADER = ("strategy", "A vs B", "A: median", "B: median", "U", "U / (n_A n_B)", "p (two-sided)", "p (Holm)",
               "verdict at alpha = 0.05 on Holm's p")


# --------------------------------------------------------------------------------------------- the outputs
def plot_optimizers(curves, s, variances, path, title):
    """One panel per strategy: per optimiser the median noise-free cost over the reps (line) and its quartiles
    (band), against the number of exploration rollouts (``update * rollouts``), on a log cost axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(s.strategies)
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 4.2 * rows), dpi=100, squeeze=False, sharey=True)
    colours = dict(zip(OPTIMIZERS, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, strategy in zip(axes.flat, s.strategies):
        for opt in s.optimizers:
            st = curve_stats(curves[opt, strategy])
            x = np.arange(st.median.size) * s.rollouts
            ax.plot(x, st.median, lw=1.6, color=colours[opt], label=f"{opt} ({variances[opt, strategy]:.3g})")
            ax.fill_between(x, st.q1, st.q3, color=colours[opt], alpha=0.2, lw=0)
        ax.set_yscale("log")
        ax.set_title(strategy)
        ax.set_xlabel(f"exploration rollouts ({s.rollouts} per update)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, title="optimizer (variance)", title_fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("cost of the noise-free policy")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(title, 60 * cols), fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class Benchmark:
    """The task an optimiser comparison runs on: how to run groups of runs, and how to name them.

    ``run_groups(groups, s, progress, jobs)`` takes (optimiser, strategy, variance, stream) tuples and returns
    ({group: curves of shape (runs, updates + 1)}, {optimiser: CPU seconds}); ``describe(s)`` is the title line
    of the report.  :func:`main` does the sweep, the comparison, the tests and the report for any of them.
    """

    name: str                    # stem of the files written
    title: str                   # the task's name in the report, e.g. "Via-point task (Fig. 4)"
    reference: str               # the optimiser whose median final cost sets each strategy's level
    run_groups: Callable
    describe: Callable
    key: str = "strategy"        # what the second part of a pair is called in the tables


def _describe_viapoint(s):
    return (f"{s.reps} reps x {s.updates} updates x {s.rollouts} rollouts per (optimiser, strategy), "
            f"{s.n_basis} kernels per DoF")


VIAPOINT = Benchmark("viapoint_optimisers", "Via-point task (Fig. 4)", REFERENCE, run_groups, _describe_viapoint)


def main(s, out, echo=print, progress_stream=None, name=None, jobs=1, bench=VIAPOINT):
    """Sweep (if ``s.sweep``), compare, and write ``<name>.csv``, ``<name>_sweep.csv``, ``<name>.md`` and
    ``<name>.png`` into ``out`` (``name``: the benchmark's own by default); returns (curves, variances, Markdown
    text)."""
    s.validate()
    name = name or bench.name
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pairs = list(itertools.product(s.optimizers, s.strategies))
    sections, cpu, tried = [], {}, {}
    if s.sweep:
        prog = Progress(len(pairs) * len(s.grid) * getattr(s, "sweep_reps", s.reps), "sweep", stream=progress_stream,
                        unit="runs", min_interval=5)
        done, cpu = bench.run_groups([(o, st, v, "sweep") for o, st in pairs for v in s.grid], s, prog, jobs)
        prog.close()
        sweep_curves = {(o, st, v): done[o, st, v, "sweep"] for o, st in pairs for v in s.grid}
        tried = {pair: list(s.grid) for pair in pairs}
        extended = []
        for _ in range(EXTEND):
            finals = {key: final_median(c) for key, c in sweep_curves.items()}
            variances = {(o, st): min(tried[o, st], key=lambda v: finals[o, st, v]) for o, st in pairs}
            beyond = [(o, st, variances[o, st] / STEP if variances[o, st] == min(tried[o, st])
                       else variances[o, st] * STEP, "sweep")
                      for o, st in pairs if variances[o, st] in (min(tried[o, st]), max(tried[o, st]))]
            if not beyond:
                break
            done, more = bench.run_groups(beyond, s, None, jobs)
            for o, st, v, _ in beyond:
                sweep_curves[o, st, v] = done[o, st, v, "sweep"]
                tried[o, st].append(v)
                extended.append((o, st, v))
            cpu = {k: cpu.get(k, 0.0) + more.get(k, 0.0) for k in set(cpu) | set(more)}
        finals = {key: final_median(c) for key, c in sweep_curves.items()}
        variances = {(o, st): min(tried[o, st], key=lambda v: finals[o, st, v]) for o, st in pairs}
        write_curves(out / f"{name}_sweep.csv", ("optimizer", bench.key, "exploration"), sweep_curves)
        rows = [(o, st) + tuple(f"{finals[o, st, v]:.3g}" for v in s.grid) + (f"{variances[o, st]:.3g}",)
                for o, st in pairs]
        edge = [f"{o} {st}" for o, st in pairs if variances[o, st] in (min(tried[o, st]), max(tried[o, st]))]
        sections.append("## Sweep: final median cost by initial exploration variance (seed stream `sweep`)\n\n"
                        + markdown_table(("optimizer", bench.key) + tuple(f"{v:.3g}" for v in s.grid) + ("best",),
                                         rows)
                        + ("\n\nBeyond the grid (a best value at its end): "
                           + ", ".join(f"{o} {st} {v:.3g}: {finals[o, st, v]:.3g}" for o, st, v in extended)
                           if extended else "")
                        + ("\n\nStill best at the end of the values tried: " + ", ".join(edge) if edge else ""))
    else:
        variances = {(o, st): float(s.exploration[st]) for o, st in pairs}
    sweep_seconds = time.perf_counter() - t0
    prog = Progress(len(pairs) * s.reps, "compare", stream=progress_stream, unit="runs", min_interval=5)
    done, cpu_compare = bench.run_groups([(o, st, variances[o, st], "compare") for o, st in pairs], s, prog, jobs)
    prog.close()
    curves = {(o, st): done[o, st, variances[o, st], "compare"] for o, st in pairs}
    cpu = {o: cpu.get(o, 0.0) + cpu_compare.get(o, 0.0) for o in s.optimizers}
    elapsed = time.perf_counter() - t0
    write_curves(out / f"{name}.csv", ("optimizer", bench.key), curves)
    lv = levels(curves, s.strategies, bench.reference)
    per_opt = {o: sum(c.shape[0] for (oo, *_), c in list(curves.items()) + list(sweep_curves.items()) if oo == o)
               for o in s.optimizers} if s.sweep else {o: s.reps * len(s.strategies) for o in s.optimizers}
    timing = ", ".join(f"{o} {cpu[o]:.0f} s CPU ({1e3 * cpu[o] / per_opt[o]:.0f} ms per run)" for o in s.optimizers)
    plural = "s" if len(s.optimizers) > 1 else ""
    head = (f"# {bench.title} with {len(s.optimizers)} optimiser{plural}: {bench.describe(s)}\n\n"
            f"{sum(per_opt.values())} runs in {elapsed / 60:.1f} min wall on {jobs} process(es) "
            f"({sweep_seconds / 60:.1f} min of it the sweep); {timing}.")
    sections.insert(0, head)
    sections.append("## Comparison on fresh seeds (seed stream `compare`), each at its best exploration\n\n"
                    + markdown_table(summary_header(bench.reference, bench.key),
                                     summary_rows(curves, variances, s, lv))
                    + f"\n\nLevel: {LEVEL_FACTOR:g} x the median final cost of {bench.reference} at the same "
                      f"{bench.key}; a run that never reaches it counts as {s.updates + 1} updates.")
    for measure, rows in pair_tests(curves, s, lv).items():
        if not rows:                       # one optimiser: nothing to compare it with
            continue
        sections.append(f"## Tests between optimisers: {measure} (two-sided Mann-Whitney U, one value per run, "
                        f"Holm over the {len(rows)} rows)\n\n" + markdown_table((bench.key,) + TEST_HEADER[1:], rows))
    picture = f"{name}.png"
    plot_optimizers(curves, s, variances, out / picture,
                    f"{bench.title}: median and quartiles of {s.reps} runs (exploration variance in brackets)")
    sections.append(f"Files: `{name}.csv` (every run's curve)" + (f", `{name}_sweep.csv`" if s.sweep else "")
                    + f", ![{picture}]({picture})")
    text = "\n\n".join(sections) + "\n"
    (out / f"{name}.md").write_text(text)
    echo(text)
    return curves, variances, text
