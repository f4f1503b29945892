"""The WAM circle-tracking experiment (Sec. IV-B, Fig. 5): the task, run summaries, and the benchmark.

The task is built from the *initial motion* the DMP reproduces (its noise-free rollout), as in the seed
("from this initial motion ... the best circle fitting the initial trajectory was computed"): the learner
needs only the model file, and sensor noise of the recording does not enter the target.

``dmp-learning bench circle`` runs the seed's comparison -- fixed r = 3, 4, 5, 6, full r = 7 (all PCA
coordination matrices of the demonstration, Sec. III-B) and automatic CMU (Algorithm 1), all with PI2-CMA --
in-process, through the same :class:`~dmp_learning.generator.ReferenceGenerator` (safety gate), simulator
and :class:`~dmp_learning.tasks.circle.CircleTask` costs the nodes use.
"""
from __future__ import annotations

import csv
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .report import Progress, markdown_table, plot_curves, quartiles
from .report import before_after_rows, error_line, fmt_cost    # write_summary's before/after lines

VARIANTS = ("r=3", "r=4", "r=5", "r=6", "r=7", "cmu")
DEMO_RATE = 100.0          # Hz of the DMP grid for learning; the simulator controls at its own rate (1 kHz)
N_BASIS = 30
VARIANCE = 1.0             # initial exploration variance of the circle runs (the seed gives none)


def circle_task(dmp, robot, **kw):
    """The circle task of the DMP's initial motion (noise-free rollout, from rest as the generator sends it to
    the robot), on the DMP's grid."""
    from ..tasks.circle import CircleTask

    y, _, _ = dmp.rollout(from_rest=True)
    return CircleTask.from_demonstration(robot, dmp.times(), y, trim=False, **kw)


def builtin_dmp(robot, rate=DEMO_RATE, n_basis=N_BASIS, seed=0):
    """The DMP of the built-in taught circle (what recording the teach-mode sim and fitting gives)."""
    from ..demonstration import fit_recording
    from ..robot.teach import circle_demonstration

    t, q = circle_demonstration(robot, seed=seed)
    return fit_recording(t, q, n_basis=n_basis, rate=rate, joint_names=list(robot.joint_names),
                         metadata={"robot": robot.name, "source": "built-in teach demonstration"}).dmp


def first_drops(dims):
    """Update index at which r first fell to each lower value: {r: update}."""
    out = {}
    for u in range(1, len(dims)):
        if dims[u] < dims[u - 1]:
            out[int(dims[u])] = u
    return out


def write_summary(output, run, config, elapsed, errors=None, terms=None):
    """``summary.md`` and ``learning_curve.png`` of a finished (or stopped) learning run.

    ``run`` is the :class:`~dmp_learning.run.LearningRun`.  ``errors`` and ``terms`` are optional pairs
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
             f"- strategy: {config.get('strategy')}, coordination: {config.get('coordination_param')}, "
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


# ------------------------------------------------------------------------------------------------ benchmark
@dataclass
class CircleSettings:
    variants: tuple = VARIANTS
    reps: int = 10
    updates: int = 200
    rollouts: int = 10
    seed: int = 0
    variance: float = VARIANCE
    sim_rate: float = 1000.0
    rate: float = DEMO_RATE
    eta: float = None
    jobs: int = None


def run_variant(args):
    """One (variant, rep) run, in-process; returns (variant, rep, costs, dims)."""
    variant, rep, s = args
    from ..generator import ReferenceGenerator
    from ..learning import CMU_ETA, LearnConfig, Learner
    from ..robot.model import load_robot
    from ..robot.simulator import ComputedTorqueSim
    from ..run import LearningRun, SimExecutor
    from ..safety import Limits

    robot = load_robot("wam7")
    dmp = builtin_dmp(robot, rate=s.rate)
    coordination = "cmu" if variant == "cmu" else int(variant.split("=")[1])
    cfg = LearnConfig(strategy="standard", coordination=coordination, variance=s.variance, cma=True,
                      n_updates=s.updates, n_rollouts=s.rollouts, seed=[s.seed, rep],
                      eta=CMU_ETA if s.eta is None else s.eta)
    run = LearningRun(Learner(dmp, cfg), circle_task(dmp, robot), run_id=f"{variant}-{rep}")
    sim = ComputedTorqueSim(robot, rate=s.sim_rate, seed=rep)
    run.drive(SimExecutor(ReferenceGenerator(dmp, Limits.from_robot(robot)), sim))   # the node's loop, in-process
    return variant, rep, np.array(run.noise_free_costs), np.array(run.dims)


def bench(settings, out, echo=print):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(v, rep, settings) for rep in range(settings.reps) for v in settings.variants]
    jobs = settings.jobs or min(len(tasks), os.cpu_count() or 1)
    prog = Progress(len(tasks), "circle")
    results = {}
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for variant, rep, costs, dims in pool.map(run_variant, tasks):
            results[variant, rep] = (costs, dims)
            prog.step(note=f"{variant} rep {rep}")
    prog.close()
    with open(out / "circle.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "rep", "update", "cost", "r"])
        for (variant, rep), (costs, dims) in sorted(results.items()):
            for u, (c, r) in enumerate(zip(costs, dims)):
                w.writerow([variant, rep, u, repr(float(c)), int(r)])
    curves = {v: np.array([results[v, rep][0] for rep in range(settings.reps)]) for v in settings.variants}
    plot_curves(curves, out / "circle.png", f"WAM circle task, {settings.reps} repetitions, PI2-CMA")
    rows = []
    for v in settings.variants:
        med, iqr = quartiles(curves[v])
        drops = ""
        if v == "cmu":
            per_rep = [first_drops(results[v, rep][1]) for rep in range(settings.reps)]
            levels = sorted({r for d in per_rep for r in d}, reverse=True)
            drops = "; ".join(f"r={r}: " + ",".join(str(d[r]) if r in d else "-" for d in per_rep) for r in levels)
        rows.append((v, f"{np.median(curves[v][:, 0]):.4g}", f"{med[-1]:.4g}", f"{iqr[-1]:.3g}", drops or "-"))
    table = markdown_table(("variant", "initial cost", "final median", "final IQR",
                            "CMU: update at which r fell (per rep)"), rows)
    head = (f"WAM circle task ({settings.reps} reps x {settings.updates} updates x {settings.rollouts} rollouts, "
            f"variance {settings.variance:g}, simulator {settings.sim_rate:g} Hz, DMP grid {settings.rate:g} Hz, "
            f"{(time.monotonic() - t0) / 60:.1f} min on {jobs} processes)")
    echo(head + "\n\n" + table)
    (out / "circle.md").write_text(head + "\n\n" + table + "\n")
    return curves
