"""Shared pieces of the experiment scripts and reports: progress lines with an ETA, learning-curve statistics,
tests, plots, and the before/after lines of summaries (cost, its terms, the tool's distances in mm)."""
from __future__ import annotations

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



def plot_curves(curves, path, title, ylabel="cost of the noise-free policy"):
    """Mean and spread of learning curves per label on a log axis (as the seed's Figs. 4 and 5).

    ``curves`` maps a label to an array (reps, updates + 1).  The band is mean +- one standard deviation
    over the repetitions, its lower edge clipped at the smallest cost observed (a log axis cannot show
    zero or negative values; the seed notes the same asymmetry).  NaN (a noise-free rollout that did not
    execute) is left out of an update's mean and spread; an update where no repetition has a cost leaves a gap.
    The axis is linear when some cost is zero or negative, and a figure with no finite cost at all says so in
    its middle instead of a curve.
    """
    import warnings

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=100)
    seen = []
    for label, c in curves.items():
        c = np.asarray(c, dtype=float)
        c = c.reshape(1, -1) if c.ndim < 2 else c
        if not np.isfinite(c).any():
            continue
        with warnings.catch_warnings():                  # all-NaN updates give NaN: a gap
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, std, low = np.nanmean(c, axis=0), np.nanstd(c, axis=0), np.nanmin(c, axis=0)
        lower, upper = np.maximum(mean - std, low), mean + std
        x = np.arange(c.shape[1])
        (line,) = ax.plot(x, mean, label=label, lw=1.6, marker="o" if np.isfinite(mean).sum() == 1 else None)
        ax.fill_between(x, lower, upper, color=line.get_color(), alpha=0.2)
        seen += [v[np.isfinite(v)] for v in (mean, lower, upper)]
    if not seen:
        empty = not any(np.size(c) for c in curves.values())
        ax.text(0.5, 0.5, "no cost recorded yet" if empty else "no finite cost: the noise-free policy never executed",
                ha="center", va="center", transform=ax.transAxes)
    elif min(float(v.min()) for v in seen if v.size) > 0:
        ax.set_yscale("log")
    ax.set_xlabel("update")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    if seen:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def fmt_cost(value):
    """A total cost for tables and logs: 4 significant digits, or "not executed" for NaN (or None)."""
    if value is None or not np.isfinite(value):
        return "not executed"
    return f"{value:.4g}"


def is_angle(name):
    """Whether a task's distance ``name`` is in radians (a joint-space task marks them " (rad)")."""
    return str(name).endswith("(rad)")


def fmt_distance(name, value, unit=True):
    """A task's distance in mm (or rad for names ending in " (rad)"); "n/a" for None or NaN."""
    if value is None or not np.isfinite(value):
        return "n/a"
    if is_angle(name):
        return f"{value:.3g}" + (" rad" if unit else "")
    mm = 1e3 * float(value)
    return (f"{mm:.1f}" if abs(mm) >= 0.95 else f"{mm:.2g}") + (" mm" if unit else "")


def _names(*dicts):
    return list(dict.fromkeys(k for d in dicts if d for k in d))


def error_line(first, last):
    """One line of the tool's distances before and after learning, e.g.
    ``"tool distance: goal 12.3 -> 1.4 mm, via 1 40.2 -> 3.1 mm"``.

    ``first`` and ``last`` map a distance's name to metres (radians for names ending in " (rad)"), as a
    task's :class:`~dmp_learning.tasks.base.Evaluation` ``errors`` of the noise-free rollout of the first and
    of the last update; either may be None or lack a name ("n/a").  Without any distance the line says so.
    """
    first, last = dict(first or {}), dict(last or {})
    names = _names(first, last)
    if not names:
        return "tool distance: not logged (the task reports none, or no noise-free rollout was scored)"
    unit = lambda n: " rad" if is_angle(n) else " mm"
    label = lambda n: n[:-len("(rad)")].rstrip() if is_angle(n) else n
    return "tool distance: " + ", ".join(
        f"{label(n)} {fmt_distance(n, first.get(n), unit=False)} -> {fmt_distance(n, last.get(n), unit=False)}"
        f"{unit(n)}" for n in names)


def _total(value):
    return None if value is None else float(np.sum(value))


def before_after_rows(costs, terms=None, errors=None):
    """Rows ``(quantity, before, after)`` of the noise-free policy before and after learning.

    ``costs`` is ``(first, last)`` total costs (NaN: not executed); ``terms`` is ``(first, last)`` dicts of
    cost term -> immediate costs (an array, summed) or a total, each shown with its share of the total;
    ``errors`` is ``(first, last)`` dicts of distance -> metres.  Missing dicts (None) show "n/a"; when no
    terms or no distances were logged a row says so.
    """
    rows = [("cost", fmt_cost(costs[0]), fmt_cost(costs[1]))]
    t0, t1 = [{k: _total(v) for k, v in (d or {}).items()} for d in (terms or (None, None))]
    names = _names(t0, t1)

    def share(d, n):
        total = sum(v for v in d.values() if v is not None and np.isfinite(v))
        v = d.get(n)
        if v is None or not np.isfinite(v):
            return "n/a"
        return f"{v:.4g} ({100 * v / total:.0f} %)" if total > 0 else f"{v:.4g}"

    rows += [(f"cost term: {n}", share(t0, n), share(t1, n)) for n in names]
    if not names:
        rows.append(("cost terms", "not logged", "not logged"))
    e0, e1 = (dict(d or {}) for d in (errors or (None, None)))
    names = _names(e0, e1)
    rows += [(f"tool distance: {n}" + ("" if is_angle(n) else " (mm)"), fmt_distance(n, e0.get(n), unit=False),
              fmt_distance(n, e1.get(n), unit=False)) for n in names]
    if not names:
        rows.append(("tool distance", "not logged", "not logged"))
    return rows


def markdown_table(header, rows):
    """A Markdown table from a header and rows of already formatted strings."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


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
