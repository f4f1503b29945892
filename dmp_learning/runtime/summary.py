"""The summary of a learning run: ``summary.md`` and ``learning_curve.png`` (ROS-free; matplotlib when plotting).

The learner node writes it when a run finishes or stops (:func:`write_summary`); the benchmarks and
``dmp-learning analyse`` reuse its pieces: the learning-curve plot (:func:`plot_curves`), the cost and distance
formats (:func:`fmt_cost`, :func:`fmt_distance`), the before/after rows of the noise-free policy
(:func:`error_line`, :func:`before_after_rows`) and Markdown tables.  matplotlib is imported only to plot.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def first_drops(dims):
    """Update index at which r first fell to each lower value: {r: update}."""
    out = {}
    for u in range(1, len(dims)):
        if dims[u] < dims[u - 1]:
            out[int(dims[u])] = u
    return out


def write_summary(output, run, config, elapsed, errors=None, terms=None):
    """``summary.md`` and ``learning_curve.png`` of a finished (or stopped) learning run.

    ``run`` is the :class:`~dmp_learning.runtime.run.LearningRun`.  ``errors`` and ``terms`` are optional pairs
    ``(first, last)`` for the noise-free rollout of the first and of the last update: the task's distances
    (name -> metres) and its cost terms (name -> immediate costs (N,) or their total); the summary shows them
    before and after learning beside the cost (mm, and each term's share).  Any part may be missing: the
    summary says what is (no update, a noise-free policy that never executed, nothing logged).
    """
    output = Path(output)
    costs = np.array(run.noise_free_costs, dtype=float)
    finite = np.isfinite(costs)
    plot_curves({"noise-free policy": costs[None]}, output / "learning_curve.png",
                f"{config.get('strategy')} exploration, coordination {config.get('coordination_param')}")
    drops = first_drops(run.dims)
    if not costs.size:
        cost_line = "- cost of the noise-free policy: none yet (no update finished)"
    elif not finite.any():
        cost_line = "- cost of the noise-free policy: never executed (no noise-free rollout was scored)"
    else:
        cost_line = f"- cost of the noise-free policy: {fmt_cost(costs[0])} -> {fmt_cost(costs[-1])}"
        if not finite.all():
            cost_line += (f" (not executed at update(s) "
                          f"{', '.join(str(u) for u in np.flatnonzero(~finite))})")
    lines = ["# Learning run", "",
             f"- model: `{config.get('model')}`, robot: {config.get('robot')}, task: {config.get('task')}",
             *([f"- the task as built: {config['task_description']}"] if config.get("task_description") else []),
             f"- optimizer: {config.get('optimizer', 'pi2')}, strategy: {config.get('strategy')}, "
             f"coordination: {config.get('coordination_param')}, "
             f"variance {config.get('variance')}, CMA {config.get('cma')}",
             f"- updates completed: {max(run.update - 1, 0)} of {run.n_updates}; wall time {elapsed / 60:.1f} min",
             cost_line,
             f"- coordination dimension r: {run.dims[0]} -> {run.dims[-1]}" if run.dims
             else "- coordination dimension r: no update yet",
             "- DoF dropped by CMU at updates: " + (", ".join(f"r={r} at {u}" for r, u in sorted(drops.items(),
                                                                                          reverse=True)) or "none")]
    if costs.size:
        lines += ["", f"## Noise-free policy before learning and after {costs.size - 1} update(s)", "",
                  "- " + error_line(*(errors or (None, None))), "",
                  markdown_table(("", "before", "after"), before_after_rows((costs[0], costs[-1]), terms, errors))]
    lines += ["", "Files: `rollouts/` (MCAP bag of every rollout), `learned.yaml`, `checkpoint.npz`, "
              "`learning_curve.png`."]
    path = output / "summary.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def plot_curves(curves, path, title, ylabel="cost of the noise-free policy"):
    """Mean and spread of learning curves per label on a log axis (as the paper's Figs. 4 and 5).

    ``curves`` maps a label to an array (reps, updates + 1).  The band is mean +- one standard deviation
    over the repetitions, its lower edge clipped at the smallest cost observed (a log axis cannot show
    zero or negative values; the paper notes the same asymmetry).  NaN (a noise-free rollout that did not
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
