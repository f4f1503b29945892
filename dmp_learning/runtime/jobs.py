"""What a learning run hands out and gets back: jobs, their outcomes and the record of an update (ROS-free).

A :class:`Job` is one rollout of an update (K explorations, then the noise-free policy); an :class:`Outcome` is
what came of it wherever it ran (executed, refused by the safety gate, or failed), with the executed and the
commanded trajectory; an :class:`UpdateRecord` is what :meth:`~dmp_learning.runtime.run.LearningRun.finish_update`
made of an update's outcomes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class Stalled(RuntimeError):
    """No rollout of an update executed: the run cannot make progress.  ``record`` is its UpdateRecord."""

    def __init__(self, record):
        self.record = record
        super().__init__(f"update {record.update}: no rollout executed, so nothing to learn from; "
                         + "; ".join(record.reasons[:5]) + (" ..." if len(record.reasons) > 5 else ""))


@dataclass
class Job:
    id: str
    update: int
    index: int                # 0..K-1 explorations, K the noise-free policy
    parameters: np.ndarray    # (r, P)
    noise: np.ndarray         # (r, P)
    theta: np.ndarray         # (d, n_basis)
    theta_e: np.ndarray       # (d, n_exc) or None
    noise_free: bool


@dataclass
class Outcome:
    status: str               # ok | refused | failed
    detail: str = ""
    worker: str = ""
    t: np.ndarray = None
    q: np.ndarray = None
    qd: np.ndarray = None
    qdd: np.ndarray = None
    effort: np.ndarray = None
    costs: np.ndarray = None  # immediate costs (N,), penalised for refused/failed
    q_cmd: np.ndarray = None    # the commanded (generator's) reference, (N, d): what the learner scores
    qd_cmd: np.ndarray = None
    qdd_cmd: np.ndarray = None
    terms: dict = None          # the task's named cost terms {name: (N,)}, from its Evaluation
    errors: dict = None         # the task's distances {name: float} (m, or rad for joint space)


@dataclass
class UpdateRecord:
    update: int
    jobs: list
    outcomes: list
    noise_free_cost: float
    r: int
    k_co: np.ndarray
    updated: bool
    dropped: bool = False
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    covariance_diag: np.ndarray = None
    mean: np.ndarray = None
    stalled: bool = False     # the update had explorations but none executed: parameters unchanged
    reasons: list = field(default_factory=list)   # "k<index> <status>: <detail>" of every unexecuted rollout

