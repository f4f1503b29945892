"""Optimisers and exploration strategies past the paper on the WAM circle task (Fig. 5's protocol).

Two comparisons, each run through :func:`optimizers.main` (sweep on one seed stream, comparison on fresh
seeds, rank tests with Holm's adjustment, the run as the unit):

``optimizers``    PI2, PI2-CMA (the paper's circle optimiser), PIBB and CMA-ES with CMU (``cmu``, Algorithm 1),
                  each at its own best initial exploration variance (other variants on request).
``combinations``  PI2-CMA with the paper's future-work combinations, CMU with dual-layer exploration
                  (``cmu+dual``, Eq. 5) and with relevant directions (``cmu+relevant``, Eq. 4), beside the best
                  fixed r of Fig. 5 (``r=7``: standard exploration on all seven PCA coordination vectors) and
                  dual-layer exploration without CMU (``r=7+dual``), each at its own best variance.  The last is
                  the control that says what limits ``cmu+dual``: CMU's dimension drops, or the dual layer.
                  :func:`combination_report` asks whether ``cmu+dual`` reaches the ``r=7`` runs' median final
                  cost within half the updates.

Every run is the circle benchmark's own (:func:`circle_bench.run_runs`: the reference generator's safety gate,
the computed-torque simulator at 500 Hz, 200 updates of 10 rollouts, ``off_span: project``).  The sweep runs
:attr:`CircleOptimizerSettings.sweep_updates` updates of :attr:`~CircleOptimizerSettings.sweep_reps` runs per
variance, so that the whole protocol fits in an hour on two cores; its seed stream is separate from the
comparison's.  The comparison's seed stream is the circle benchmark's: its PI2-CMA runs at variance 1 are
those of ``dmp-learning bench circle``.
"""
from __future__ import annotations

import time
import zlib
from concurrent.futures import FIRST_COMPLETED, wait
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...runtime.summary import markdown_table
from . import optimizers
from .circle_bench import CircleSettings, RunSpec, batches, drop_updates, parse_variant, run_runs, uses_cmu
from .pool import process_pool
from .report import curve_stats, format_p, holm, mann_whitney

#: Half decades around the circle benchmark's variance of 1; a best value at an end is searched beyond it.
GRID = (0.316, 1.0, 3.16)
#: The combinations: dual layer needed about ten times standard exploration's variance on the via-point task.
COMBINATION_GRID = (1.0, 3.16, 10.0)
OPTIMIZER_VARIANTS = ("cmu",)
COMBINATION_VARIANTS = ("r=7", "cmu+dual", "cmu+relevant", "r=7+dual")
FIXED_R = "r=7"          # the best fixed-r variant of Fig. 5 (docs/results.md), the combinations' reference
SWEEP_SEED = zlib.crc32(b"sweep")           # the sweep's seed stream; the comparison uses the circle's (seed 0)
REFERENCE = "pi2-cma"                        # the paper's optimiser for the circle


@dataclass
class CircleOptimizerSettings(optimizers.OptimizerSettings):
    """Settings of ``dmp-learning bench circle --optimizers``: the circle benchmark's, per (optimiser, variant)."""

    strategies: tuple = OPTIMIZER_VARIANTS     # circle variants (r=<k>, cmu, optionally +dual / +relevant)
    updates: int = 200
    grid: tuple = GRID
    sweep_updates: int = 50
    sweep_reps: int = 2
    together: int = 2
    n_explore: int = 5
    off_span: str = "project"

    def validate(self):
        from ...core.validation import count

        if not self.optimizers or len(set(self.optimizers)) != len(self.optimizers):
            raise ValueError(f"optimizers must be distinct names of {', '.join(optimizers.OPTIMIZERS)}, "
                             f"got {self.optimizers!r}")
        for name in self.optimizers:
            optimizers.check_optimizer(name)
        if not self.strategies or len(set(self.strategies)) != len(self.strategies):
            raise ValueError(f"variants must be distinct circle variants, got {self.strategies!r}")
        for v in self.strategies:
            parse_variant(v)
        for name in ("reps", "updates", "sweep_updates", "sweep_reps", "together"):
            count(getattr(self, name), name)
        count(self.rollouts, "rollouts", low=2)
        if self.sweep and (not self.grid or min(self.grid) <= 0):
            raise ValueError(f"grid must be positive variances, got {self.grid!r}")
        if not self.sweep:
            missing = [v for v in self.strategies if v not in self.exploration]
            if missing:
                raise ValueError(f"exploration must give a variance for {', '.join(missing)} when not sweeping")

    def circle(self, optimizer, variant, variance, stream):
        """The circle benchmark's settings of one group of runs."""
        sweep = stream == "sweep"
        return CircleSettings(variants=(variant,), reps=self.sweep_reps if sweep else self.reps,
                              updates=self.sweep_updates if sweep else self.updates, rollouts=self.rollouts,
                              seed=SWEEP_SEED + self.seed if sweep else self.seed, variance=float(variance),
                              together=self.together, n_explore=self.n_explore, off_span=self.off_span,
                              optimizer=optimizer)


def _specs(cs, variant):
    from ...core.learning import CMU_ETA
    return [RunSpec(variant, rep, float(CMU_ETA) if uses_cmu(variant) else None) for rep in range(cs.reps)]


def _batch(args):
    specs, cs = args
    c0 = time.process_time()
    results = run_runs((specs, cs))
    return results, time.process_time() - c0


def run_groups(groups, s, progress=None, jobs=1):
    """:class:`optimizers.Benchmark` ``run_groups`` on the circle: every group's runs in batches of
    ``s.together`` on a pool of ``jobs`` processes.  Also fills :data:`LAST_RUNS` with each group's
    :class:`~circle_bench.RunResult` list (coordination dimensions and failed rollouts for the report)."""
    tasks = []
    for group in groups:
        opt, variant, variance, stream = group
        cs = s.circle(opt, variant, variance, stream)
        tasks += [(group, (batch, cs)) for batch in batches(_specs(cs, variant), cs.together)]
    runs, cpu = {group: {} for group in groups}, {}

    def take(group, results, seconds):
        for res in results:
            runs[group][res.spec.rep] = res
        cpu[group[0]] = cpu.get(group[0], 0.0) + seconds
        if progress:
            progress.step(len(results), note=f"{group[3]} {group[0]} {group[1]} {group[2]:g}")

    if jobs <= 1:
        for group, args in tasks:
            take(group, *_batch(args))
    else:
        with process_pool(jobs) as pool:
            futures = {pool.submit(_batch, args): group for group, args in tasks}
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for f in done:
                    take(futures.pop(f), *f.result())
    out = {}
    for group, by_rep in runs.items():
        ordered = [by_rep[k] for k in sorted(by_rep)]
        LAST_RUNS[group] = ordered
        out[group] = np.array([r.costs for r in ordered])
    return out, cpu


#: Per group of the last :func:`run_groups` calls, the circle benchmark's RunResult of each run.
LAST_RUNS = {}


def _describe(s):
    return (f"{s.reps} reps x {s.updates} updates x {s.rollouts} rollouts per (optimiser, variant) at 500 Hz; "
            f"sweep {s.sweep_reps} reps x {s.sweep_updates} updates per variance")


CIRCLE = optimizers.Benchmark("circle_optimisers", "WAM circle task (Fig. 5)", REFERENCE, run_groups, _describe,
                              key="variant")
COMBINATIONS = optimizers.Benchmark("circle_combinations", "WAM circle task (Fig. 5), CMU combinations",
                                    REFERENCE, run_groups, _describe, key="variant")


def combination_settings(**kw):
    """The combinations' comparison: PI2-CMA only, each variant at its own variance."""
    kw.setdefault("optimizers", (REFERENCE,))
    kw.setdefault("strategies", COMBINATION_VARIANTS)
    kw.setdefault("grid", COMBINATION_GRID)
    return CircleOptimizerSettings(**kw)


# ------------------------------------------------------------------------------ the combinations' question
def combination_report(curves, dims, reference_curves, s, label="r=7"):
    """Markdown: does ``cmu+dual`` reach the best fixed-r final cost within half the updates, and what limits it.

    ``curves``: {(optimiser, variant): costs (runs, updates + 1)}; ``dims``: {variant: each run's coordination
    dimension per update}; ``reference_curves``: the best fixed-r runs, whose median final cost is the level.

    Measured per variant: the updates each run needs to reach the level (None: never); its final cost against
    the reference's (two-sided Mann-Whitney U, Holm over the variants); for CMU variants, the updates of the
    dimension drops and the dimension at the end.  ``r=7+dual`` against ``cmu+dual`` isolates CMU's drops;
    ``r=7+dual`` against the reference isolates the dual layer.
    """
    level = optimizers.final_median(reference_curves)
    half = s.updates // 2
    rows, ps = [], []
    for v in s.strategies:
        c = curves[REFERENCE, v]
        st = curve_stats(c)
        first, reached = optimizers.reach_updates(c, level)
        n_half = int(np.sum(reached & (first <= half)))
        got = first[reached]
        t = (mann_whitney(c[:, -1], np.asarray(reference_curves)[:, -1]) if v != label
             else mann_whitney([], []))                  # the reference itself: nothing to test
        ps.append(t.p)
        run_dims = [np.asarray(d, dtype=float) for d in dims.get(v, [])]
        drops = [drop_updates(d) for d in run_dims]
        end_dim = [int(d[np.isfinite(d)][-1]) for d in run_dims if np.isfinite(d).any()]
        rows.append([v, f"{st.median[half]:.4g}", f"{st.median[-1]:.4g}", f"[{st.q1[-1]:.3g}, {st.q3[-1]:.3g}]",
                     f"{n_half}/{len(first)}", f"{got.size}/{len(first)}",
                     f"{np.median(got):g}" if got.size else "never",
                     f"{t.effect:.2f}" if np.isfinite(t.effect) else "-", format_p(t.p), None,
                     (", ".join(f"{np.median([d[k] for d in drops if len(d) > k]):g}"
                                for k in range(max((len(d) for d in drops), default=0))) or "none")
                     if uses_cmu(v) else "-",
                     f"{np.median(end_dim):g}" if end_dim else "-"])
    for row, p in zip(rows, holm(ps)):
        row[9] = format_p(p)
    header = ("variant", f"median cost at update {half}", "final median", "final [q1, q3]",
              f"runs reaching the level by update {half}", "runs reaching it by the end", "updates to reach (median)",
              f"U / (n n) against {label}", "p (two-sided)", "p (Holm)", "median update of each DoF drop",
              "dimension at the end (median)")
    text = (f"## Does CMU + dual layer reach the best fixed-r final cost in half the updates?\n\n"
            f"Level: the median final cost of the best fixed-r runs ({label}, PI2-CMA at its own best variance, "
            f"{len(reference_curves)} runs): {level:.4g}.  Half the updates: {half}.\n\n"
            + markdown_table(header, rows))
    return text


def main(s, out, echo=print, progress_stream=None, jobs=1, bench=CIRCLE):
    """:func:`optimizers.main` on the circle; also writes the runs' dimensions, returns what it does."""
    LAST_RUNS.clear()
    result = optimizers.main(s, out, echo=echo, progress_stream=progress_stream, jobs=jobs, bench=bench)
    write_dims_csv(Path(out) / f"{bench.name}_dims.csv")
    return result


def combinations_main(s, out, echo=print, progress_stream=None, jobs=1):
    """The combinations' comparison (:func:`combination_settings`), with :func:`combination_report` and a plot
    of every variant's curves in one panel appended to ``circle_combinations.md``."""
    if FIXED_R not in s.strategies or "cmu+dual" not in s.strategies:
        raise ValueError(f"variants must include {FIXED_R} and cmu+dual, got {','.join(s.strategies)}")
    curves, variances, text = main(s, out, echo=lambda _: None, progress_stream=progress_stream, jobs=jobs,
                                   bench=COMBINATIONS)
    out = Path(out)
    dims, _ = read_dims_csv(out / f"{COMBINATIONS.name}_dims.csv")
    extra = combination_report(curves, dims, curves[REFERENCE, FIXED_R], s, label=FIXED_R)
    picture = f"{COMBINATIONS.name}_curves.png"
    plot_variants(curves, s, variances, out / picture)
    text = text + "\n" + extra + f"\n\n![{picture}]({picture})\n"
    (out / f"{COMBINATIONS.name}.md").write_text(text)
    echo(text)
    return curves, variances, text


def read_curves_csv(path):
    """{(optimiser, variant): costs (runs, updates + 1)} of a ``report.write_curves`` file."""
    import csv

    cells = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            cells.setdefault((row["optimizer"], row["variant"]), {})[int(row["rep"]), int(row["update"])] = \
                float(row["cost"])
    out = {}
    for key, values in cells.items():
        reps = 1 + max(r for r, _ in values)
        n = 1 + max(u for _, u in values)
        out[key] = np.array([[values[r, u] for u in range(n)] for r in range(reps)])
    return out


def combinations_report_from(out, s=None, echo=print):
    """Rebuild the combinations' question and its plot from a finished run's files in ``out`` (runs nothing);
    returns the Markdown of the question."""
    out = Path(out)
    s = s or combination_settings()
    curves = read_curves_csv(out / f"{COMBINATIONS.name}.csv")
    dims, variances = read_dims_csv(out / f"{COMBINATIONS.name}_dims.csv")
    s = dataclasses.replace(s, strategies=tuple(v for _, v in curves), reps=next(iter(curves.values())).shape[0],
                            updates=next(iter(curves.values())).shape[1] - 1)
    text = combination_report(curves, dims, curves[REFERENCE, FIXED_R], s, label=FIXED_R)
    plot_variants(curves, s, variances, out / f"{COMBINATIONS.name}_curves.png")
    echo(text)
    return text


def plot_variants(curves, s, variances, path, optimizer=REFERENCE):
    """One panel: per variant the median noise-free cost over the runs and its quartile band, against the
    number of exploration rollouts."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=100)
    for v in s.strategies:
        st = curve_stats(curves[optimizer, v])
        x = np.arange(st.median.size) * s.rollouts
        (line,) = ax.plot(x, st.median, lw=1.6, label=f"{v} ({variances[optimizer, v]:.3g})")
        ax.fill_between(x, st.q1, st.q3, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_yscale("log")
    ax.set_xlabel(f"exploration rollouts ({s.rollouts} per update)")
    ax.set_ylabel("cost of the noise-free policy")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title=f"{optimizer}: variant (variance)", title_fontsize=8)
    ax.set_title(f"WAM circle task: median and quartiles of {s.reps} runs per variant")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_dims_csv(path):
    """Every run's coordination dimension per update and its failed-rollout count, for the report's drops."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["optimizer", "variant", "exploration", "stream", "rep", "unexecuted", "stalled", "dims"])
        for (opt, variant, variance, stream), results in LAST_RUNS.items():
            for r in results:
                dims = " ".join("nan" if not np.isfinite(d) else str(int(d)) for d in r.dims)
                w.writerow([opt, variant, repr(float(variance)), stream, r.spec.rep, r.unexecuted, r.stalled, dims])
    return path


def read_dims_csv(path, stream="compare"):
    """Of the ``stream`` runs in a :func:`write_dims_csv` file: ``({variant: [dims array of each run]},
    {(optimiser, variant): initial exploration variance})``."""
    import csv

    dims, variances = {}, {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if row["stream"] == stream:
                dims.setdefault(row["variant"], []).append(np.array([float(x) for x in row["dims"].split()]))
                variances[row["optimizer"], row["variant"]] = float(row["exploration"])
    return dims, variances
