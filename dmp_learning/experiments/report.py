"""Shared pieces of the experiment scripts: a terminal progress bar, learning-curve statistics and plots."""
from __future__ import annotations

import sys
import time

import numpy as np


class Progress:
    """A one-line progress bar on stderr, shown only when stderr is a terminal."""

    def __init__(self, total, label="", stream=None, width=30):
        self.total, self.label, self.width = max(int(total), 1), label, width
        self.stream = sys.stderr if stream is None else stream
        self.enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.done = 0
        self.start = time.monotonic()

    def step(self, n=1, note=""):
        self.done += n
        if not self.enabled:
            return
        frac = min(self.done / self.total, 1.0)
        elapsed = time.monotonic() - self.start
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * int(frac * self.width)
        self.stream.write(f"\r{self.label} [{bar:<{self.width}}] {self.done}/{self.total} "
                          f"ETA {eta:5.1f}s {note}\x1b[K")
        self.stream.flush()

    def close(self):
        if self.enabled:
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


def plot_curves(curves, path, title, ylabel="cost of the noise-free policy"):
    """Mean and spread of learning curves per label on a log axis (as the seed's Figs. 4 and 5).

    ``curves`` maps a label to an array (reps, updates + 1).  The band is mean +- one standard deviation
    over the repetitions, its lower edge clipped at the smallest cost observed (a log axis cannot show
    zero or negative values; the seed notes the same asymmetry).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=100)
    for label, c in curves.items():
        c = np.asarray(c, dtype=float)
        mean, std = c.mean(axis=0), c.std(axis=0)
        x = np.arange(c.shape[1])
        (line,) = ax.plot(x, mean, label=label, lw=1.6)
        ax.fill_between(x, np.maximum(mean - std, c.min(axis=0)), mean + std, color=line.get_color(), alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("update")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def markdown_table(header, rows):
    """A Markdown table from a header and rows of already formatted strings."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
