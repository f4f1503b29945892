"""The learning run's records in a bag: run configuration, one Rollout per rollout, one Update per update.

Topics: ``/run_config`` (dmp_learning/msg/RunConfig, once), ``/rollouts`` (dmp_learning/msg/Rollout) and
``/updates`` (dmp_learning/msg/Update).  Arrays are stored row-major with their sizes in the message, so any
tool with the ``.msg`` definitions can rebuild them.  Every rollout of an update is written (and handed to the OS)
before the update that uses it.

Each scored rollout also carries the task's breakdown of its cost into named terms (``term_names``, ``terms``:
one row of immediate costs per term) and the task's distances (``error_names``, ``errors``: metres).  Bags
written before these fields existed hold their own (older) Rollout definition and are read with it; their
rollouts simply have no terms and no distances (:func:`rollout_terms` and :func:`rollout_errors` give ``{}``).

What a Rollout record keeps of the executed trajectory is a choice (:data:`RECORD_CHOICES`, the learner's
``rollout_record`` parameter); every other field (weights, noise, costs, terms, distances) is always kept, so
PI2's update and a resumed run need nothing more.  A record holding positions but no velocities gets its
velocities and accelerations from the Savitzky-Golay differentiator on reading
(:func:`dmp_learning.bags.runs.executed`); a record holding no positions has no trajectory to show.
"""
from __future__ import annotations

import numpy as np
import yaml

from . import types

RUN_CONFIG_TOPIC = "/run_config"
ROLLOUTS_TOPIC = "/rollouts"
UPDATES_TOPIC = "/updates"

#: What a Rollout record keeps of the executed trajectory: choice -> what it means.
RECORD_CHOICES = {
    "full": "times, positions, velocities, accelerations and efforts of every rollout",
    "positions": "times and positions of every rollout (velocities and accelerations are recomputed on reading)",
    "noise_free": "the full trajectory of the noise-free rollouts only; explorations keep no trajectory",
}


def _flat(a):
    return np.zeros(0) if a is None else np.ascontiguousarray(a, dtype=float).reshape(-1)


def _terms(outcome):
    """``(names, row-major values)`` of an outcome's cost terms (``outcome.terms``: name -> (N,) array)."""
    terms = getattr(outcome, "terms", None) or {}
    if not terms:
        return [], np.zeros(0)
    rows = [np.asarray(v, dtype=float).reshape(-1) for v in terms.values()]
    n = np.size(outcome.costs) if outcome.costs is not None else rows[0].size
    if any(row.size != n for row in rows):
        raise ValueError(f"outcome.terms: expected one array of {n} immediate costs per term (the length of "
                         f"costs), got sizes {', '.join(f'{k}: {row.size}' for k, row in zip(terms, rows))}")
    return [str(k) for k in terms], np.concatenate(rows)


def _errors(outcome):
    """``(names, values)`` of an outcome's distances (``outcome.errors``: name -> float, metres)."""
    errors = getattr(outcome, "errors", None) or {}
    values = []
    for name, value in errors.items():
        v = np.asarray(value, dtype=float)
        if v.size != 1:
            raise ValueError(f"outcome.errors[{name!r}]: expected one distance (m) per rollout, got shape {v.shape}")
        values.append(float(v.reshape(-1)[0]))
    return [str(k) for k in errors], np.array(values, dtype=float)


def rollout_terms(msg):
    """The cost terms of a Rollout record: {name: (n,) immediate costs}; {} when it has none (not scored, or
    written before terms were logged, or sizes that do not add up)."""
    names = list(getattr(msg, "term_names", None) or [])
    values = np.asarray(getattr(msg, "terms", None) if names else [], dtype=float)
    if not names or values.size % len(names):
        return {}
    rows = values.reshape(len(names), -1)
    return {str(n): rows[i] for i, n in enumerate(names)}


def rollout_errors(msg):
    """The distances of a Rollout record: {name: metres}; {} when it has none."""
    names = list(getattr(msg, "error_names", None) or [])
    values = np.asarray(getattr(msg, "errors", None) if names else [], dtype=float)
    if not names or values.size != len(names):
        return {}
    return {str(n): float(v) for n, v in zip(names, values)}


def check_record_choice(value, name="rollout_record"):
    """``value`` if it is one of :data:`RECORD_CHOICES`, else a one-line ValueError naming ``name``."""
    from ..core.validation import choice
    return choice(value, name, tuple(RECORD_CHOICES))


def kept_trajectory(outcome, noise_free, keep="full"):
    """``(t, q, qd, qdd, effort)`` of ``outcome`` that a record made with the choice ``keep`` holds (None: not
    kept); ``noise_free`` says whether the outcome is the noise-free policy's rollout."""
    check_record_choice(keep, "keep")
    arrays = (outcome.t, outcome.q, outcome.qd, outcome.qdd, outcome.effort)
    if keep == "full" or (keep == "noise_free" and noise_free):
        return arrays
    if keep == "positions":
        return arrays[:2] + (None, None, None)
    return (None,) * 5


def rollout_message(job, outcome, strategy, stamp_ns, n_dof, keep="full"):
    """The Rollout record of ``job``'s ``outcome``; ``keep`` (:data:`RECORD_CHOICES`) says what it keeps of the
    trajectory.  ``n_steps`` counts the executed steps (the length of ``cost``) whatever is kept."""
    n_steps = 0 if outcome.t is None else len(outcome.t)
    term_names, terms = _terms(outcome)
    error_names, errors = _errors(outcome)
    t, q, qd, qdd, effort = kept_trajectory(outcome, job.noise_free, keep)
    return types.make(
        types.ROLLOUT, stamp=stamp_ns, update=job.update, index=job.index, strategy=strategy,
        r=job.parameters.shape[0], status=outcome.status, detail=outcome.detail, worker=outcome.worker,
        n_dof=n_dof, n_steps=n_steps, parameters=_flat(job.parameters), noise=_flat(job.noise),
        theta=_flat(job.theta), theta_e=_flat(job.theta_e), t=_flat(t), q=_flat(q), qd=_flat(qd), qdd=_flat(qdd),
        effort=_flat(effort), cost=_flat(outcome.costs),
        total_cost=float(np.sum(outcome.costs)) if outcome.costs is not None else float("nan"),
        term_names=term_names, terms=terms, error_names=error_names, errors=errors)


def update_message(record, stamp_ns):
    explore = [o for j, o in zip(record.jobs, record.outcomes) if not j.noise_free]
    return types.make(
        types.UPDATE, stamp=stamp_ns, update=record.update, noise_free_cost=record.noise_free_cost, r=record.r,
        n_dof=record.k_co.shape[0], k_co=_flat(record.k_co), sigma=_flat(record.sigma), dropped=record.dropped,
        covariance_diag=_flat(record.covariance_diag), mean=_flat(record.mean),
        rollout_costs=np.array([float(np.sum(o.costs)) if o.costs is not None else np.nan for o in explore]))


def write_run_config(writer, config, stamp_ns):
    msg = types.make(types.RUN_CONFIG, stamp=stamp_ns, yaml=yaml.safe_dump(config, sort_keys=False))
    writer.write(RUN_CONFIG_TOPIC, types.RUN_CONFIG, msg, stamp_ns)


def write_rollouts(writer, jobs, outcomes, strategy, stamp_ns, n_dof, keep="full"):
    """Write the rollouts and hand them to the operating system: they survive this process being killed.
    They reach the disk itself (``fsync``) with the update that uses them, :func:`write_update`.  ``keep``:
    what each record keeps of the trajectory (:data:`RECORD_CHOICES`)."""
    for job, outcome in zip(jobs, outcomes):
        writer.write(ROLLOUTS_TOPIC, types.ROLLOUT, rollout_message(job, outcome, strategy, stamp_ns, n_dof, keep),
                     stamp_ns, periodic=False)       # no periodic fsync: every rollout would wait for the disk
    writer.flush(sync=False)


def write_update(writer, record, stamp_ns):
    """Write the update record and ``fsync`` the bag: it and all its rollouts survive a power loss."""
    writer.write(UPDATES_TOPIC, types.UPDATE, update_message(record, stamp_ns), stamp_ns)
    writer.flush()
