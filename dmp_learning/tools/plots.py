"""Figures and the Markdown report of ``dmp-learning analyse`` and ``compare`` (matplotlib, Agg backend).

Every figure is 800 x 500 pixels (8 x 5 in at 100 dpi) unless it needs a grid of panels (per joint: 1000 x
700).  The report's numbers are computed from the bag's records, never typed in.

The report shows the noise-free policy before and after learning: its cost, the cost's split into the task's
terms and the tool's distances from the target (mm), all as the task logged them with the rollouts (so any
task is reported the same way, nothing is scored again).  For the circle task (Sec. IV-B) it also draws the
wrist paths against the fitted circle.  A figure that cannot be drawn (nothing executed, no update finished,
a model or demonstration that is not there) is listed in the report with the reason instead.
"""
from __future__ import annotations

import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..bags.runs import (before_after, has_trajectory, load_run, noise_free, rollout_statuses, rollouts_of,
                         trajectory)
from ..runtime.summary import before_after_rows, fmt_cost, markdown_table

SIZE = (8.0, 5.0)
GRID = (10.0, 7.0)
DPI = 100


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


class MissingData(ValueError):
    """A figure cannot be drawn from what the bag holds; the message says what is missing."""


def _log_scale(ax, *arrays):
    """A log y axis when every finite value is positive (and there is one), else linear."""
    values = np.concatenate([np.ravel(np.asarray(a, dtype=float)) for a in arrays] or [np.zeros(0)])
    values = values[np.isfinite(values)]
    if values.size and values.min() > 0:
        ax.set_yscale("log")


def _executed(record):
    """An executed rollout whose record holds its trajectory (``rollout_record`` may have left it out)."""
    return record is not None and record.status == "ok" and has_trajectory(record)


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return Path(path)


def learning_curve(run, path, label=None):
    """Cost of the noise-free policy per update and the spread of the update's rollouts (log scale)."""
    cost = np.asarray(run.cost, dtype=float)
    if not np.isfinite(cost).any():
        raise MissingData("the noise-free policy never executed (no finite cost)" if cost.size
                          else "no update finished")
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    rc = [c[np.isfinite(c)] for c in run.rollout_costs]
    have = [i for i, c in enumerate(rc) if c.size]
    if have:
        lo = [np.min(rc[i]) for i in have]
        hi = [np.max(rc[i]) for i in have]
        q1 = [np.percentile(rc[i], 25) for i in have]
        q3 = [np.percentile(rc[i], 75) for i in have]
        x = run.update[have]
        ax.fill_between(x, lo, hi, alpha=0.15, color="C0", label="rollouts: min-max")
        ax.fill_between(x, q1, q3, alpha=0.3, color="C0", label="rollouts: interquartile")
    ax.plot(run.update, cost, color="C0", lw=1.8, marker="o" if np.isfinite(cost).sum() == 1 else None,
            label=label or "noise-free policy")
    gaps = run.update[~np.isfinite(cost)]
    for u in gaps:
        ax.axvline(u, color="C3", lw=0.8, alpha=0.5)
    if gaps.size:
        ax.plot([], [], color="C3", lw=0.8, alpha=0.5, label="noise-free policy not executed")
    _log_scale(ax, cost, *(rc[i] for i in have))
    ax.set(xlabel="update", ylabel="cost", title="Learning curve")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def exploration_samples(run, path, updates, joint=1, n_samples=5):
    """Joint position variation of exploration rollouts against the initial motion (as the paper's Fig. 3)."""
    base = noise_free(run, int(run.update[0]))["record"]
    if not _executed(base):
        raise MissingData(f"the initial policy's noise-free rollout (update {int(run.update[0])}) did not execute")
    base_t, base_q = trajectory(base)
    picked, unrecorded = {}, 0
    for u in updates:
        if u in run.update:
            explorations = [r for r in rollouts_of(run, u) if r.status == "ok" and int(r.n_steps) > 0
                            and np.any(r.noise)]
            rolls = [r for r in explorations if has_trajectory(r) and int(r.n_steps) == base_q.shape[0]][:n_samples]
            unrecorded += sum(not has_trajectory(r) for r in explorations)
            if rolls:
                picked[u] = rolls
    if not picked and unrecorded:
        raise MissingData(f"the exploration rollouts of update(s) {', '.join(map(str, updates))} were recorded "
                          f"without their trajectories (rollout_record: noise_free)")
    if not picked:
        raise MissingData(f"no exploration rollout of update(s) {', '.join(map(str, updates))} executed")
    plt = _plt()
    names = run.config.get("joint_names") or [f"joint {j + 1}" for j in range(base_q.shape[1])]
    joint = min(joint, base_q.shape[1] - 1)
    fig, axes = plt.subplots(1, len(picked), figsize=SIZE, sharey=True, squeeze=False)
    for ax, (u, rolls) in zip(axes[0], picked.items()):
        for r in rolls:
            t, q = trajectory(r)
            ax.plot(t, q[:, joint] - base_q[:, joint], lw=0.9)
        ax.set(title=f"update {u}", xlabel="t (s)")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"{names[joint]} - initial motion (rad)")
    fig.suptitle("Exploration samples")
    return _save(fig, path)


def wrist_paths(run, path, robot, dmp, demo_q=None):
    """Demonstrated, initial and final wrist paths against the fitted circle of ``dmp``'s task, in 3-D.

    Only for the circle task (Sec. IV-B): the circle is fitted to ``dmp``'s initial motion as the learner's
    task is.  Returns {path: (RMS, max distance to the circle in m)} of the paths that executed.
    """
    from ..robot.model import forward_kinematics
    from .experiments.circle_bench import circle_task

    paths = {}
    if demo_q is not None:
        paths["demonstrated"] = forward_kinematics(robot, demo_q)
    first, last = before_after(run)
    if _executed(first["record"]):
        paths["initial"] = forward_kinematics(robot, trajectory(first["record"])[1])
    if _executed(last["record"]) and last["update"] != first["update"]:
        paths[f"final (update {last['update']})"] = forward_kinematics(robot, trajectory(last["record"])[1])
    if not any(name != "demonstrated" for name in paths):
        raise MissingData("neither the first nor the last update's noise-free rollout executed")
    plt = _plt()
    task = circle_task(dmp, robot)
    fig = plt.figure(figsize=SIZE)
    ax = fig.add_subplot(projection="3d")
    circle = task.circle
    pts = circle.point(np.linspace(0, 2 * np.pi, 200))
    ax.plot(*pts.T, "k--", lw=1.0, label=f"fitted circle (r = {100 * circle.radius:.1f} cm)")
    for name, p in paths.items():
        ax.plot(*p.T, lw=1.2, label=name)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="Wrist path")
    ax.legend(fontsize=8)
    errors = {name: task.circle.distance(p) for name, p in paths.items()}
    _save(fig, path)
    return {name: (float(np.sqrt(np.mean(e**2))), float(np.max(e))) for name, e in errors.items()}


def dmp_fit(demo_t, demo_q, dmp, path):
    """The demonstration and its DMP reproduction, per joint."""
    plt = _plt()
    d = dmp.n_dof
    cols = 2 if d > 1 else 1
    rows = int(np.ceil(d / cols))
    fig, axes = plt.subplots(rows, cols, figsize=GRID, sharex=True, squeeze=False)
    y, _, _ = dmp.rollout()
    for j in range(rows * cols):
        ax = axes[j // cols][j % cols]
        if j >= d:
            ax.axis("off")
            continue
        ax.plot(demo_t, demo_q[:, j], lw=2.0, alpha=0.5, label="demonstration")
        ax.plot(dmp.times(), y[:, j], lw=1.0, label="DMP")
        ax.set_title(dmp.joint_names[j], fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"DMP fit ({dmp.n_basis} kernels per joint)")
    return _save(fig, path)


def coordination(run, path):
    """K_co's columns at the first and last update and r across updates."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=SIZE, gridspec_kw={"width_ratios": [1, 1, 1.3]})
    names = run.config.get("joint_names") or [str(j + 1) for j in range(run.k_co[0].shape[0])]
    for ax, i, title in ((axes[0], 0, "K_co after update 1"), (axes[1], -1, "K_co at the end")):
        k = run.k_co[i]
        im = ax.imshow(k, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
        ax.set(title=title, xlabel="column", yticks=range(len(names)))
        ax.set_yticklabels(names, fontsize=7)
        ax.set_xticks(range(k.shape[1]))
    fig.colorbar(im, ax=axes[:2], shrink=0.8)
    axes[2].step(run.update, run.r_policy, where="post")
    axes[2].set(title="coordination dimension r", xlabel="updates done", ylabel="r")
    axes[2].yaxis.get_major_locator().set_params(integer=True)
    axes[2].grid(True, alpha=0.3)
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return Path(path)


def covariance(run, path):
    """Mean and range of the exploration variances over updates (log scale)."""
    if not run.update.size:
        raise MissingData("no update finished")
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    with np.errstate(invalid="ignore"):
        mean = [np.mean(c) if np.size(c) else np.nan for c in run.covariance]
        lo = [np.min(c) if np.size(c) else np.nan for c in run.covariance]
        hi = [np.max(c) if np.size(c) else np.nan for c in run.covariance]
    done = run.update + 1                            # record u holds the covariance after update u + 1
    ax.fill_between(done, lo, hi, alpha=0.25, label="min-max over parameters")
    ax.plot(done, mean, label="mean variance")
    _log_scale(ax, lo, hi)
    ax.set(xlabel="updates done", ylabel="exploration variance", title="Exploration covariance (diagonal)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def _status_table(statuses):
    rows = sorted(statuses.items(), key=lambda kv: -kv[1])
    return markdown_table(("status", "why", "rollouts"),
                          [(s, (d or "-").replace("|", "/"), str(n)) for (s, d), n in rows])


def analyse(path, out, demo=None):
    """All figures and ``report.md`` of one run into ``out``; returns the report's text and the figures.

    A run that has not finished an update, or whose rollouts never executed, still gets a report: it says
    what is missing and why (the rollouts' statuses and reasons).
    """
    run = load_run(path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    head = [f"# Learning run: {path}", ""]
    if not run.update.size:
        return _write_report(out, head + _no_update_lines(run), {}, ["every figure: no update finished"],
                             run.warnings)
    drawn = _Drawn()
    drawn.attempt("learning curve", learning_curve, run, out / "learning_curve.png")
    last = int(run.update[-1])
    drawn.attempt("exploration samples", exploration_samples, run, out / "exploration.png",
                  sorted({int(run.update[0]), last // 2, max(last - 1, 0)}))
    demo_t, demo_q = _demonstration(Path(demo) if demo else Path(path) / "demonstration", run.config, drawn)
    dmp = _model(run.config)
    tracking = []
    if run.config.get("task") == "circle":       # only the circle task is scored against a fitted circle
        dmp, tracking = _circle_tracking(run, out, dmp, demo_q, drawn)
    if dmp is not None and demo_q is not None:
        drawn.figures["DMP fit"] = dmp_fit(demo_t - demo_t[0], demo_q, dmp, out / "dmp_fit.png")
    if len(set(run.r)) > 1 or run.config.get("coordination") == "cmu":
        drawn.figures["coordination"] = coordination(run, out / "coordination.png")
    drawn.attempt("exploration covariance", covariance, run, out / "covariance.png")
    lines = (head + [markdown_table(("quantity", "value"), _summary_rows(run)), ""] + _before_after_lines(run)
             + tracking)
    return _write_report(out, lines, drawn.figures, drawn.missing, run.warnings)


class _Drawn:
    """The figures of a report drawn so far (name -> file) and those that could not be, with why."""

    def __init__(self):
        self.figures, self.missing = {}, []

    def attempt(self, name, draw, *args):
        """``draw(*args)`` as figure ``name``, or the reason it cannot be drawn (:class:`MissingData`)."""
        try:
            self.figures[name] = draw(*args)
        except MissingData as exc:
            self.missing.append(f"{name}: {exc}")


def _no_update_lines(run):
    """The report of a run without an update record: what the bag holds, and the rollouts' statuses."""
    lines = [f"No update finished: the bag holds the run configuration but no update record "
             f"({run.logged_rollouts} rollout(s) logged).", ""]
    if run.logged_rollouts:
        lines += ["Rollouts logged so far:", "", _status_table(rollout_statuses(run)), ""]
    return lines


def _demonstration(demo_bag, config, drawn):
    """``(t, q)`` of the demonstration bag in the run's joint order; ``(None, None)`` if there is none or it cannot
    be read (then noted as the reason the DMP fit is not drawn)."""
    from ..bags.reader import Bag, joint_states

    if not demo_bag.exists():
        return None, None
    try:
        demo_t, _, demo_q, _, _ = joint_states(Bag(demo_bag), joints=config.get("joint_names"))
    except ValueError as exc:
        drawn.missing.append(f"DMP fit: the demonstration {demo_bag} cannot be read ({exc})")
        return None, None
    return demo_t, demo_q


def _model(config):
    """The run's initial model (its ``model`` file), or None if the file is not there."""
    from ..core.dmp import Dmp

    return Dmp.load(config["model"]) if config.get("model") and Path(config["model"]).is_file() else None


def _circle_tracking(run, out, dmp, demo_q, drawn):
    """The wrist paths against the fitted circle: ``(dmp, lines)``, the model in the robot's joint order (that
    of the logged rollouts) and the report's tracking table (none if the figure cannot be drawn)."""
    c = run.config
    if dmp is None:
        drawn.missing.append(f"wrist paths: the model file {c.get('model')!r} is not there")
        return dmp, []
    from ..robot.model import load_robot_for_model
    try:
        robot = load_robot_for_model(c.get("robot", "wam7"), dmp.joint_names)
        dmp = dmp.reordered(robot.joint_names)       # the learner's order, that of the logged rollouts
        errs = wrist_paths(run, out / "wrist_paths.png", robot, dmp, demo_q)
    except MissingData as exc:
        drawn.missing.append(f"wrist paths: {exc}")
        return dmp, []
    drawn.figures["wrist paths"] = out / "wrist_paths.png"
    return dmp, ["## Tracking of the circle", "",
                 markdown_table(("path", "RMS distance to the circle (mm)", "max (mm)"),
                                [(n, f"{1e3 * r:.2f}", f"{1e3 * m:.2f}") for n, (r, m) in errs.items()]),
                 ""]


def _summary_rows(run):
    """The report's table of the run: settings, costs, coordination dimension, rollouts."""
    c = run.config
    finite = np.isfinite(run.cost)
    best = (f"{run.cost[int(np.nanargmin(run.cost))]:.4g} (update {int(run.update[int(np.nanargmin(run.cost))])})"
            if finite.any() else "not executed")
    return [("updates", str(run.n_updates)), ("task", str(c.get("task"))), ("strategy", str(c.get("strategy"))),
            ("coordination", str(c.get("coordination_param", c.get("coordination")))),
            ("initial cost", fmt_cost(run.cost[0])), ("final cost", fmt_cost(run.cost[-1])),
            ("best cost", best),
            ("r", f"{int(run.r_policy[0])} -> {int(run.r_policy[-1])}"),
            ("DoF dropped (update: new r)", ", ".join(f"{u}: {r}" for u, r in run.drops) or "none"),
            ("exploration rollouts", str(sum(len(x) for x in run.rollout_costs)))]


def _before_after_lines(run):
    """The report's noise-free policy before and after learning, with notes, and why nothing was learned if so."""
    first, final = before_after(run)
    rows = before_after_rows((first["cost"], final["cost"]), (first["terms"], final["terms"]),
                             (first["errors"], final["errors"]))
    notes = list(dict.fromkeys(f"The noise-free rollout of update {e['update']} {_what(e)}."
                               for e in (first, final) if e["status"] != "ok"))
    if any(e["status"] == "ok" and not (e["terms"] or e["errors"]) for e in (first, final)):
        notes.append("Cost terms and distances are shown where the task logged them with the rollouts (bags "
                     "written before they were logged have none).")
    ba = ["## Noise-free policy before and after learning", "",
          markdown_table(("", f"initial policy (update {first['update']})",
                          f"after {final['update']} update(s)"), rows), ""] + [f"- {n}" for n in notes]
    if notes:
        ba.append("")
    if not np.isfinite(run.cost).any():
        ba += ["## Why nothing was learned", "", "No noise-free rollout executed. The run's rollouts:", "",
               _status_table(rollout_statuses(run)), ""]
    return ba


def _what(entry):
    if entry["status"] == "not logged":
        return "is not in the bag"
    return f"was {entry['status']}" + (f" ({entry['detail']})" if entry["detail"] else "")


def _write_report(out, lines, figures, missing, warnings):
    lines = list(lines)
    if figures:
        lines += ["## Figures", ""] + [f"![{name}]({Path(p).name})" for name, p in figures.items()]
    if missing:
        lines += ["", "Not drawn:", ""] + [f"- {m}" for m in missing]
    if warnings:
        lines += ["", "Warnings: " + "; ".join(warnings)]
    text = "\n".join(lines) + "\n"
    (out / "report.md").write_text(text)
    return text, figures


def compare(paths, labels, out):
    """Learning curves of several runs on one plot (median and spread per label) and a table of final costs.

    A run without any update is listed without a curve; NaN (a noise-free rollout that did not execute) is
    left out of the median and the spread of its update.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = labels or [Path(p).name for p in paths]
    if len(labels) != len(paths):
        raise ValueError(f"--labels must name each of the {len(paths)} runs, got {len(labels)} labels")
    groups = {}
    for p, lab in zip(paths, labels):
        groups.setdefault(lab, []).append(np.asarray(load_run(p).cost, dtype=float))
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    rows, plotted = [], []
    for lab, curves in groups.items():
        have = [c for c in curves if c.size]
        if not have:
            rows.append((lab, str(len(curves)), "no update", "no update", "-"))
            continue
        n = min(len(c) for c in have)
        arr = np.array([c[:n] for c in have])
        with np.errstate(invalid="ignore"), _quiet():
            med = np.nanmedian(arr, axis=0)
            first = np.nanmedian(arr[:, 0])
            q1, fmed, q3 = np.nanpercentile(arr[:, -1], [25, 50, 75])
        x = np.arange(n)
        if np.isfinite(arr).any():
            (line,) = ax.plot(x, med, marker="o" if n == 1 else None, label=f"{lab} (n = {len(have)})")
            if len(have) > 1:
                with _quiet():
                    ax.fill_between(x, np.nanmin(arr, axis=0), np.nanmax(arr, axis=0), color=line.get_color(),
                                    alpha=0.2)
            plotted.append(arr)
        iqr = q3 - q1
        rows.append((lab, str(len(curves)), fmt_cost(first), fmt_cost(fmed),
                     f"{iqr:.3g}" if np.isfinite(iqr) else "-"))
    if plotted:
        _log_scale(ax, *plotted)
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no finite cost in any run", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="update", ylabel="cost of the noise-free policy", title="Comparison")
    ax.grid(True, which="both", alpha=0.3)
    _save(fig, out / "compare.png")
    table = markdown_table(("run", "repetitions", "initial cost", "final median", "final IQR"), rows)
    (out / "compare.md").write_text(table + "\n")
    return table


@contextmanager
def _quiet():
    """Silence numpy's warnings about all-NaN slices (they give NaN, which the callers show as missing)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield
