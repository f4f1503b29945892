"""The WAM circle-tracking experiment (Sec. IV-B, Fig. 5): the task, run summaries, and the benchmark.

The task is built from the *initial motion* the DMP reproduces (its noise-free rollout), as in the paper
("from this initial motion ... the best circle fitting the initial trajectory was computed"): the learner
needs only the model file, and sensor noise of the recording does not enter the target.

``dmp-learning bench circle`` runs the paper's comparison -- fixed r = 3, 4, 5, 6, full r = 7 (all PCA
coordination matrices of the demonstration, Sec. III-B) and automatic CMU (Algorithm 1), all with PI2-CMA --
in-process, through the same :class:`~dmp_learning.runtime.reference.ReferenceGenerator` (safety gate), simulator
and :class:`~dmp_learning.tasks.circle.CircleTask` costs the nodes use, at the WAM's 500 Hz control rate, on
a pool of processes.  Beyond the paper it also runs (``--full``, or each alone): CMU combined with dual-layer
exploration and with relevant directions (``cmu+dual``, ``cmu+relevant``), a plant the controller does not
know (``--mismatch``: a payload at the wrist and viscous friction) and a sweep of CMU's threshold eta
(``--eta-sweep``).  :func:`write_results` turns the runs into ``circle.csv`` (every run's curves),
``circle_stats.csv`` (median and quartiles per update), pictures and ``circle.md``: every cost beside the
wrist's RMS distance from the circle targets in mm, tests of the paper's claims with one value per run (Holm's
adjustment over the claims), and CMU's cost changes after each DoF drop.
"""
from __future__ import annotations

import csv
import math
import os
import time
import warnings
import zlib
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ...runtime.summary import markdown_table, plot_curves
from .pool import process_pool
from .report import (Progress, curve_stats, first_reaching, format_p, holm, mann_whitney, plot_lines, sign_test,
                     signed_rank)

VARIANTS = ("r=3", "r=4", "r=5", "r=6", "r=7", "cmu")
DEMO_RATE = 100.0          # Hz of the DMP grid for learning; the simulator controls at its own rate
N_BASIS = 30
VARIANCE = 1.0             # initial exploration variance of the circle runs (the paper gives none)


def circle_task(dmp, robot, **kw):
    """The circle task of the DMP's initial motion (noise-free rollout, from rest as the generator sends it to
    the robot), on the DMP's grid."""
    from ...tasks.circle import CircleTask

    y, _, _ = dmp.rollout(from_rest=True)
    return CircleTask.from_demonstration(robot, dmp.times(), y, trim=False, **kw)


def builtin_dmp(robot, rate=DEMO_RATE, n_basis=N_BASIS, seed=0):
    """The DMP of the built-in taught circle (what recording the teach-mode sim and fitting gives)."""
    from ...core.demonstration import fit_recording
    from ...robot.teach import circle_demonstration

    t, q = circle_demonstration(robot, seed=seed)
    return fit_recording(t, q, n_basis=n_basis, rate=rate, joint_names=list(robot.joint_names),
                         metadata={"robot": robot.name, "source": "built-in teach demonstration"}).dmp


# ------------------------------------------------------------------------------------------------ benchmark
#: The combinations the paper leaves for future work: CMU with the other two exploration strategies (Sec. II).
COMBINATIONS = ("cmu+dual", "cmu+relevant")
ALL_VARIANTS = VARIANTS + COMBINATIONS
#: Control rate (Hz) of the benchmark: the WAM's own control loop runs at 500 Hz.
SIM_RATE = 500.0
#: CMU thresholds of the eta sweep (``--eta-sweep`` without values).
ETA_GRID = (5.0, 10.0, 20.0, 40.0, 80.0)
#: Unmodelled payload (kg) at the wrist of the mismatched plant (``--mismatch``).
MISMATCH_PAYLOAD = 1.5
#: Viscous friction of the mismatched plant per joint, as a share of the joint's continuous torque limit per
#: rad/s (s/rad); see :func:`mismatch_friction`.
FRICTION_SHARE = 0.01
#: Variants run on the mismatched plant: full r = 7 with standard exploration, and the best CMU combination.
MISMATCH_VARIANTS = ("r=7", "best")
#: Runs stepped together in one process (:func:`run_runs`): their rollouts form one simulator batch, so each
#: control step costs fewer Python operations per rollout; two are most of the gain (docs/results.md).
TOGETHER = 2
#: Relevant directions / second-layer kernels per DoF of the combinations (the paper's value for Sec. IV-A).
N_EXPLORE = 5
ALPHA = 0.05
#: The paper's optimiser for this task; ``--optimizer`` names another of optimizers.OPTIMIZERS.
OPTIMIZER = "pi2-cma"


def mismatch_friction(robot, share=FRICTION_SHARE):
    """Viscous friction (N m s/rad) of the mismatched plant: ``share * tau_max`` per joint.

    The reference (``wam7.md``) gives no friction figures for the WAM, so the value is chosen, not measured.
    Its joints are backdrivable cable drives (no harmonic gears), so friction is a small share of what the
    motors deliver; 1 % of each joint's continuous torque per rad/s gives (0.63, 0.84, 0.50, 0.27, 0.069, 0.069,
    0.014) N m s/rad, i.e. 0.34, 0.29 and 0.12 N m on J1, J2 and J4 at the circle's peak speeds of 0.54, 0.35 and
    0.45 rad/s (wam7.md, Sec. 5): a fifth of J1's peak torque on the circle (1.7 N m) and 1-3 % of J2's and J4's
    (21.7 and 4.5 N m, mostly gravity), while the payload's weight adds 8.7 and 3.5 N m there.  Scaling
    with the torque limit gives the wrist's small motors (0.356 N m continuous against 1.49 N m) a
    proportionally small friction, as their smaller gearing and bearings have.  The friction term stays far
    inside the integrator's stability limit at 500 Hz (``h lambda`` below 0.1).
    """
    return float(share) * np.asarray(robot.tau_max, dtype=float)


def parse_variant(name):
    """``(strategy, coordination)`` of a variant name: ``r=<k>`` or ``cmu``, optionally ``+dual``/``+relevant``.

    ``r=4`` is standard exploration on a PCA coordination matrix of rank 4 (Sec. III-B), ``cmu`` standard
    exploration with CMU (Algorithm 1), ``cmu+dual`` CMU with dual-layer exploration (Eq. 5), ``cmu+relevant``
    CMU with relevant directions (Eq. 4).
    """
    from ...core.exploration import STRATEGIES

    text = str(name).strip()
    coord, plus, strategy = text.partition("+")
    strategy = strategy if plus else "standard"
    if coord == "cmu":
        coordination = "cmu"
    elif coord.startswith("r=") and coord[2:].isdigit() and int(coord[2:]) >= 1:
        coordination = int(coord[2:])
    else:
        coordination = None
    if coordination is None or strategy not in STRATEGIES:
        raise ValueError(f"variant must be r=<rank> or cmu, optionally followed by +dual or +relevant "
                         f"(e.g. r=4, cmu, cmu+dual), got {name!r}")
    return strategy, coordination


def uses_cmu(variant):
    return parse_variant(variant)[1] == "cmu"


@dataclass
class CircleSettings:
    """Settings of ``dmp-learning bench circle``; the defaults are the paper's Fig. 5 protocol at 500 Hz."""

    variants: tuple = VARIANTS
    reps: int = 10
    updates: int = 200
    rollouts: int = 10
    seed: int = 0
    variance: float = VARIANCE
    variances: dict = None        # variant -> initial exploration variance, overriding ``variance``
    sim_rate: float = SIM_RATE
    rate: float = DEMO_RATE
    eta: float = None             # CMU threshold of the CMU variants; None: learning.CMU_ETA
    jobs: int = None
    together: int = TOGETHER      # runs stepped in lockstep in one process (one simulator batch)
    n_explore: int = N_EXPLORE
    mismatch: bool = False        # also run MISMATCH_VARIANTS on the mismatched plant
    mismatch_variants: tuple = MISMATCH_VARIANTS
    payload: float = MISMATCH_PAYLOAD
    friction_share: float = FRICTION_SHARE
    eta_sweep: tuple = ()         # CMU thresholds to run "cmu" with (empty: no sweep)
    off_span: str = "project"     # LearnConfig.off_span of every run: the weights outside span(K_co)
    optimizer: str = OPTIMIZER    # a name of optimizers.OPTIMIZERS

    @classmethod
    def full(cls, **kw):
        """The whole circle benchmark: the paper's variants and the CMU combinations,
        the mismatched plant and the eta sweep, with 10 repetitions each."""
        kw.setdefault("variants", ALL_VARIANTS)
        kw.setdefault("mismatch", True)
        kw.setdefault("eta_sweep", ETA_GRID)
        return cls(**kw)

    def variance_of(self, variant):
        return float((self.variances or {}).get(variant, self.variance))

    @property
    def default_eta(self):
        from ...core.learning import CMU_ETA
        return float(CMU_ETA if self.eta is None else self.eta)


class RunSpec(NamedTuple):
    """One run of the benchmark: a variant, a repetition, its CMU threshold (None without CMU), the plant."""

    variant: str
    rep: int
    eta: float = None
    mismatch: bool = False

    @property
    def group(self):
        """The runs that are repetitions of one another: ``(variant, eta, mismatch)``."""
        return self.variant, self.eta, self.mismatch


@dataclass
class RunResult:
    """Curves of one run, index u = the noise-free policy after u updates (u = 0 .. updates)."""

    spec: RunSpec
    costs: np.ndarray      # noise-free cost (NaN where the noise-free rollout did not execute)
    dims: np.ndarray       # coordination dimension r of each update's rollouts
    rms_mm: np.ndarray     # RMS distance (mm) of the noise-free executed wrist path from the task's targets
    seconds: float = float("nan")
    unexecuted: int = 0    # refused or failed rollouts over the run
    stalled: str = ""      # why the run stopped early (its remaining entries are NaN), else ""


def group_label(group, default_eta=None):
    """``cmu``, ``cmu eta=5``, ``r=7 mismatch``: the name of a group of runs in tables, CSV notes and plots."""
    variant, eta, mismatch = group
    text = variant
    if eta is not None and (default_eta is None or not np.isclose(eta, default_eta)):
        text += f" eta={eta:g}"
    return text + (" mismatch" if mismatch else "")


def run_seed(base_seed, spec):
    """Exploration seed of a run: one stream per (variant, repetition).  With :func:`sim_seed` (the simulator's
    stream, seeded the same way) no random number is shared between variants, so the runs of two variants are
    independent samples and the claims are tested with two-sample (unpaired) tests.  The eta sweep and the
    mismatched plant reuse their variant's streams (common random numbers: their differences come from eta or
    from the plant, not from the noise)."""
    return [int(base_seed), int(spec.rep), zlib.crc32(spec.variant.encode())]


def sim_seed(base_seed, spec):
    """Seed of a run's simulator noise stream: per (variant, repetition) as :func:`run_seed`, and a stream of its
    own (the extra entry), so that it draws other numbers than the run's exploration."""
    return run_seed(base_seed, spec) + [zlib.crc32(b"simulator")]


def optimizer_seed(seed, optimizer):
    """The paper's optimiser keeps the run's seed; any other gets a stream of its own, so runs of two
    optimisers are independent samples."""
    return list(seed) + ([] if optimizer == OPTIMIZER else [zlib.crc32(optimizer.encode())])


def validate(s):
    """Check the settings before any run starts; ValueError naming the setting otherwise."""
    from ...core.exploration import OFF_SPAN
    from ...core.validation import choice, count, non_negative, positive

    choice(s.off_span, "off_span", OFF_SPAN)
    nq = 7                                        # the WAM's joints: the largest coordination rank
    if not s.variants:
        raise ValueError("variants must name at least one variant, e.g. r=4,cmu")
    if len(set(s.variants)) != len(s.variants):
        raise ValueError(f"variants must be distinct, got {','.join(s.variants)}")
    for v in tuple(s.variants) + tuple(m for m in (s.mismatch_variants if s.mismatch else ()) if m != "best"):
        _, coordination = parse_variant(v)
        if coordination != "cmu" and coordination > nq:
            raise ValueError(f"variant {v} asks for rank {coordination}, but the WAM has {nq} joints (r=1..{nq})")
    from .optimizers import check_optimizer
    check_optimizer(s.optimizer)
    count(s.reps, "reps")
    count(s.together, "together")
    count(s.updates, "updates")
    count(s.rollouts, "rollouts", low=2)
    count(s.n_explore, "n_explore")
    positive(s.variance, "variance")
    positive(s.sim_rate, "sim_rate")
    positive(s.default_eta, "eta")
    for v, var in (s.variances or {}).items():
        parse_variant(v)
        positive(var, f"variances[{v}]")
    for eta in s.eta_sweep:
        positive(eta, "eta_sweep values")
    for name in ("payload", "friction_share"):
        non_negative(getattr(s, name), name)


_SETUP = {}


def _setup(rate):
    """Robot, DMP and task of the built-in circle (built once per worker process and DMP rate)."""
    if rate not in _SETUP:
        from ...robot.model import load_robot
        robot = load_robot("wam7")
        dmp = builtin_dmp(robot, rate=rate)
        _SETUP[rate] = robot, dmp, circle_task(dmp, robot)
    return _SETUP[rate]


def learn_config(spec, s):
    """The learner's settings of one run: its variant's strategy and coordination, the settings' optimiser
    (PI2-CMA unless ``s.optimizer`` says otherwise) and the run's own seed."""
    from ...core.learning import LearnConfig
    from .optimizers import optimizer_config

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
    from ...core.learning import Learner
    from ...robot.simulator import ComputedTorqueSim
    from ...runtime.reference import ReferenceGenerator
    from ...runtime.run import LearningRun, SimExecutor, drive_together
    from ...runtime.safety import Limits

    t0 = time.monotonic()
    specs = tuple(specs)
    if len({spec.mismatch for spec in specs}) != 1:
        raise ValueError("runs stepped together must share the plant (all mismatch or none)")
    robot, dmp, task = _setup(s.rate)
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


# ---------------------------------------------------------------------------------------- what is run, in order
def nominal_specs(s):
    """The nominal runs: the paper's variants (Fig. 5) first, then the others (the combinations)."""
    order = [v for v in s.variants if v in VARIANTS] + [v for v in s.variants if v not in VARIANTS]
    return [RunSpec(v, rep, s.default_eta if uses_cmu(v) else None) for v in order for rep in range(s.reps)]


def paper_specs(s):
    """The nominal runs of the paper's own variants (r = 3 .. 7, cmu), the Fig. 5 protocol."""
    return [spec for spec in nominal_specs(s) if spec.variant in VARIANTS]


def sweep_specs(s):
    """The eta sweep: plain ``cmu`` for each threshold (a threshold equal to the default is the nominal run)."""
    return [RunSpec("cmu", rep, float(eta)) for rep in range(s.reps) for eta in s.eta_sweep]


def mismatch_specs(s, best=None):
    """The mismatched plant's runs; ``best`` replaces the name ``best`` (None: leave those out for now)."""
    names = []
    for v in s.mismatch_variants if s.mismatch else ():
        v = best if v == "best" else v
        if v is not None and v not in names:
            names.append(v)
    return [RunSpec(v, rep, s.default_eta if uses_cmu(v) else None, True) for rep in range(s.reps) for v in names]


def best_combination(results, s):
    """The variant whose nominal runs end at the lowest median cost, among the CMU variants run (the
    combinations); if none ran, among all variants but r=7."""
    ran = [v for v in s.variants if any(spec.group == (v, s.default_eta if uses_cmu(v) else None, False)
                                       for spec in results)]
    pool = [v for v in ran if uses_cmu(v)] or [v for v in ran if v != "r=7"] or ran
    finals = {}
    for v in pool:
        g = (v, s.default_eta if uses_cmu(v) else None, False)
        c = np.array([r.costs[-1] for spec, r in results.items() if spec.group == g], dtype=float)
        finals[v] = np.nanmedian(c) if np.isfinite(c).any() else np.inf
    return min(pool, key=lambda v: finals[v]) if pool else None


def _unique(specs):
    return list(dict.fromkeys(specs))


def execute_plan(s):
    """Every run :func:`execute` will make (the ``best`` variant's runs as placeholders until it is known)."""
    queued = _unique(nominal_specs(s) + sweep_specs(s) + mismatch_specs(s))
    if s.mismatch and "best" in s.mismatch_variants:
        queued += [RunSpec("best", rep, None, True) for rep in range(s.reps)]
    return queued


def jobs_of(s):
    """Processes of a benchmark: ``s.jobs``, or one per core but no more than there are groups of runs."""
    return s.jobs or min(-(-len(execute_plan(s)) // s.together), os.cpu_count() or 1)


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
        return {pool.submit(run_runs, (group, s)): group for group in batches(specs, s.together)}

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
                running = {spec for group in futures.values() for spec in group}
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


# --------------------------------------------------------------------------------------------- the statistics
def groups_of(results):
    """{group: [RunResult sorted by rep]} in the order the groups first appear."""
    out = {}
    for spec in results:
        out.setdefault(spec.group, [])
    for g in out:
        out[g] = sorted((r for spec, r in results.items() if spec.group == g), key=lambda r: r.spec.rep)
    return out


def stack(runs, field):
    return np.array([getattr(r, field) for r in runs], dtype=float)


def relative_changes(costs):
    """``c[u] / c[u-1] - 1`` for u = 1 .. (array of one run's or (reps, U+1) curves)."""
    c = np.asarray(costs, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return c[..., 1:] / c[..., :-1] - 1.0


def drop_updates(dims):
    """Updates u whose rollouts have a smaller r than those of update u-1 (CMU removed a column before u)."""
    d = np.asarray(dims, dtype=float)
    return [u for u in range(1, d.size) if d[u] < d[u - 1]]


class Discontinuities(NamedTuple):
    """CMU's cost changes in the update right after each DoF drop.

    Every drop's change is described; the tests take one value per run (``per_run``), as the runs are the
    independent samples and the updates of one run are not (its changes share the run's own level).
    """

    n_drops: int
    at_drops: np.ndarray       # relative cost change c[u]/c[u-1] - 1 at every drop (all reps pooled; described)
    elsewhere: np.ndarray      # the same at every other update of the same runs (described)
    same_update: np.ndarray    # at the drops' update indices, in the reps that did not drop there (described)
    recovery: np.ndarray       # updates after each drop until the cost is back at its pre-drop value (NaN: never)
    per_run: np.ndarray        # per run with a drop: the mean change in the updates right after its drops
    jump_test: object          # RunTest: one-sided sign test of per_run > 0 (the cost jumps up after a drop)
    pairs: np.ndarray = np.zeros((0, 2))  # per run with a control run of its repetition: (its mean change after
    #                                       its drops, the control run's mean change at the same updates)
    control_test: object = None           # RunTest: one-sided signed-rank test of pairs[:, 0] - pairs[:, 1] > 0

    @property
    def control(self):
        """The control runs' mean changes at the drops' updates, one per pair."""
        return self.pairs[:, 1]


def discontinuities(runs, control=()):
    """:class:`Discontinuities` of CMU runs; ``control`` (runs without CMU, e.g. fixed r = 7, where CMU starts)
    gives each CMU run a partner: the control run of the same repetition, whose mean change at the CMU run's
    drop updates is compared with the CMU run's own.  Most drops come in the first updates, where every
    variant's cost falls fastest, so the other updates of the same runs are no fair comparison; the partner's
    change at the same updates is.  The partner shares no random number with the CMU run (:func:`run_seed`):
    the pairing only matches the updates, so under the null hypothesis (a drop changes nothing) the two values
    of a pair are exchangeable and their difference is symmetric about zero, which the signed-rank test needs.
    Updates where either run's cost is NaN are left out of the pair.
    """
    at, elsewhere, same, recovery, per_run, pairs = [], [], [], [], [], []
    drops = [drop_updates(r.dims) for r in runs]
    changes = [relative_changes(r.costs) for r in runs]
    partners = {r.spec.rep: relative_changes(r.costs) for r in control}
    for r, ds, ch in zip(runs, drops, changes):
        for u in range(1, r.costs.size):
            (at if u in ds else elsewhere).append(ch[u - 1])
        for u in ds:
            after = np.flatnonzero(r.costs[u:] <= r.costs[u - 1])
            recovery.append(float(after[0]) if after.size else np.nan)
        mine = ch[np.array(ds, dtype=int) - 1]
        if np.isfinite(mine).any():
            per_run.append(float(np.nanmean(mine)))
        other = partners.get(r.spec.rep)
        if ds and other is not None:
            theirs = np.array([other[u - 1] if u - 1 < other.size else np.nan for u in ds])
            both = np.isfinite(mine) & np.isfinite(theirs)
            if both.any():
                pairs.append((float(mine[both].mean()), float(theirs[both].mean())))
    for u in sorted(set().union(*drops)) if drops else ():
        same += [ch[u - 1] for ds, ch in zip(drops, changes) if u not in ds]
    at, per_run = np.array(at, dtype=float), np.array(per_run, dtype=float)
    pairs = np.array(pairs, dtype=float).reshape(-1, 2)
    return Discontinuities(int(at.size), at, np.array(elsewhere, dtype=float), np.array(same, dtype=float),
                           np.array(recovery, dtype=float), per_run, sign_test(per_run, "greater"), pairs,
                           signed_rank(pairs[:, 0] - pairs[:, 1], "greater") if len(control) else None)


#: The runs CMU's cost changes at a drop are compared with: fixed full rank, CMU's starting point.
CONTROL = "r=7"


#: The paper's claims about Fig. 5 (Sec. IV-B): (claim, variant A, variant B, expected relation of A's costs to B's)
CLAIMS = (("r=4 beats r=7", "r=4", "r=7", "less"),
          ("r=3 hurts (r=3 vs r=4)", "r=3", "r=4", "greater"),
          ("CMU as good as r=4", "cmu", "r=4", "equal"))
#: The paper's claim on CMU's discontinuities (Sec. IV-B: removing a column loses information, a loss of
#: performance the learning quickly recovers from, i.e. the cost jumps up), and the weaker reading that the cost
#: falls less than without CMU at the same update: two claims, two tests.
JUMP_CLAIM = "CMU: the cost jumps up after a DoF drop"
SLOWER_CLAIM = f"CMU: the cost falls less than {CONTROL}'s right after a drop"


def verdict(relation, med_a, med_b, p, alpha=ALPHA, one_sided=False):
    """Wording of a test result against the claim's expected ``relation`` (less, greater, equal); ``p`` is the
    Holm-adjusted p of the claims table.  A ``one_sided`` test's alternative is the claim's direction, so a
    significant one confirms it; a two-sided one takes the direction from the medians."""
    if not np.isfinite(p):
        return "not tested"
    sig = p < alpha
    if one_sided:
        return "confirmed" if sig else "not significant"
    if relation == "equal":
        if not sig:
            return f"consistent: no significant difference (p >= {alpha:g}; not a proof of equivalence)"
        return "A better than B" if med_a < med_b else "contradicted: A worse than B"
    holds = med_a < med_b if relation == "less" else med_a > med_b
    if not sig:
        return "not significant"
    return "confirmed" if holds else "contradicted (significant the other way)"


def _med(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else float("nan")


def _mm(values):
    """``median [q1, q3]`` of distances in mm."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return "-"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.3g} [{q1:.3g}, {q3:.3g}]"


def _num(x, spec=".4g"):
    return "-" if not np.isfinite(x) else format(x, spec)


def _pct(x):
    return "-" if not np.isfinite(x) else f"{100 * x:+.1f} %"


class Claim(NamedTuple):
    """One tested claim of the claims table (:func:`claim_tests`)."""

    claim: str
    test: str
    med_a: float
    mm_a: str
    med_b: float
    mm_b: str
    statistic: float
    p: float             # the test's own p (its sidedness is in ``test``)
    p_holm: float        # Holm-adjusted over the table's tests
    verdict: str         # at alpha, on p_holm
    percent: bool        # med_a and med_b are relative cost changes, not costs


def claim_tests(groups, default_eta, alpha=ALPHA):
    """The paper's claims, each with its own test on one value per run: a two-sided Mann-Whitney U test on the
    final costs for each of :data:`CLAIMS`; for CMU's discontinuities a one-sided sign test that the cost jumps
    up after a drop and a one-sided signed-rank test that it falls less than the :data:`CONTROL` run of the same
    repetition at the same updates (:func:`discontinuities`).  Holm's adjustment runs over every test of the
    table, and the verdicts use the adjusted p."""
    def finals(variant, field="costs"):
        g = (variant, default_eta if uses_cmu(variant) else None, False)
        return stack(groups[g], field)[:, -1] if g in groups else np.array([])

    rows = []        # Claim fields up to p, then (relation, one-sided)
    for claim, a, b, relation in CLAIMS:
        ca, cb = finals(a), finals(b)
        t = mann_whitney(ca, cb)
        rows.append(([claim, f"{a} vs {b}: two-sided Mann-Whitney U on the final costs (statistic U)", _med(ca),
                      _mm(finals(a, "rms_mm")), _med(cb), _mm(finals(b, "rms_mm")), t.u, t.p], relation, False, False))
    g = ("cmu", default_eta, False)
    if g in groups:
        control = groups.get((CONTROL, None, False), [])
        d = discontinuities(groups[g], control)
        t = d.jump_test
        test = ("each run's mean cost change in the updates right after its drops above 0: one-sided sign test over "
                "the runs (statistic: runs above 0)")
        rows.append(([JUMP_CLAIM, test, _med(d.per_run), "-", 0.0, "-", t.statistic, t.p], "greater", True, True))
        t = d.control_test
        test = (f"each run's mean change after its drops minus that of the {CONTROL} run of the same repetition at "
                f"the same updates above 0: one-sided Wilcoxon signed-rank over the pairs (statistic W+)"
                if t is not None else f"needs {CONTROL}'s runs")
        rows.append(([SLOWER_CLAIM, test, _med(d.pairs[:, 0]), "-", _med(d.control), "-",
                      math.nan if t is None else t.statistic, math.nan if t is None else t.p], "greater", True, True))
    adjusted = holm([r[0][7] for r in rows])
    return [Claim(*fields, p_h, verdict(relation, fields[2], fields[4], p_h, alpha, one_sided), percent)
            for (fields, relation, one_sided, percent), p_h in zip(rows, adjusted)]


def claim_rows(groups, default_eta):
    """Rows of the claims table (:func:`claim_tests`, formatted)."""
    rows = []
    for c in claim_tests(groups, default_eta):
        med = _pct if c.percent else _num
        rows.append([c.claim, c.test, med(c.med_a), c.mm_a, med(c.med_b), c.mm_b, _num(c.statistic, "g"),
                     format_p(c.p), format_p(c.p_holm), c.verdict])
    return rows


CLAIM_HEADER = ("claim (paper, Sec. IV-B)", "test (one value per run)", "A: median", "A: final mm", "B: median",
                "B: final mm", "statistic", "p", "p (Holm)", f"verdict at alpha = {ALPHA:g} on the Holm p")


def best_fixed_level(groups):
    """The lowest final median cost of the fixed-r nominal variants, and its variant."""
    best = (np.inf, None)
    for (variant, _eta, mismatch), runs in groups.items():
        if not mismatch and not uses_cmu(variant) and parse_variant(variant)[0] == "standard":
            level = _med(stack(runs, "costs")[:, -1])
            if np.isfinite(level) and level < best[0]:
                best = (level, variant)
    return best


def _drops_text(runs):
    """``6@3, 5@12, 4@40``: median update at which r first fell to each value, over the reps where it did."""
    per = {}
    for r in runs:
        for u in drop_updates(r.dims):
            per.setdefault(int(r.dims[u]), []).append(u)
    return ", ".join(f"{k}@{np.median(v):g}" + (f" ({len(v)}/{len(runs)})" if len(v) < len(runs) else "")
                     for k, v in sorted(per.items(), reverse=True)) or "-"


def summary_rows(groups, default_eta):
    """One row per group of runs: costs with the wrist's RMS distance (mm) beside each, r, and the updates the
    median curve needs to reach the best fixed-r final median cost."""
    level, _ = best_fixed_level(groups)
    rows = []
    for g, runs in groups.items():
        costs, mm, dims = stack(runs, "costs"), stack(runs, "rms_mm"), stack(runs, "dims")
        st = curve_stats(costs)
        reach = first_reaching(st.median, level) if np.isfinite(level) else None
        per_rep = [first_reaching(c, level) for c in costs] if np.isfinite(level) else []
        hit = [u for u in per_rep if u is not None]
        rows.append((group_label(g, default_eta), "mismatch" if g[2] else "nominal", str(len(runs)),
                     f"{_med(costs[:, 0]):.4g}", _mm(mm[:, 0]), f"{st.median[-1]:.4g}", f"{st.iqr[-1]:.3g}",
                     _mm(mm[:, -1]), f"{_med(dims[:, -1]):g}",
                     "-" if reach is None else str(reach),
                     f"{np.median(hit):g} ({len(hit)}/{len(runs)})" if hit else f"- (0/{len(runs)})",
                     _drops_text(runs) if uses_cmu(g[0]) else "-"))
    return rows


SUMMARY_HEADER = ("run", "plant", "reps", "initial cost", "initial mm", "final cost (median)", "final IQR",
                  "final mm", "final r", "median curve reaches best fixed-r final at update",
                  "per rep (reps reaching)", "CMU: r fell to k at update (median)")


def discontinuity_rows(groups, default_eta):
    """One row per CMU group: its drops' cost changes described, and the two per-run tests (p unadjusted) against
    the :data:`CONTROL` runs of the same plant."""
    rows = []
    for g, runs in groups.items():
        if not uses_cmu(g[0]):
            continue
        d = discontinuities(runs, groups.get((CONTROL, None, g[2]), []))
        big = np.nanpercentile(np.abs(d.elsewhere), 95) if np.isfinite(d.elsewhere).any() else np.nan
        above = int(np.sum(d.at_drops > big)) if np.isfinite(big) else 0
        paired = d.control_test is not None
        rows.append((group_label(g, default_eta), str(d.n_drops), f"{d.per_run.size}/{len(runs)}",
                     _pct(_med(d.at_drops)), _pct(_med(d.per_run)), _pct(_med(np.abs(d.elsewhere))),
                     _pct(_med(d.elsewhere)), _pct(_med(d.same_update)), f"{above}/{d.n_drops}",
                     f"{_med(d.recovery):g}" if d.n_drops else "-", f"{int(np.sum(~np.isfinite(d.recovery)))}",
                     format_p(d.jump_test.p), f"{len(d.pairs)}" if paired else "-",
                     _pct(_med(d.control)) if paired else "-", format_p(d.control_test.p) if paired else "-"))
    return rows


DISCONTINUITY_HEADER = ("run", "drops (all reps)", "runs with a drop",
                        "median change in the update after a drop (all drops)",
                        "median over runs of a run's mean change after its drops",
                        "median abs. change at other updates", "median change at other updates",
                        "median change at the drops' updates in reps without a drop there",
                        "drops above the 95th pct of abs. other changes", "median updates to recover",
                        "drops never recovered", "sign-test p: the cost rises after a drop (one-sided, per run)",
                        f"pairs with {CONTROL} (same rep)",
                        f"median over pairs of the {CONTROL} run's mean change at the same updates",
                        f"signed-rank p: the cost falls less than {CONTROL}'s (one-sided, per pair)")


DISCONTINUITY_NOTE = (
    "The tests take one value per run, a run's mean change in the updates right after its drops (a run's updates "
    "are not independent samples; its drops share the run's level).  The sign test asks whether the cost jumps up "
    "after a drop (that value above zero in more runs than chance gives); the signed-rank test whether the cost "
    f"falls less than in the {CONTROL} run of the same repetition at the same updates (the two runs share no random "
    "number: the pairing only matches the updates).  p unadjusted; the claims table adjusts plain cmu's.")


def mismatch_rows(groups, default_eta):
    """Cost and wrist distance (mm) before and after learning, on the nominal and the mismatched plant."""
    rows = []
    for g, _runs in groups.items():
        if not g[2]:
            continue
        for plant, key in (("nominal", (g[0], g[1], False)), ("mismatch", g)):
            if key not in groups:
                continue
            costs, mm = stack(groups[key], "costs"), stack(groups[key], "rms_mm")
            rows.append((g[0], plant, str(len(groups[key])), f"{_med(costs[:, 0]):.4g}", f"{_med(costs[:, -1]):.4g}",
                         _mm(mm[:, 0]), _mm(mm[:, -1]), _pct(_med(mm[:, -1] / mm[:, 0] - 1.0))))
    return rows


MISMATCH_HEADER = ("variant", "plant", "reps", "initial cost", "final cost", "mm before learning",
                   "mm after learning", "change of mm (median)")


def checkpoints(updates):
    return sorted({0, updates // 8, updates // 4, updates // 2, (3 * updates) // 4, updates})


def eta_guide(s):
    """Where eta acts: CMU drops a column while sigma_1 / sigma_r of the filtered excitation exceeds eta, and that
    starts as the demonstration's forcing term, whose ratios the text gives."""
    from ...core.coordination import pca

    _, dmp, _ = _setup(s.rate)
    _, sigma = pca(dmp.forcing().T, dmp.n_dof)
    ratios = ", ".join(f"{sigma[0] / x:.3g}" for x in sigma)
    return (f"CMU drops a column while sigma_1 / sigma_r > eta; for the demonstration's forcing term (where the "
            f"filtered excitation starts) sigma_1 / sigma_k for k = 1..{dmp.n_dof} is {ratios}, so an eta between "
            f"the k-th and the (k+1)-th value first settles near r = k.")


def eta_rows(groups, s):
    """Per CMU threshold: final cost and mm, final r, median r at a few updates, when r fell."""
    etas = sorted({g[1] for g in groups if g[0] == "cmu" and not g[2] and g[1] is not None})
    rows = []
    for eta in etas:
        runs = groups[("cmu", eta, False)]
        costs, dims = stack(runs, "costs"), stack(runs, "dims")
        st = curve_stats(costs)
        r_med = curve_stats(dims).median
        rows.append((f"{eta:g}", str(len(runs)), f"{st.median[-1]:.4g}", f"{st.iqr[-1]:.3g}",
                     _mm(stack(runs, "rms_mm")[:, -1]),
                     f"{_med(dims[:, -1]):g} ({np.nanmin(dims[:, -1]):g}-{np.nanmax(dims[:, -1]):g})",
                     " / ".join(f"{r_med[u]:g}" for u in checkpoints(dims.shape[1] - 1)), _drops_text(runs)))
    return rows


def eta_header(updates):
    return ("eta", "reps", "final cost (median)", "final IQR", "final mm", "final r median (range)",
            "median r at updates " + "/".join(str(u) for u in checkpoints(updates)), "r fell to k at update (median)")


# ------------------------------------------------------------------------------------------------- the files
def write_runs_csv(results, path):
    """``circle.csv``: one row per run and update: variant, eta, plant, rep, update, cost, r, rms_mm."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "eta", "plant", "rep", "update", "cost", "r", "rms_mm"])
        for spec, res in results.items():
            for u in range(res.costs.size):
                w.writerow([spec.variant, "" if spec.eta is None else f"{spec.eta:g}",
                            "mismatch" if spec.mismatch else "nominal", spec.rep, u, repr(float(res.costs[u])),
                            "" if not np.isfinite(res.dims[u]) else int(res.dims[u]), repr(float(res.rms_mm[u]))])
    return path


def read_runs_csv(path):
    """The runs of a ``circle.csv`` (:func:`write_runs_csv`) as {RunSpec: RunResult}, in the file's order (run
    times and refused rollouts are not in the file: NaN and 0)."""
    curves = {}
    try:
        fh = open(path, newline="")
    except OSError as exc:
        raise ValueError(f"report-from: cannot read {path}: {exc.strerror}") from None
    with fh:
        for row in csv.DictReader(fh):
            try:
                spec = RunSpec(row["variant"], int(row["rep"]), float(row["eta"]) if row["eta"] else None,
                               row["plant"] == "mismatch")
                values = (float(row["cost"]), float(row["r"]) if row["r"] else np.nan, float(row["rms_mm"]))
                curves.setdefault(spec, {})[int(row["update"])] = values
            except (KeyError, ValueError) as exc:
                raise ValueError(f"{path}: not a circle.csv of dmp-learning bench circle (columns variant, eta, "
                                 f"plant, rep, update, cost, r, rms_mm): {exc}") from None
    out = {}
    for spec, by_update in curves.items():
        arr = np.full((max(by_update) + 1, 3), np.nan)
        for u, values in by_update.items():
            arr[u] = values
        out[spec] = RunResult(spec, arr[:, 0], arr[:, 1], arr[:, 2])
    return out


def settings_of(results, base):
    """``base`` (CircleSettings) with the variants, eta sweep, mismatched plant, reps and updates the results
    hold, so that :func:`write_results` reports what was run."""
    eta0 = base.default_eta
    nominal = [spec for spec in results if not spec.mismatch]
    variants = tuple(dict.fromkeys(spec.variant for spec in nominal
                                   if spec.eta is None or np.isclose(spec.eta, eta0)))
    sweep = tuple(sorted({spec.eta for spec in nominal if spec.variant == "cmu" and spec.eta is not None}))
    mism = tuple(dict.fromkeys(spec.variant for spec in results if spec.mismatch))
    swept = any(not np.isclose(eta, eta0) for eta in sweep)      # plain cmu at another eta than the default
    return replace(base, variants=variants, eta_sweep=sweep if swept else (), mismatch=bool(mism),
                   mismatch_variants=mism or base.mismatch_variants,
                   reps=max(spec.rep for spec in results) + 1,
                   updates=max(r.costs.size for r in results.values()) - 1)


STATS_COLUMNS = ["variant", "eta", "plant", "update", "n", "cost_median", "cost_q1", "cost_q3", "cost_iqr",
                 "rms_mm_median", "rms_mm_q1", "rms_mm_q3", "r_median", "r_min", "r_max"]


def write_stats_csv(groups, path):
    """``circle_stats.csv``: per group and update, the median and quartiles over the reps of the cost and of the
    wrist's RMS distance (mm), and the median and range of r."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(STATS_COLUMNS)
        for (variant, eta, mismatch), runs in groups.items():
            c, mm, dims = curve_stats(stack(runs, "costs")), curve_stats(stack(runs, "rms_mm")), stack(runs, "dims")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                r_med, r_min, r_max = np.nanmedian(dims, 0), np.nanmin(dims, 0), np.nanmax(dims, 0)
            for u in range(dims.shape[1]):
                w.writerow([variant, "" if eta is None else f"{eta:g}", "mismatch" if mismatch else "nominal", u,
                            int(c.n[u])] + [repr(float(x)) for x in (c.median[u], c.q1[u], c.q3[u], c.iqr[u],
                                                                     mm.median[u], mm.q1[u], mm.q3[u])]
                           + [f"{x:g}" for x in (r_med[u], r_min[u], r_max[u])])
    return path


def _curves(groups, keys, default_eta, field="costs"):
    return {group_label(g, default_eta) + (" nominal" if len({k[2] for k in keys}) > 1 and not g[2] else ""):
            stack(groups[g], field) for g in keys if g in groups}


def write_results(results, s, out, elapsed=float("nan"), jobs=1, echo=print, paper_seconds=float("nan"),
                  source=None):
    """CSV files, pictures and ``circle.md`` of a finished benchmark; returns the Markdown text.

    ``paper_seconds``: the wall time until the paper's runs were in, when the benchmark ran more than them;
    ``source``: the ``circle.csv`` the results were read back from (:func:`read_runs_csv`), if they were."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    eta0 = s.default_eta
    groups = groups_of(results)
    write_runs_csv(results, out / "circle.csv")
    write_stats_csv(groups, out / "circle_stats.csv")
    nominal = [g for g in groups if not g[2] and (g[1] is None or np.isclose(g[1], eta0))]
    pictures = []

    def picture(name, curves, title, **kw):
        if curves:
            plot_curves(curves, out / name, title, **kw)
            pictures.append(name)
        return name

    reps = max((len(r) for r in groups.values()), default=0)
    rates = f"{reps} reps, {s.optimizer}, {s.sim_rate:g} Hz"
    picture("circle.png", _curves(groups, nominal, eta0), f"WAM circle task ({rates})")
    picture("circle_mm.png", _curves(groups, nominal, eta0, "rms_mm"), f"WAM circle task ({rates})",
            ylabel="RMS wrist distance from the targets (mm)")
    mis = [g for g in groups if g[2]]
    mis_keys = [k for g in mis for k in ((g[0], g[1], False), g)]
    picture("circle_mismatch.png", _curves(groups, mis_keys, eta0, "rms_mm"),
            f"Mismatched plant: {s.payload:g} kg payload and viscous friction ({rates})",
            ylabel="RMS wrist distance from the targets (mm)")
    sweep = sorted((g for g in groups if g[0] == "cmu" and not g[2]), key=lambda g: g[1]) if s.eta_sweep else []
    if sweep:
        picture("circle_eta.png", {f"eta={g[1]:g}": stack(groups[g], "costs") for g in sweep},
                f"CMU threshold eta ({rates})")
        plot_lines({f"eta={g[1]:g}": curve_stats(stack(groups[g], "dims")).median for g in sweep},
                   out / "circle_eta_r.png", f"CMU: coordination dimension r over updates ({reps} reps)",
                   "median r", steps=True)
        pictures.append("circle_eta_r.png")

    level, level_variant = best_fixed_level(groups)
    times = np.array([r.seconds for r in results.values()], dtype=float)
    unexecuted = sum(r.unexecuted for r in results.values())
    stalled = [f"{group_label(spec.group, eta0)} rep {spec.rep}" for spec, r in results.items() if r.stalled]
    timing = (f"{elapsed / 60:.1f} min on {jobs} processes, {np.nanmean(times):.0f} s of a process per run (mean; "
              f"{s.together} runs at a time share a process)" if source is None else
              f"report rebuilt from {source} (which holds no run times or refused rollouts)")
    head = (f"WAM circle task: {len(results)} runs of {s.updates} updates x {s.rollouts} rollouts (+ the noise-free "
            f"one), variance {s.variance:g}, {s.optimizer}, CMU eta {eta0:g}, off_span {s.off_span}, simulator "
            f"{s.sim_rate:g} Hz, DMP grid {s.rate:g} Hz; {timing}"
            + (f"; the paper's protocol ({len([sp for sp in results if sp in set(paper_specs(s))])} runs) "
               f"was done after {paper_seconds / 60:.1f} min" if np.isfinite(paper_seconds) else "")
            + (f"; {unexecuted} rollouts refused or failed" if unexecuted else "")
            + (f"; stalled: {', '.join(stalled)}" if stalled else ""))
    mm_note = ("mm: RMS distance of the noise-free rollout's executed wrist path from the task's time-indexed "
               "circle targets (CircleTask.tracking_error), median [quartiles] over the reps.")
    sections = [f"# {head}", mm_note,
                "## All runs\n\n" + markdown_table(SUMMARY_HEADER, summary_rows(groups, eta0))
                + (f"\n\nBest fixed-r final median cost: {level:.4g} ({level_variant})." if level_variant else "")]
    claims = claim_rows(groups, eta0)
    if claims:
        sections.append("## The paper's claims (one value per run; verdicts on Holm's adjustment over the table)\n\n"
                        + markdown_table(CLAIM_HEADER, claims))
    disc = discontinuity_rows(groups, eta0)
    if disc:
        sections.append("## CMU's discontinuities (relative change of the noise-free cost, c[u] / c[u-1] - 1)\n\n"
                        + DISCONTINUITY_NOTE + "\n\n" + markdown_table(DISCONTINUITY_HEADER, disc))
    if mis:
        robot = _setup(s.rate)[0]
        b = ", ".join(f"{x:.2g}" for x in mismatch_friction(robot, s.friction_share))
        sections.append(f"## Mismatched plant: {s.payload:g} kg at the wrist and viscous friction ({b}) N m s/rad "
                        f"({100 * s.friction_share:g} % of each joint's continuous torque per rad/s), unknown to the "
                        f"controller\n\n" + markdown_table(MISMATCH_HEADER, mismatch_rows(groups, eta0)))
    eta = eta_rows(groups, s) if sweep else []
    if eta:
        finals = {row[0]: float(row[2]) for row in eta}
        sections.append("## CMU threshold eta\n\n" + markdown_table(eta_header(s.updates), eta)
                        + f"\n\nLowest final median cost at eta = {min(finals, key=finals.get)}.  " + eta_guide(s))
    sections.append("Files: `circle.csv` (every run's curves), `circle_stats.csv` (median and quartiles per "
                    "update), " + ", ".join(f"![{p}]({p})" for p in pictures))
    text = "\n\n".join(sections) + "\n"
    (out / "circle.md").write_text(text)
    echo(text)
    return text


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


def report(csv_path, base, out, echo=print):
    """Rebuild the tables and pictures of a finished benchmark from its ``circle.csv`` into ``out`` (e.g. after
    the analysis changed); ``base`` gives what the file does not hold (rollouts, variance, rates, CMU's eta)."""
    results = read_runs_csv(csv_path)
    if not results:
        raise ValueError(f"{csv_path}: no runs in it")
    write_results(results, settings_of(results, base), out, echo=echo, source=str(csv_path))
    return results
