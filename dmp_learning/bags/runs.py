"""A learning run read back from its bags: update records, rollouts, the noise-free policy (ROS-free).

A run resumed after a crash has several rollout bags (``rollouts``, ``rollouts.1``, ...); :func:`run_bags`
finds them all in a run folder.  :func:`load_run` reads the ``/run_config`` and ``/updates`` records (small
messages, each in its own MCAP chunk), never the rollouts; :func:`rollouts_of` reads one update's rollouts
through the index.  The replay node, ``dmp-learning analyse`` and ``compare`` read runs with these.

A Rollout record keeps all, part or none of its executed trajectory (``records.RECORD_CHOICES``):
:func:`executed` gives what it holds, with the velocities and accelerations recomputed from the positions
when they were not recorded, and :func:`has_trajectory` says whether there is one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from . import records
from .reader import Bag


def run_bags(path):
    """The bag(s) of ``path``: itself if it is a bag, else the ``rollouts*`` bags of a run folder, in order."""
    path = Path(path)
    if (path / "metadata.yaml").is_file() or path.suffix in (".mcap", ".db3") or sorted(path.glob("*.mcap")):
        return [path]
    bags = sorted(p for p in path.glob("rollouts*") if p.is_dir())
    bags.sort(key=lambda p: int(p.suffix[1:]) if p.suffix[1:].isdigit() else 0)
    if not bags:
        raise ValueError(f"{str(path)!r} is not a bag: expected a rosbag2 folder (metadata.yaml with .mcap or "
                         f".db3 files), an .mcap or .db3 file, or a run folder holding rollouts/")
    return bags


@dataclass
class RunData:
    """The update records of a learning run, one entry per record ``u`` = 0, 1, ...

    ``cost[u]`` is the noise-free policy's cost after ``u`` updates (0: the initial policy), executed during
    update ``u + 1``; ``r[u]``, ``dropped[u]``, ``k_co[u]`` and ``covariance[u]`` are the state once that
    update is done, i.e. after ``u + 1`` updates.  :attr:`r_policy` and :attr:`drops` restate r in the
    cost's count (the learner's summary uses the same).
    """

    config: dict
    update: np.ndarray
    cost: np.ndarray
    r: np.ndarray
    dropped: np.ndarray
    rollout_costs: list
    covariance: list
    k_co: list
    stamps: np.ndarray = None          # log time (ns) of each update's records; its rollouts share it
    bags: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    logged_rollouts: int = 0           # Rollout records in the bags (from their index; none is read)

    @property
    def n_updates(self):
        return int(self.update.max()) if self.update.size else 0

    @property
    def r_policy(self):
        """r of the policy whose cost is ``cost[u]`` (after ``u`` updates); CMU drops one column at a time."""
        if not self.r.size:
            return self.r
        return np.concatenate([[self.r[0] + int(self.dropped[0])], self.r[:-1]])

    @property
    def drops(self):
        """``(n, r)`` for every CMU drop: the ``n``-th update (counted from 1) left r columns."""
        return [(int(u), int(r)) for u, r in changes(self.update, self.r_policy)[1:]]


def load_run(path):
    """:class:`RunData` of a run folder or rollouts bag; ValueError if it holds no learning records.

    A run that has not finished an update (a run configuration and perhaps some rollouts, but no update
    record) gives a RunData without updates (``update.size == 0``).
    """
    bags = [Bag(p) for p in run_bags(path)]
    config, rows, warnings, started, n_rollouts = {}, {}, [], False, 0
    for bag in bags:
        warnings += bag.warnings
        n_rollouts += bag.counts.get(records.ROLLOUTS_TOPIC, 0)
        started |= any(t in bag.types for t in (records.RUN_CONFIG_TOPIC, records.ROLLOUTS_TOPIC))
        if records.RUN_CONFIG_TOPIC in bag.types and not config:
            config = next((yaml.safe_load(m.yaml) for *_, m in bag.messages([records.RUN_CONFIG_TOPIC])), None) or {}
        if records.UPDATES_TOPIC not in bag.types:
            continue
        for _, _, stamp, m in bag.messages([records.UPDATES_TOPIC]):
            rows[int(m.update)] = (m, stamp, bag)         # a resumed run repeats nothing, but keep the last
    if not rows and not started:
        raise ValueError(f"{path} holds no learning records (no {records.UPDATES_TOPIC} topic); it has: "
                         f"{', '.join(sorted({t for b in bags for t in b.topics})) or 'no topics'}")
    ms = [rows[u][0] for u in sorted(rows)]
    run = RunData(config=config, update=np.array([m.update for m in ms], dtype=int),
                   cost=np.array([m.noise_free_cost for m in ms], dtype=float),
                   r=np.array([m.r for m in ms], dtype=int),
                   dropped=np.array([bool(m.dropped) for m in ms], dtype=bool),
                   rollout_costs=[np.asarray(m.rollout_costs) for m in ms],
                   covariance=[np.asarray(m.covariance_diag) for m in ms],
                   k_co=[np.asarray(m.k_co).reshape(m.n_dof, m.r) for m in ms],
                  stamps=np.array([rows[u][1] for u in sorted(rows)], dtype=np.int64), bags=[b.path for b in bags],
                  warnings=warnings, logged_rollouts=n_rollouts)
    run._bag_of = {u: rows[u][2] for u in rows}
    return run


def rollouts_of(run, update):
    """The Rollout records of one update.

    Read through the index (only that update's chunks: its rollouts share the Update record's log time);
    after a resumed crash some of them sit in the interrupted run's bag segment under another time, and those
    bags are then scanned.
    """
    where = np.flatnonzero(run.update == update)
    if not where.size:
        have = f"updates {int(run.update[0])}..{int(run.update[-1])}" if run.update.size else "no update record"
        raise ValueError(f"update {update} is not in the run ({have})")
    i = int(where[0])
    bag, stamp = run._bag_of[int(update)], int(run.stamps[i])
    found = {int(m.index): m for *_, m in bag.messages([records.ROLLOUTS_TOPIC], start=stamp, stop=stamp + 1)
             if int(m.update) == int(update)}
    expected = len(run.rollout_costs[i]) + 1
    if len(found) < expected:
        for path in run.bags:
            other = Bag(path)
            if path == bag.path or records.ROLLOUTS_TOPIC not in other.types:
                continue
            for *_, m in other.messages([records.ROLLOUTS_TOPIC]):
                if int(m.update) == int(update):
                    found.setdefault(int(m.index), m)
    return [found[k] for k in sorted(found)]


class Executed(NamedTuple):
    """The executed trajectory of a Rollout record, arrays of shape (n_steps, n_dof) (``t``: (n_steps,)).

    ``recomputed`` is True when ``qd`` and ``qdd`` were not in the record but estimated from ``q``
    (:func:`executed`); ``effort`` is None when the record holds none.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    effort: np.ndarray
    recomputed: bool


def has_trajectory(rollout):
    """Whether a Rollout record holds its executed times and positions (not when it was not executed, or was
    recorded without its trajectory: ``rollout_record: noise_free`` keeps only the noise-free rollouts')."""
    n, d = int(rollout.n_steps), int(rollout.n_dof)
    return n > 0 and np.size(rollout.t) == n and np.size(rollout.q) == n * d


def _no_trajectory(rollout):
    why = ("it was not executed" if rollout.status != "ok" or not int(rollout.n_steps)
           else "the run recorded the trajectories of its noise-free rollouts only (rollout_record: noise_free)")
    return ValueError(f"rollout {int(rollout.index)} of update {int(rollout.update)} holds no trajectory: {why}")


def trajectory(rollout):
    """``(t, q)`` of an executed rollout record, q of shape (n_steps, n_dof); ValueError if it holds none."""
    if not has_trajectory(rollout):
        raise _no_trajectory(rollout)
    n, d = int(rollout.n_steps), int(rollout.n_dof)
    return np.asarray(rollout.t, dtype=float), np.asarray(rollout.q, dtype=float).reshape(n, d)


def executed(rollout, window=None):
    """:class:`Executed` of a Rollout record; ValueError if it holds no trajectory (:func:`has_trajectory`).

    Velocities and accelerations that the record does not hold (``rollout_record: positions``, or a worker
    that reports positions only) are recomputed from the positions: on a uniform time grid by the
    Savitzky-Golay differentiator that the fit uses (:func:`dmp_learning.core.dmp.differentiate`, cubic,
    ``window`` samples, by default the odd number nearest 0.05 s), on a non-uniform one from the cubic spline
    through the samples.
    """
    t, q = trajectory(rollout)
    n, d = q.shape
    arrays = [np.asarray(getattr(rollout, name), dtype=float) for name in ("qd", "qdd", "effort")]
    qd, qdd, effort = (a.reshape(n, d) if a.size == n * d else None for a in arrays)
    recomputed = qd is None or qdd is None
    if recomputed:
        qd_est, qdd_est = derivatives(t, q, window)
        qd = qd_est if qd is None else qd
        qdd = qdd_est if qdd is None else qdd
    return Executed(t, q, qd, qdd, effort, recomputed)


def derivatives(t, q, window=None):
    """Velocities and accelerations (n, d) of positions ``q`` (n, d) sampled at times ``t`` (n,), as
    :func:`executed` recomputes them."""
    from scipy.interpolate import CubicSpline

    from ..core.dmp import differentiate

    if t.size < 5:
        raise ValueError(f"cannot recompute velocities from {t.size} samples: at least 5 are needed")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if np.max(np.abs(np.diff(t) - dt)) <= 1e-6 * dt:
        return differentiate(q, dt, window)
    spline = CubicSpline(t, q, axis=0)
    return spline(t, 1), spline(t, 2)


def noise_free(run, update):
    """What the noise-free policy of ``update`` did, from its logged Rollout record: a dict with ``update``,
    ``status`` ("ok", "refused", "failed", or "not logged"), ``detail``, ``cost`` (total, NaN unless
    executed), ``terms`` ({name: total over the steps}) and ``errors`` ({name: metres}), and ``record``.

    The noise-free rollout's index is the number of the update's explorations (it follows them).  Terms and
    errors are ``{}`` when they were not logged (a bag written before they were, or a rollout not executed).
    """
    i = int(np.flatnonzero(run.update == update)[0])
    k = len(run.rollout_costs[i])
    record = next((m for m in rollouts_of(run, update) if int(m.index) == k), None)
    if record is None:
        return {"update": int(update), "status": "not logged", "detail": "", "cost": float("nan"), "terms": {},
                "errors": {}, "record": None}
    ok = record.status == "ok"
    return {"update": int(update), "status": str(record.status), "detail": str(record.detail),
            "cost": float(run.cost[i]) if ok else float("nan"),
            "terms": {n: float(np.sum(v)) for n, v in records.rollout_terms(record).items()} if ok else {},
            "errors": records.rollout_errors(record) if ok else {}, "record": record}


def before_after(run):
    """:func:`noise_free` of the first and of the last update record, or ``(None, None)`` without updates."""
    if not run.update.size:
        return None, None
    return noise_free(run, int(run.update[0])), noise_free(run, int(run.update[-1]))


def rollout_statuses(run):
    """{(status, detail): count} over every Rollout record of the run's bags (reads them all)."""
    from collections import Counter

    counts = Counter()
    for path in run.bags:
        bag = Bag(path)
        if records.ROLLOUTS_TOPIC in bag.types:
            for *_, m in bag.messages([records.ROLLOUTS_TOPIC]):
                counts[str(m.status), str(m.detail)] += 1
    return dict(counts)


def changes(updates, values):
    """``(update, value)`` wherever ``values`` changes along ``updates`` (the first one included)."""
    out, last = [], None
    for u, v in zip(updates, values):
        if v != last:
            out.append((u, v))
            last = v
    return out
