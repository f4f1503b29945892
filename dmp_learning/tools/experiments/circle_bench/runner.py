"""Running the circle benchmark: one run's learner settings, runs stepped together in one process, and the
pool of processes that runs them all (the paper's runs first)."""
from __future__ import annotations

import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..pool import process_pool
from ..report import Progress
from .files import write_results
from .specification import (VARIANTS, RunGroup, RunResult, _unique, execute_plan, group_label, jobs_of,
                            mismatch_specs, nominal_specs, optimizer_seed, paper_specs, parse_variant, run_seed,
                            sim_seed, sweep_specs, uses_cmu, validate)
from .task import circle_setup, mismatch_friction


def learn_config(spec, s):
    """The learner's settings of one run: its variant's strategy and coordination, the settings' optimiser
    (PI2-CMA unless ``s.optimizer`` says otherwise) and the run's own seed."""
    from ....core.learning import LearnConfig
    from ..optimizers import optimizer_config

    strategy, coordination = parse_variant(spec.variant)
    cfg = LearnConfig(strategy=strategy, n_explore=s.n_explore, coordination=coordination,
                      variance=s.variance_of(spec.variant), cma=True, n_updates=s.updates,
                      n_rollouts=s.rollouts, seed=optimizer_seed(run_seed(s.seed, spec), s.optimizer),
                      eta=s.default_eta if spec.eta is None else spec.eta, off_span=s.off_span)
    return optimizer_config(cfg, s.optimizer)


def run_runs(args):
    """Runs in-process, stepped together: ``args = (specs, CircleSettings)`` -> one :class:`RunResult` per spec.

    The learner, the generator (safety gate), the batch simulator and the task are the nodes' own classes; the
    runs go through :func:`~dmp_learning.runtime.run.drive_together`, the lockstep form of the node's loop, so
    each control step simulates the rollouts of all of them in one batch.  Each run keeps its own simulator
    noise stream (:func:`sim_seed`: per variant and repetition), so its results do not depend on the runs
    beside it and share no noise with other variants' runs (the benchmark's plant measures without noise, so
    the streams draw nothing unless a noisy simulator is used).  The specs must share the plant
    (``mismatch``).  Every update's noise-free outcome gives the cost and the wrist's RMS
    distance (mm) from the task's time-indexed targets (:meth:`CircleTask.tracking_error` of the executed
    path).  A run that stalls (no rollout of an update executed) keeps its curves up to there.
    """
    specs, s = args
    from ....core.learning import Learner
    from ....robot.simulator import ComputedTorqueSim
    from ....runtime.reference import ReferenceGenerator
    from ....runtime.run import LearningRun, SimExecutor, drive_together
    from ....runtime.safety import Limits

    t0 = time.monotonic()
    specs = tuple(specs)
    if len({spec.mismatch for spec in specs}) != 1:
        raise ValueError("runs stepped together must share the plant (all mismatch or none)")
    robot, dmp, task = circle_setup(s.rate)
    runs, rngs, mm, unexecuted = [], [], [], []
    for spec in specs:
        runs.append(LearningRun(Learner(dmp, learn_config(spec, s)), task, run_id=f"{spec.variant}-{spec.rep}"))
        rngs.append(np.random.default_rng(optimizer_seed(sim_seed(s.seed, spec), s.optimizer)))
        mm.append([])
        unexecuted.append(0)
    plant = (dict(payload=s.payload, viscous_friction=mismatch_friction(robot, s.friction_share))
             if specs[0].mismatch else {})
    sim = ComputedTorqueSim(robot, rate=s.sim_rate, **plant)

    def recorder(i):
        def record(rec):
            nf = rec.outcomes[-1]
            mm[i].append(1e3 * float(task.tracking_error(nf.q).rms) if nf.status == "ok" else float("nan"))
            unexecuted[i] += sum(o.status != "ok" for o in rec.outcomes)
        return record

    stalled = drive_together(runs, SimExecutor(ReferenceGenerator(dmp, Limits.from_robot(robot)), sim),
                             [recorder(i) for i in range(len(runs))], rngs=rngs)
    n = s.updates + 1

    def pad(values):
        values = np.asarray(values, dtype=float)
        return np.concatenate([values, np.full(n - values.size, np.nan)])

    seconds = (time.monotonic() - t0) / len(specs)
    return [RunResult(spec, pad(run.noise_free_costs), pad(run.dims), pad(mm[i]), seconds, unexecuted[i],
                      str(stalled[i]) if i in stalled else "") for i, (spec, run) in enumerate(zip(specs, runs))]


def batches(specs, together):
    """``specs`` in consecutive groups of at most ``together`` that share the plant, for :func:`run_runs`."""
    out = []
    for spec in specs:
        if out and len(out[-1]) < together and out[-1][-1].mismatch == spec.mismatch:
            out[-1].append(spec)
        else:
            out.append([spec])
    return [tuple(group) for group in out]


def best_combination(results, s):
    """The variant whose nominal runs end at the lowest median cost, among the CMU variants run (the
    combinations); if none ran, among all variants but r=7."""
    ran = [v for v in s.variants if any(spec.group == RunGroup(v, s.eta_of(v)) for spec in results)]
    pool = [v for v in ran if uses_cmu(v)] or [v for v in ran if v != "r=7"] or ran
    finals = {}
    for v in pool:
        group = RunGroup(v, s.eta_of(v))
        c = np.array([r.costs[-1] for spec, r in results.items() if spec.group == group], dtype=float)
        finals[v] = np.nanmedian(c) if np.isfinite(c).any() else np.inf
    return min(pool, key=lambda v: finals[v]) if pool else None


def _note(spec, default_eta):
    return f"{group_label(spec.group, default_eta)} rep {spec.rep}"


def execute(s, progress_stream=None, echo=print, on_paper_done=None):
    """Run every run of the settings on ``s.jobs`` processes; returns ({RunSpec: RunResult}, processes, the wall
    time in s until the paper's runs were all in (NaN if none ran)).

    The paper's runs (:func:`paper_specs`) are queued first, then the other nominal runs, the eta sweep and the
    mismatched plant's runs; ``best`` in the mismatch variants is resolved as soon as the nominal runs are in.
    One progress line per finished run.  ``on_paper_done(results, seconds)`` is called once the paper's runs
    are in, with those results only.
    """
    validate(s)
    nominal = nominal_specs(s)
    queued = _unique(nominal + sweep_specs(s) + mismatch_specs(s))
    pending_best = s.mismatch and "best" in s.mismatch_variants
    total = len(execute_plan(s))
    later = total - len(queued)               # the best variant's runs (an estimate until it is known)
    jobs = jobs_of(s)
    echo(f"circle: {total} runs ({len(nominal)} nominal, {len(_unique(nominal + sweep_specs(s))) - len(nominal)} "
         f"more for the eta sweep, {len(mismatch_specs(s)) + later} on the mismatched plant) of {s.updates} "
         f"updates x {s.rollouts} rollouts at {s.sim_rate:g} Hz on {jobs} processes, {s.together} run(s) at a "
         f"time in each")
    prog = Progress(total, "circle", stream=progress_stream, unit="runs")
    results = {}
    pool = process_pool(jobs)

    def submit(specs):
        return {pool.submit(run_runs, (batch, s)): batch for batch in batches(specs, s.together)}

    paper, paper_seconds = paper_specs(s), float("nan")
    try:
        futures = submit(queued)
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for f in done:
                futures.pop(f)
                for res in f.result():
                    results[res.spec] = res
                    prog.step(note=_note(res.spec, s.default_eta))
            if paper and np.isnan(paper_seconds) and all(spec in results for spec in paper):
                paper_seconds = time.monotonic() - prog.start
                echo(f"circle: the paper's protocol ({len(paper)} runs) took {paper_seconds / 60:.1f} min")
                if on_paper_done is not None:
                    on_paper_done({spec: results[spec] for spec in paper}, paper_seconds)
            if pending_best and all(spec in results for spec in nominal):
                pending_best = False
                best = best_combination(results, s)
                running = {spec for batch in futures.values() for spec in batch}
                extra = [sp for sp in mismatch_specs(s, best) if sp not in results and sp not in running]
                prog.total = prog.done + len(running) + len(extra)
                futures.update(submit(extra))
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        prog.close()
    pool.shutdown()
    return results, jobs, paper_seconds


def bench(settings, out, echo=print, progress_stream=None):
    """Run the benchmark of ``settings`` and write its files into ``out``; returns {RunSpec: RunResult}.

    When the settings hold more than the paper's runs, the paper's runs alone are written into ``out/fig5``
    as soon as they are in (their own tables, pictures and wall time), and everything into ``out`` at the end.
    """
    t0 = time.monotonic()
    paper_only = replace(settings, variants=tuple(v for v in settings.variants if v in VARIANTS), eta_sweep=(),
                         mismatch=False)
    extra = len(paper_specs(settings)) < len(execute_plan(settings))

    def paper_done(results, seconds):
        if extra:
            write_results(results, paper_only, Path(out) / "fig5", seconds, jobs_of(settings), lambda *_: None)

    results, jobs, paper_seconds = execute(settings, progress_stream, echo, on_paper_done=paper_done)
    write_results(results, settings, out, time.monotonic() - t0, jobs, echo, paper_seconds=paper_seconds)
    return results
