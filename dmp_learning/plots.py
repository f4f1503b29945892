"""Figures and the Markdown report of ``dmp-learning analyse`` and ``compare`` (matplotlib, Agg backend).

Every figure is 800 x 500 pixels (8 x 5 in at 100 dpi) unless it needs a grid of panels (per joint: 1000 x
700).  The report's numbers are computed from the bag's records, never typed in.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .analysis import load_run, rollouts_of, trajectory
from .experiments.report import markdown_table, quartiles

SIZE = (8.0, 5.0)
GRID = (10.0, 7.0)
DPI = 100


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return Path(path)


def learning_curve(run, path, label=None):
    """Cost of the noise-free policy per update and the spread of the update's rollouts (log scale)."""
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
    ax.plot(run.update, run.cost, color="C0", lw=1.8, label=label or "noise-free policy")
    ax.set_yscale("log")
    ax.set(xlabel="update", ylabel="cost", title="Learning curve")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def exploration_samples(run, path, updates, joint=1, n_samples=5):
    """Joint position variation of exploration rollouts against the initial motion (as the seed's Fig. 3)."""
    plt = _plt()
    base_t, base_q = trajectory(rollouts_of(run, 0)[-1])          # the noise-free policy of update 0
    names = run.config.get("joint_names") or [f"joint {j + 1}" for j in range(base_q.shape[1])]
    fig, axes = plt.subplots(1, len(updates), figsize=SIZE, sharey=True, squeeze=False)
    for ax, u in zip(axes[0], updates):
        rolls = [r for r in rollouts_of(run, u) if r.status == "ok" and np.any(r.noise)][:n_samples]
        for r in rolls:
            t, q = trajectory(r)
            ax.plot(t, q[:, joint] - base_q[:, joint], lw=0.9)
        ax.set(title=f"update {u}", xlabel="t (s)")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"{names[joint]} - initial motion (rad)")
    fig.suptitle("Exploration samples")
    return _save(fig, path)


def wrist_paths(run, path, robot, dmp, demo_q=None):
    """Demonstrated, initial and final wrist paths against the fitted circle of ``dmp``'s task, in 3-D."""
    from .experiments.circle import circle_task
    from .robot.model import forward_kinematics

    plt = _plt()
    task = circle_task(dmp, robot)
    fig = plt.figure(figsize=SIZE)
    ax = fig.add_subplot(projection="3d")
    circle = task.circle
    pts = circle.point(np.linspace(0, 2 * np.pi, 200))
    ax.plot(*pts.T, "k--", lw=1.0, label=f"fitted circle (r = {100 * circle.radius:.1f} cm)")
    paths = {}
    if demo_q is not None:
        paths["demonstrated"] = forward_kinematics(robot, demo_q)
    paths["initial"] = forward_kinematics(robot, trajectory(rollouts_of(run, 0)[-1])[1])
    last = int(run.update[-1])
    paths[f"final (update {last})"] = forward_kinematics(robot, trajectory(rollouts_of(run, last)[-1])[1])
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
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    mean = [np.mean(c) for c in run.covariance]
    lo = [np.min(c) for c in run.covariance]
    hi = [np.max(c) for c in run.covariance]
    done = run.update + 1                            # record u holds the covariance after update u + 1
    ax.fill_between(done, lo, hi, alpha=0.25, label="min-max over parameters")
    ax.plot(done, mean, label="mean variance")
    ax.set_yscale("log")
    ax.set(xlabel="updates done", ylabel="exploration variance", title="Exploration covariance (diagonal)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return _save(fig, path)


def analyse(path, out, demo=None):
    """All figures and ``report.md`` of one run into ``out``; returns the report's text."""
    from .bags.reader import Bag, joint_states
    from .dmp import Dmp
    from .robot.model import load_robot

    run = load_run(path)
    if not np.isfinite(run.cost).any():
        raise ValueError(f"{path}: the noise-free policy never executed, there is no learning curve to analyse")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    c = run.config
    figures = {"learning curve": learning_curve(run, out / "learning_curve.png")}
    last = int(run.update[-1])
    figures["exploration samples"] = exploration_samples(run, out / "exploration.png",
                                                         sorted({0, last // 2, max(last - 1, 0)}))
    demo_bag = Path(demo) if demo else Path(path) / "demonstration"
    demo_q = demo_t = None
    if demo_bag.exists():
        demo_t, _, demo_q, _, _ = joint_states(Bag(demo_bag), joints=c.get("joint_names"))
    dmp = Dmp.load(c["model"]) if c.get("model") and Path(c["model"]).is_file() else None
    lines = [f"# Learning run: {path}", ""]
    if dmp is not None and c.get("task") == "circle":
        robot = load_robot(c.get("robot", "wam7"))
        errs = wrist_paths(run, out / "wrist_paths.png", robot, dmp, demo_q)
        figures["wrist paths"] = out / "wrist_paths.png"
        lines += ["## Tracking of the circle", "",
                  markdown_table(("path", "RMS distance to the circle (mm)", "max (mm)"),
                                 [(n, f"{1e3 * r:.2f}", f"{1e3 * m:.2f}") for n, (r, m) in errs.items()]), ""]
    if dmp is not None and demo_q is not None:
        figures["DMP fit"] = dmp_fit(demo_t - demo_t[0], demo_q, dmp, out / "dmp_fit.png")
    if len(set(run.r)) > 1 or c.get("coordination") == "cmu":
        figures["coordination"] = coordination(run, out / "coordination.png")
    figures["exploration covariance"] = covariance(run, out / "covariance.png")
    best = int(np.nanargmin(run.cost))
    summary = [("updates", str(run.n_updates)), ("strategy", str(c.get("strategy"))),
               ("coordination", str(c.get("coordination_param", c.get("coordination")))),
               ("initial cost", f"{run.cost[0]:.4g}"), ("final cost", f"{run.cost[-1]:.4g}"),
               ("best cost", f"{run.cost[best]:.4g} (update {int(run.update[best])})"),
               ("r", f"{int(run.r_policy[0])} -> {int(run.r_policy[-1])}"),
               ("DoF dropped (update: new r)", ", ".join(f"{u}: {r}" for u, r in run.drops) or "none"),
               ("exploration rollouts", str(sum(len(x) for x in run.rollout_costs)))]
    lines = lines[:2] + [markdown_table(("quantity", "value"), summary), ""] + lines[2:]
    lines += ["## Figures", ""] + [f"![{name}]({Path(p).name})" for name, p in figures.items()]
    if run.warnings:
        lines += ["", "Warnings: " + "; ".join(run.warnings)]
    text = "\n".join(lines) + "\n"
    (out / "report.md").write_text(text)
    return text, figures


def compare(paths, labels, out):
    """Learning curves of several runs on one plot (median and spread per label) and a table of final costs."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = labels or [Path(p).name for p in paths]
    if len(labels) != len(paths):
        raise ValueError(f"--labels must name each of the {len(paths)} runs, got {len(labels)} labels")
    groups = {}
    for p, lab in zip(paths, labels):
        groups.setdefault(lab, []).append(load_run(p).cost)
    plt = _plt()
    fig, ax = plt.subplots(figsize=SIZE)
    rows = []
    for lab, curves in groups.items():
        n = min(len(c) for c in curves)
        arr = np.array([c[:n] for c in curves])
        med, _ = quartiles(arr)
        x = np.arange(n)
        (line,) = ax.plot(x, med, label=f"{lab} (n = {len(curves)})")
        if len(curves) > 1:
            ax.fill_between(x, arr.min(axis=0), arr.max(axis=0), color=line.get_color(), alpha=0.2)
        fmed, fiqr = quartiles(arr[:, -1])
        rows.append((lab, str(len(curves)), f"{np.median(arr[:, 0]):.4g}", f"{fmed:.4g}", f"{fiqr:.3g}"))
    ax.set_yscale("log")
    ax.set(xlabel="update", ylabel="cost of the noise-free policy", title="Comparison")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    _save(fig, out / "compare.png")
    table = markdown_table(("run", "repetitions", "initial cost", "final median", "final IQR"), rows)
    (out / "compare.md").write_text(table + "\n")
    return table
