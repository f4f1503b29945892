"""What the circle benchmark runs: its settings, the variants, the runs and their groups, the seeds, in order.

A variant names an exploration strategy and a coordination (``r=4``, ``cmu``, ``cmu+dual``); a run
(:class:`RunSpec`) is a variant's repetition with its CMU threshold and plant; the repetitions of one
(variant, threshold, plant) form a :class:`RunGroup`, the unit of the tables and tests.
"""
from __future__ import annotations

import os
import zlib
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

VARIANTS = ("r=3", "r=4", "r=5", "r=6", "r=7", "cmu")
DEMO_RATE = 100.0          # Hz of the DMP grid for learning; the simulator controls at its own rate
N_BASIS = 30
VARIANCE = 1.0             # initial exploration variance of the circle runs (the paper gives none)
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
#: rad/s (s/rad); see :func:`~dmp_learning.tools.experiments.circle_bench.task.mismatch_friction`.
FRICTION_SHARE = 0.01
#: Variants run on the mismatched plant: full r = 7 with standard exploration, and the best CMU combination.
MISMATCH_VARIANTS = ("r=7", "best")
#: Runs stepped together in one process (``run_runs``): their rollouts form one simulator batch, so each
#: control step costs fewer Python operations per rollout; two are most of the gain (docs/results.md).
TOGETHER = 2
#: Relevant directions / second-layer kernels per DoF of the combinations (the paper's value for Sec. IV-A).
N_EXPLORE = 5
ALPHA = 0.05
#: The paper's optimiser for this task; ``--optimizer`` names another of optimizers.OPTIMIZERS.
OPTIMIZER = "pi2-cma"


class Variant(NamedTuple):
    """What a variant name says: the exploration strategy and the coordination (a PCA rank, or ``"cmu"``)."""

    strategy: str
    coordination: object


def parse_variant(name):
    """The :class:`Variant` ``(strategy, coordination)`` of a variant name: ``r=<k>`` or ``cmu``, optionally
    ``+dual``/``+relevant``.

    ``r=4`` is standard exploration on a PCA coordination matrix of rank 4 (Sec. III-B), ``cmu`` standard
    exploration with CMU (Algorithm 1), ``cmu+dual`` CMU with dual-layer exploration (Eq. 5), ``cmu+relevant``
    CMU with relevant directions (Eq. 4).
    """
    from ....core.exploration import STRATEGIES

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
    return Variant(strategy, coordination)


def uses_cmu(variant):
    return parse_variant(variant).coordination == "cmu"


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
        from ....core.learning import CMU_ETA
        return float(CMU_ETA if self.eta is None else self.eta)

    def eta_of(self, variant):
        """The CMU threshold a nominal run of ``variant`` uses: the default eta with CMU, None without."""
        return self.default_eta if uses_cmu(variant) else None


class RunGroup(NamedTuple):
    """The runs that are repetitions of one another: a variant, its CMU threshold (None without CMU), the plant."""

    variant: str
    eta: float = None
    mismatch: bool = False

    def on_nominal_plant(self):
        """The same variant and threshold on the nominal plant."""
        return self._replace(mismatch=False)


class RunSpec(NamedTuple):
    """One run of the benchmark: a variant, a repetition, its CMU threshold (None without CMU), the plant."""

    variant: str
    rep: int
    eta: float = None
    mismatch: bool = False

    @property
    def group(self):
        """The :class:`RunGroup` of the run's repetitions."""
        return RunGroup(self.variant, self.eta, self.mismatch)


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
    group = RunGroup(*group)
    text = group.variant
    if group.eta is not None and (default_eta is None or not np.isclose(group.eta, default_eta)):
        text += f" eta={group.eta:g}"
    return text + (" mismatch" if group.mismatch else "")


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
    from ....core.exploration import OFF_SPAN
    from ....core.validation import choice, count, non_negative, positive

    choice(s.off_span, "off_span", OFF_SPAN)
    nq = 7                                        # the WAM's joints: the largest coordination rank
    if not s.variants:
        raise ValueError("variants must name at least one variant, e.g. r=4,cmu")
    if len(set(s.variants)) != len(s.variants):
        raise ValueError(f"variants must be distinct, got {','.join(s.variants)}")
    for v in tuple(s.variants) + tuple(m for m in (s.mismatch_variants if s.mismatch else ()) if m != "best"):
        coordination = parse_variant(v).coordination
        if coordination != "cmu" and coordination > nq:
            raise ValueError(f"variant {v} asks for rank {coordination}, but the WAM has {nq} joints (r=1..{nq})")
    from ..optimizers import check_optimizer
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


# ---------------------------------------------------------------------------------------- what is run, in order
def nominal_specs(s):
    """The nominal runs: the paper's variants (Fig. 5) first, then the others (the combinations)."""
    order = [v for v in s.variants if v in VARIANTS] + [v for v in s.variants if v not in VARIANTS]
    return [RunSpec(v, rep, s.eta_of(v)) for v in order for rep in range(s.reps)]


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
    return [RunSpec(v, rep, s.eta_of(v), True) for rep in range(s.reps) for v in names]


def _unique(specs):
    return list(dict.fromkeys(specs))


def execute_plan(s):
    """Every run ``execute`` will make (the ``best`` variant's runs as placeholders until it is known)."""
    queued = _unique(nominal_specs(s) + sweep_specs(s) + mismatch_specs(s))
    if s.mismatch and "best" in s.mismatch_variants:
        queued += [RunSpec("best", rep, None, True) for rep in range(s.reps)]
    return queued


def jobs_of(s):
    """Processes of a benchmark: ``s.jobs``, or one per core but no more than there are groups of runs."""
    return s.jobs or min(-(-len(execute_plan(s)) // s.together), os.cpu_count() or 1)
