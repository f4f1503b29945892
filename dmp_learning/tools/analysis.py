"""Reading learning runs and demonstrations back from bags for reports (ROS-free; rosbags / mcap only).

Only what a command needs is read: ``info`` touches ``/run_config``, ``/recording_info`` and ``/updates``
(small messages, each in its own MCAP chunk), never the rollouts.  A run resumed after a crash has several
rollout bags (``rollouts``, ``rollouts.1``, ...); :func:`run_bags` finds them all in a run folder.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from ..bags import records, types
from ..bags.reader import Bag
from .experiments.report import fmt_cost


def run_bags(path):
    """The bag(s) of ``path``: itself if it is a bag, else the ``rollouts*`` bags of a run folder, in order."""
    path = Path(path)
    if (path / "metadata.yaml").is_file() or path.suffix == ".mcap" or sorted(path.glob("*.mcap")):
        return [path]
    bags = sorted(p for p in path.glob("rollouts*") if p.is_dir())
    bags.sort(key=lambda p: int(p.suffix[1:]) if p.suffix[1:].isdigit() else 0)
    if not bags:
        raise ValueError(f"{str(path)!r} is not a bag: expected a rosbag2 folder (metadata.yaml with .mcap or "
                         f".db3 files), an .mcap file, or a run folder holding rollouts/")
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
        return [(int(u), int(r)) for u, r in _changes(self.update, self.r_policy)[1:]]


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
    after a resumed crash some of them sit in the previous session's bag under another time, and those bags
    are then scanned.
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


def trajectory(rollout):
    """``(t, q)`` of an executed rollout record, q of shape (n_steps, n_dof)."""
    n, d = int(rollout.n_steps), int(rollout.n_dof)
    return np.asarray(rollout.t), np.asarray(rollout.q).reshape(n, d)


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


def info_text(path):
    """The ``dmp-learning info`` report of a bag or run folder."""
    lines = []
    for p in run_bags(path):
        bag = Bag(p)
        lines.append(f"bag: {p}  ({bag.duration:.1f} s, {sum(bag.counts.values())} messages)")
        for topic in bag.topics:
            lines.append(f"  {topic:<28} {bag.types[topic]:<34} {bag.counts[topic]:>8}")
        for w in bag.warnings:
            lines.append(f"  warning: {w}")
        info_topics = [t for t, m in bag.types.items() if m == types.RECORDING_INFO]
        if info_topics:
            info = next(m for *_, m in bag.messages(info_topics[:1]))
            lines.append(f"  recording: robot {info.robot}, topic {info.topic}, joints {', '.join(info.joint_names)}, "
                         f"rate {info.rate:g} Hz ({info.note})")
        elif any(m == types.JOINT_STATE for m in bag.types.values()):
            topic = next(t for t, m in bag.types.items() if m == types.JOINT_STATE)
            first = next(m for *_, m in bag.messages([topic]))
            lines.append(f"  joint states on {topic}: joints {', '.join(first.name)}")
    try:
        run = load_run(path)
    except ValueError:
        return "\n".join(lines)
    c = run.config
    lines += ["learning run:",
              f"  robot {c.get('robot')}, task {c.get('task')}, strategy {c.get('strategy')}, coordination "
              f"{c.get('coordination_param', c.get('coordination'))}, variance {c.get('variance')}, CMA {c.get('cma')}"]
    if not run.update.size:
        lines.append(f"  no update finished yet: no update record, {run.logged_rollouts} rollout(s) logged")
    else:
        finite = np.isfinite(run.cost)
        lines += [f"  updates {run.n_updates} of {c.get('n_updates')}, {c.get('n_rollouts')} rollouts each "
                  f"({sum(len(x) for x in run.rollout_costs)} explorations logged)",
                  (f"  cost of the noise-free policy: initial {fmt_cost(run.cost[0])}, final "
                   f"{fmt_cost(run.cost[-1])}, best {np.nanmin(run.cost):.4g} at update "
                   f"{int(run.update[np.nanargmin(run.cost)])}" if finite.any()
                   else "  cost of the noise-free policy: never executed (no noise-free rollout was scored)"),
                  "  r after n updates: " + ", ".join(f"{int(r)} from n = {int(u)}"
                                                      for u, r in _changes(run.update, run.r_policy))]
        if finite.any() and not finite.all():
            lines.append(f"  the noise-free policy did not execute at update(s) "
                         f"{', '.join(str(int(u)) for u in run.update[~finite])}")
    if c:
        lines.append("  configuration: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    return "\n".join(lines)


def _changes(updates, values):
    out, last = [], None
    for u, v in zip(updates, values):
        if v != last:
            out.append((u, v))
            last = v
    return out


def export(bag_path, topic, fmt, out):
    """Write one topic's data as plain arrays: CSV (one row per message, flat fields) or npz (one array per
    field, stacked).  JointState fields are written per joint; array fields of records are flattened."""
    bag = Bag(bag_path)
    if topic not in bag.types:
        raise ValueError(f"topic {topic!r} not in {bag.path}; it has: {', '.join(bag.topics)}")
    fields, rows = None, []
    for _, msgtype, stamp, msg in bag.messages([topic]):
        flat = {"stamp_ns": stamp}
        flat.update(_flatten(msg))
        rows.append(flat)
    if not rows:
        raise ValueError(f"topic {topic} of {bag.path} has no messages")
    fields = list(rows[0])
    names = {f for f in fields if any(isinstance(r.get(f), list) for r in rows)}     # string arrays
    out = Path(out)
    if fmt == "npz":
        arrays = {}
        for f in fields:
            vals = [r.get(f) for r in rows]
            if f in names:
                lists = [v if isinstance(v, list) else [] for v in vals]
                if all(v == lists[0] for v in lists):                 # names: one copy when they do not change
                    arrays[f] = np.array(lists[0], dtype=str)
                else:                                                 # e.g. cost terms only on scored rollouts
                    arrays[f] = np.array([n for v in lists for n in v], dtype=str)
                    arrays[f + "_len"] = np.array([len(v) for v in lists])
            elif len({np.shape(v) for v in vals}) == 1:
                arrays[f] = np.array(vals)
            else:                                                 # ragged (e.g. k_co as r changes)
                arrays[f] = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in vals])
                arrays[f + "_len"] = np.array([np.size(v) for v in vals])
        np.savez(out, **arrays)
    elif fmt == "csv":
        import csv
        scalar = [f for f in fields if f not in names and np.ndim(rows[0][f]) == 0]
        vector = [f for f in fields if f not in names and np.ndim(rows[0][f]) == 1]
        width = {f: max(np.size(r.get(f, [])) for r in rows) for f in vector}    # ragged rows are padded
        joints = _joint_names(rows[0])
        header = scalar + [f"{f}[{joints[i] if joints and width[f] == len(joints) else i}]"
                           for f in vector for i in range(width[f])]
        with open(out, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for r in rows:
                cells = [r[f] for f in scalar]
                for f in vector:
                    v = list(np.ravel(r.get(f, [])))
                    cells += v + [""] * (width[f] - len(v))
                w.writerow(cells)
    else:
        raise ValueError(f"format must be csv or npz, got {fmt!r}")
    return out, len(rows), bag.warnings


def _joint_names(row):
    return [str(n) for n in row["name"]] if "name" in row else None


def _flatten(msg, prefix=""):
    out = {}
    for name in getattr(msg, "__slots__", None) or [k for k in vars(msg) if not k.startswith("_")]:
        if name.startswith("_") or name == "__msgtype__":
            continue
        value = getattr(msg, name)
        key = prefix + name
        if hasattr(value, "sec") and hasattr(value, "nanosec"):
            out[key] = int(value.sec) * 1_000_000_000 + int(value.nanosec)
        elif hasattr(value, "__slots__") or (hasattr(value, "__dict__") and not isinstance(value, (str, bytes))
                                             and not isinstance(value, np.ndarray)):
            out.update(_flatten(value, key + "."))
        elif isinstance(value, (list, tuple)) and value and isinstance(value[0], str):
            out[key] = list(value)
        else:
            out[key] = np.asarray(value) if isinstance(value, (list, tuple, np.ndarray)) else value
    return out


def logged_outcomes(folder, update, n_dof):
    """Executed rollouts of ``update`` already in the run folder's bags: {index: (noise, Outcome)}.

    Used when a learner resumes after a crash: those rollouts are reused, with the costs they were scored
    with (and the cost terms and distances, ``Outcome.terms`` / ``Outcome.errors``, None when the bag predates
    them), instead of being executed again.  Unclosed bags are read up to their last complete chunk.
    """
    from ..runtime.run import Outcome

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
            # qd, qdd, effort may be absent (a worker that reports positions only): None, as it sent them
            shape = lambda a: np.asarray(a, dtype=float).reshape(n, n_dof) if np.size(a) else None
            outcome = Outcome("ok", m.detail, m.worker, t=np.asarray(m.t, dtype=float), q=shape(m.q),
                              qd=shape(m.qd), qdd=shape(m.qdd), effort=shape(m.effort),
                              costs=np.asarray(m.cost, dtype=float))
            # the terms and distances it was scored with (None in a bag written before they were logged)
            outcome.terms = records.rollout_terms(m) or None
            outcome.errors = records.rollout_errors(m) or None
            found[int(m.index)] = (np.asarray(m.noise, dtype=float), outcome)
    return found
