"""Shared pieces of the benchmarks' reports: progress lines with an ETA, learning-curve statistics, tests, the
number formats of their tables, the CSV file of learning curves and line plots.  Every test takes one value per
run: runs are the independent units of a benchmark, the updates of one run are not.  The learning-curve plot,
the cost / distance formats and Markdown tables are those of the learner's summary,
:mod:`dmp_learning.runtime.summary`."""
from __future__ import annotations

import csv
import itertools
import math
import sys
import time
import warnings
from typing import NamedTuple

import numpy as np


def format_duration(seconds):
    """``42 s``, ``4.1 min`` or ``2.3 h``: a duration in the unit a reader of a progress line thinks in."""
    seconds = float(seconds)
    if not math.isfinite(seconds):
        return "?"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """Progress of ``total`` items, with the elapsed time and an ETA.

    On a terminal: one line redrawn in place (a bar).  Elsewhere (a log file, a pipe, a CI job): one line per
    finished item, e.g. ``circle 12/60 runs, r=4 rep 3 done, elapsed 4.1 min, ETA 16.3 min``, at most one every
    ``min_interval`` seconds (the last item always prints).  The ETA is ``elapsed / done * (total - done)``:
    with items of similar cost run on a pool of processes it is the wall time still to go.
    """

    def __init__(self, total, label="", stream=None, width=30, unit="", min_interval=0.0, clock=time.monotonic):
        self.total, self.label, self.width, self.unit = max(int(total), 1), label, width, unit
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_interval = float(min_interval)
        self.clock = clock
        self.done = 0
        self.start = clock()
        self._last_line = -math.inf

    def line(self, note="", now=None):
        """The text of the current progress line (without bar or line end)."""
        elapsed = (self.clock() if now is None else now) - self.start
        eta = elapsed / self.done * max(self.total - self.done, 0) if self.done else math.inf
        unit = f" {self.unit}" if self.unit else ""
        note = f", {note} done" if note else ""
        return (f"{self.label} {self.done}/{self.total}{unit}{note}, elapsed {format_duration(elapsed)}, "
                f"ETA {format_duration(eta)}").lstrip()

    def step(self, n=1, note=""):
        self.done += n
        now = self.clock()
        text = self.line(note, now)
        if self.tty:
            frac = min(self.done / self.total, 1.0)
            bar = "#" * int(frac * self.width)
            self.stream.write(f"\r[{bar:<{self.width}}] {text}\x1b[K")
        else:
            if now - self._last_line < self.min_interval and self.done < self.total:
                return
            self._last_line = now
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def quartiles(values, axis=0):
    """Median and interquartile range along ``axis``."""
    q1, med, q3 = np.percentile(values, [25, 50, 75], axis=axis)
    return med, q3 - q1


def first_reaching(curve, level):
    """First index at which ``curve <= level``, or None."""
    hits = np.flatnonzero(np.asarray(curve) <= level)
    return int(hits[0]) if hits.size else None


class CurveStats(NamedTuple):
    """Per-update statistics of learning curves over repetitions (arrays of the curves' length)."""

    n: np.ndarray        # finite values per update
    median: np.ndarray
    q1: np.ndarray
    q3: np.ndarray

    @property
    def iqr(self):
        return self.q3 - self.q1


def curve_stats(values, axis=0):
    """Count, median and quartiles along ``axis``, ignoring NaN (a run whose noise-free rollout failed).

    A column with no finite value gives NaN statistics and ``n = 0``.
    """
    values = np.asarray(values, dtype=float)
    n = np.sum(np.isfinite(values), axis=axis)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q1, med, q3 = np.nanpercentile(values, [25, 50, 75], axis=axis)
    return CurveStats(n, med, q1, q3)


class UTest(NamedTuple):
    """A two-sided Mann-Whitney U test of samples ``x`` and ``y``."""

    u: float         # U of x: pairs (x_i, y_j) with x_i > y_j, ties counting one half
    p: float         # two-sided p-value
    n1: int
    n2: int
    method: str      # "exact" (no ties, small samples), "asymptotic" (normal, tie and continuity corrected), "none"
    effect: float    # U / (n1 n2): the probability that a value of x exceeds one of y (0.5: no difference)


EXACT_MAX = 50       # exact null distribution while both samples have at most this many values and no ties


def mann_whitney(x, y):
    """Two-sided Mann-Whitney U test (``scipy.stats.mannwhitneyu``) of the finite values of ``x`` and ``y``.

    The exact null distribution is used for samples of up to :data:`EXACT_MAX` values without ties (10 final
    costs per variant: the normal approximation is rough there), the normal approximation with tie and
    continuity corrections otherwise.  Fewer than one finite value in either sample gives ``p = NaN``.
    """
    from scipy import stats

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    n1, n2 = x.size, y.size
    if n1 == 0 or n2 == 0:
        return UTest(math.nan, math.nan, n1, n2, "none", math.nan)
    ties = np.unique(np.concatenate([x, y])).size < n1 + n2
    method = "exact" if not ties and max(n1, n2) <= EXACT_MAX else "asymptotic"
    res = stats.mannwhitneyu(x, y, alternative="two-sided", method=method)
    return UTest(float(res.statistic), float(res.pvalue), n1, n2, method, float(res.statistic) / (n1 * n2))


class RunTest(NamedTuple):
    """A one-sided or two-sided test on one value per run (a per-run change, or a per-run paired difference)."""

    statistic: float   # sign test: values above zero; signed-rank test: W+, the sum of the ranks of |x| where x > 0
    p: float
    n: int             # values tested: the finite, non-zero ones
    method: str        # "exact", "asymptotic" (normal, tie and continuity corrected) or "none" (nothing to test)
    alternative: str   # "greater" (values above zero), "less" or "two-sided"


def _nonzero(x):
    x = np.asarray(x, dtype=float).ravel()
    x = x[np.isfinite(x)]
    return x[x != 0.0]


def sign_test(x, alternative="greater"):
    """Sign test of the finite values of ``x`` against zero (zeros left out): exact binomial, p = 1/2 per value.

    It asks only whether values above zero are more (``greater``) or fewer (``less``) than half, so it needs no
    assumption on the values' distribution; with 10 runs a one-sided p below 0.05 needs 9 of them above zero.
    """
    from scipy import stats

    x = _nonzero(x)
    k = int(np.sum(x > 0))
    if not x.size:
        return RunTest(math.nan, math.nan, 0, "none", alternative)
    return RunTest(float(k), float(stats.binomtest(k, x.size, 0.5, alternative=alternative).pvalue), int(x.size),
                   "exact", alternative)


def signed_rank(d, alternative="greater"):
    """Wilcoxon signed-rank test (``scipy.stats.wilcoxon``) of the finite paired differences ``d`` against zero.

    Zero differences are left out (Wilcoxon's convention).  Under its null hypothesis each difference is
    symmetric about zero, which holds exactly for the difference of two runs that are exchangeable under the
    null.  The exact null distribution is used for up to :data:`EXACT_MAX` differences without tied absolute
    values, the normal approximation with tie and continuity corrections otherwise.
    """
    from scipy import stats

    d = _nonzero(d)
    if not d.size:
        return RunTest(math.nan, math.nan, 0, "none", alternative)
    ties = np.unique(np.abs(d)).size < d.size
    method = "exact" if not ties and d.size <= EXACT_MAX else "approx"
    res = stats.wilcoxon(d, alternative=alternative, method=method, correction=method == "approx")
    w_plus = float(np.sum(stats.rankdata(np.abs(d))[d > 0]))
    return RunTest(w_plus, float(res.pvalue), int(d.size), "exact" if method == "exact" else "asymptotic",
                   alternative)


def holm(pvalues):
    """Holm's step-down adjustment of a family of p-values (NaN entries are left out of the family and kept).

    The k-th smallest of m p-values becomes ``max_{j <= k} min(1, (m - j + 1) p_(j))``: rejecting where the
    adjusted value is below alpha keeps the family-wise error rate at alpha.
    """
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    order = idx[np.argsort(p[idx], kind="stable")]
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out


def format_p(p):
    """A p-value for a table: two significant digits, scientific below 1e-3."""
    if not np.isfinite(p):
        return "-"
    return f"{p:.1e}" if p < 1e-3 else f"{p:.2g}"


def finite_median(values):
    """The median of the finite values (NaN if there is none): a run whose noise-free rollout failed is left out."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else float("nan")


def format_quartiles(values):
    """``median [q1, q3]`` of the finite values (e.g. distances in mm), ``-`` if there is none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return "-"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.3g} [{q1:.3g}, {q3:.3g}]"


def format_number(x, spec=".4g"):
    """``x`` in the format ``spec``, ``-`` if it is not finite."""
    return "-" if not np.isfinite(x) else format(x, spec)


def format_percent(x):
    """A relative change as a signed percentage (``+12.5 %``), ``-`` if it is not finite."""
    return "-" if not np.isfinite(x) else f"{100 * x:+.1f} %"


def write_curves(path, key_columns, curves):
    """CSV of learning curves: the ``key_columns`` of each curve's key, then ``rep, update, cost`` per sample.

    ``curves`` maps a key (a value, or a tuple matching ``key_columns``) to an array (reps, updates + 1); the
    costs are written with ``repr`` so that reading them back gives the same floats.
    """
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(key_columns) + ["rep", "update", "cost"])
        for key, c in curves.items():
            key = list(key) if isinstance(key, tuple) else [key]
            for rep, upd in itertools.product(range(c.shape[0]), range(c.shape[1])):
                w.writerow(key + [rep, upd, repr(float(c[rep, upd]))])
    return path



def plot_lines(series, path, title, ylabel, xlabel="update", log=False, steps=False):
    """One line per label (``series`` maps a label to a 1-D array over updates), e.g. median r per update."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=100)
    for label, y in series.items():
        y = np.asarray(y, dtype=float)
        x = np.arange(y.size)
        if steps:
            ax.step(x, y, where="post", label=label, lw=1.6)
        else:
            ax.plot(x, y, label=label, lw=1.6)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
