"""The WAM circle-tracking experiment (Sec. IV-B, Fig. 5): the task, run summaries, and the benchmark.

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

The modules, each importing only those above it:

- :mod:`.specification`: settings and their check, variants, runs (:class:`RunSpec`), their groups
  (:class:`RunGroup`) and results, the seeds, and which runs a benchmark makes in which order;
- :mod:`.task`: the circle task of the built-in demonstration and the mismatched plant's friction;
- :mod:`.statistics`: runs by group, CMU's discontinuities, the tests of the paper's claims;
- :mod:`.tables`: the rows of ``circle.md``'s tables;
- :mod:`.files`: ``circle.csv`` (and reading it back), ``circle_stats.csv``, the pictures and ``circle.md``;
- :mod:`.runner`: runs stepped together in one process, the process pool, and :func:`bench`.

Every name is importable from this package.
"""
from .files import (RUNS_COLUMNS, STATS_COLUMNS, read_runs_csv, report, settings_of, write_results, write_runs_csv,
                    write_stats_csv)
from .runner import batches, bench, best_combination, execute, learn_config, run_runs
from .specification import (ALL_VARIANTS, ALPHA, COMBINATIONS, DEMO_RATE, ETA_GRID, FRICTION_SHARE,
                            MISMATCH_PAYLOAD, MISMATCH_VARIANTS, N_BASIS, N_EXPLORE, OPTIMIZER, SIM_RATE, TOGETHER,
                            VARIANCE, VARIANTS, CircleSettings, RunGroup, RunResult, RunSpec, Variant, execute_plan,
                            group_label, jobs_of, mismatch_specs, nominal_specs, optimizer_seed, paper_specs,
                            parse_variant, run_seed, sim_seed, sweep_specs, uses_cmu, validate)
from .statistics import (CLAIMS, CONTROL, JUMP_CLAIM, SLOWER_CLAIM, Claim, Discontinuities, best_fixed_level,
                         claim_tests, discontinuities, drop_updates, groups_of, relative_changes, stack, verdict)
from .tables import (CLAIM_HEADER, DISCONTINUITY_HEADER, DISCONTINUITY_NOTE, MISMATCH_HEADER, SUMMARY_HEADER,
                     checkpoints, claim_rows, discontinuity_rows, drops_text, eta_guide, eta_header, eta_rows,
                     mismatch_rows, summary_rows, swept_etas)
from .specification import _unique as _unique
from .task import CircleSetup, builtin_dmp, circle_setup, circle_task, mismatch_friction

__all__ = [
    "ALL_VARIANTS", "ALPHA", "CLAIMS", "CLAIM_HEADER", "COMBINATIONS", "CONTROL", "DEMO_RATE", "DISCONTINUITY_HEADER",
    "DISCONTINUITY_NOTE", "ETA_GRID", "FRICTION_SHARE", "JUMP_CLAIM", "MISMATCH_HEADER", "MISMATCH_PAYLOAD",
    "MISMATCH_VARIANTS", "N_BASIS", "N_EXPLORE", "OPTIMIZER", "RUNS_COLUMNS", "SIM_RATE", "SLOWER_CLAIM",
    "STATS_COLUMNS", "SUMMARY_HEADER", "TOGETHER", "VARIANCE", "VARIANTS",
    "CircleSettings", "CircleSetup", "Claim", "Discontinuities", "RunGroup", "RunResult", "RunSpec", "Variant",
    "batches", "bench", "best_combination", "best_fixed_level", "builtin_dmp", "checkpoints",
    "circle_setup", "circle_task", "claim_rows", "claim_tests", "discontinuities", "discontinuity_rows",
    "drop_updates", "drops_text", "eta_guide", "eta_header", "eta_rows", "execute", "execute_plan", "group_label",
    "groups_of", "jobs_of", "learn_config", "mismatch_friction", "mismatch_rows", "mismatch_specs", "nominal_specs",
    "optimizer_seed", "paper_specs", "parse_variant", "read_runs_csv", "relative_changes", "report", "run_runs",
    "run_seed", "settings_of", "sim_seed", "stack", "summary_rows", "sweep_specs", "swept_etas", "uses_cmu",
    "validate", "verdict", "write_results", "write_runs_csv", "write_stats_csv",
]
