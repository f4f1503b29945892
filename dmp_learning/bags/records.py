"""The learning run's records in a bag: run configuration, one Rollout per rollout, one Update per update.

Topics: ``/run_config`` (dmp_learning/msg/RunConfig, once), ``/rollouts`` (dmp_learning/msg/Rollout) and
``/updates`` (dmp_learning/msg/Update).  Arrays are stored row-major with their sizes in the message, so any
tool with the ``.msg`` definitions can rebuild them.  Every rollout of an update is written (and handed to the OS)
before the update that uses it.
"""
from __future__ import annotations

import numpy as np
import yaml

from . import types

RUN_CONFIG_TOPIC = "/run_config"
ROLLOUTS_TOPIC = "/rollouts"
UPDATES_TOPIC = "/updates"


def _flat(a):
    return np.zeros(0) if a is None else np.ascontiguousarray(a, dtype=float).reshape(-1)


def rollout_message(job, outcome, strategy, stamp_ns, n_dof):
    n_steps = 0 if outcome.t is None else len(outcome.t)
    return types.make(
        types.ROLLOUT, stamp=stamp_ns, update=job.update, index=job.index, strategy=strategy,
        r=job.parameters.shape[0], status=outcome.status, detail=outcome.detail, worker=outcome.worker,
        n_dof=n_dof, n_steps=n_steps, parameters=_flat(job.parameters), noise=_flat(job.noise),
        theta=_flat(job.theta), theta_e=_flat(job.theta_e), t=_flat(outcome.t), q=_flat(outcome.q),
        qd=_flat(outcome.qd), qdd=_flat(outcome.qdd), effort=_flat(outcome.effort), cost=_flat(outcome.costs),
        total_cost=float(np.sum(outcome.costs)) if outcome.costs is not None else float("nan"))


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


def write_rollouts(writer, jobs, outcomes, strategy, stamp_ns, n_dof):
    """Write the rollouts and hand them to the operating system: they survive this process being killed.
    They reach the disk itself (``fsync``) with the update that uses them, :func:`write_update`."""
    for job, outcome in zip(jobs, outcomes):
        writer.write(ROLLOUTS_TOPIC, types.ROLLOUT, rollout_message(job, outcome, strategy, stamp_ns, n_dof),
                     stamp_ns)
    writer.flush(sync=False)


def write_update(writer, record, stamp_ns):
    """Write the update record and ``fsync`` the bag: it and all its rollouts survive a power loss."""
    writer.write(UPDATES_TOPIC, types.UPDATE, update_message(record, stamp_ns), stamp_ns)
    writer.flush()
