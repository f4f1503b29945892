"""Checkpoints of a learning run: written atomically after every update, read back to resume (ROS-free).

The file is a NumPy ``.npz`` (no pickles): the arrays of :meth:`dmp_learning.runtime.run.LearningRun.state` (the
learner's own state, :meth:`dmp_learning.core.learning.Learner.state`, and the run's curves) plus its JSON
metadata.  It is written to a temporary file in the same folder and renamed over the old one, so a crash leaves
either the previous checkpoint or the new one, never half of one.

Resuming also reuses the rollouts of the interrupted update that are already in the run's bags
(:func:`logged_outcomes`).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..bags import records
from ..bags.reader import Bag
from ..bags.runs import run_bags
from .jobs import Outcome


def save_checkpoint(path, run):
    path = Path(path)
    arrays, meta = run.state()
    tmp = path.with_name(path.name + ".tmp.npz")
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.array(meta), **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def load_checkpoint(path, run):
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "meta"}
            meta = str(z["meta"])
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{path} is not a readable dmp_learning checkpoint: {exc}") from exc
    missing = [k for k in ("mean", "covariance", "k_co", "theta0", "f_co", "noise_free_costs", "dims")
               if k not in arrays]
    if missing:
        raise ValueError(f"{path} is not a dmp_learning checkpoint: it lacks {', '.join(missing)}")
    try:                # the learner refuses a state of another model, strategy or optimiser (r may differ)
        run.restore(arrays, meta)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
    return run


def logged_outcomes(folder, update, n_dof):
    """Executed rollouts of ``update`` already in the run folder's bags: {index: (noise, Outcome)}.

    Used when a learner resumes after a crash: those rollouts are reused, with the costs they were scored
    with (and the cost terms and distances, ``Outcome.terms`` / ``Outcome.errors``, None when the bag predates
    them), instead of being executed again.  Unclosed bags are read up to their last complete chunk.
    """
    found = {}
    try:
        bags = run_bags(folder)
    except ValueError:
        return found
    for path in bags:
        bag = Bag(path)
        if records.ROLLOUTS_TOPIC not in bag.types:
            continue
        for *_, m in bag.messages([records.ROLLOUTS_TOPIC]):
            if int(m.update) != int(update) or m.status != "ok":
                continue
            n = int(m.n_steps)
            # qd, qdd, effort may be absent (a worker that reports positions only, or a record that keeps
            # positions only), and t and q too (a record without its trajectory): None, as the record holds them;
            # the outcome is reused with its logged costs, never scored again
            shape = lambda a, n=n: np.asarray(a, dtype=float).reshape(n, n_dof) if np.size(a) else None
            outcome = Outcome("ok", m.detail, m.worker, t=np.asarray(m.t, dtype=float) if np.size(m.t) else None,
                              q=shape(m.q),
                              qd=shape(m.qd), qdd=shape(m.qdd), effort=shape(m.effort),
                              costs=np.asarray(m.cost, dtype=float))
            # the terms and distances it was scored with (None in a bag written before they were logged)
            outcome.terms = records.rollout_terms(m) or None
            outcome.errors = records.rollout_errors(m) or None
            found[int(m.index)] = (np.asarray(m.noise, dtype=float), outcome)
    return found
