"""The ``info`` and ``export`` commands: what a bag or run folder holds, and one topic as plain arrays (ROS-free).

Only what a command needs is read: ``info`` touches ``/run_config``, ``/recording_info`` and ``/updates``
(small messages, each in its own MCAP chunk), never the rollouts.  Reading a run back is
:mod:`dmp_learning.bags.runs`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..bags import types
from ..bags.reader import Bag
from ..bags.runs import changes, load_run, run_bags
from ..runtime.summary import fmt_cost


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
              f"  robot {c.get('robot')}, task {c.get('task')}, optimizer {c.get('optimizer', 'pi2')}, strategy "
              f"{c.get('strategy')}, coordination "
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
                                                      for u, r in changes(run.update, run.r_policy))]
        if finite.any() and not finite.all():
            lines.append(f"  the noise-free policy did not execute at update(s) "
                         f"{', '.join(str(int(u)) for u in run.update[~finite])}")
    if c:
        lines.append("  configuration: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    return "\n".join(lines)


def export(bag_path, topic, fmt, out):
    """Write one topic's data as plain arrays: CSV (one row per message, flat fields) or npz (one array per
    field, stacked).  JointState fields are written per joint; array fields of records are flattened."""
    bag = Bag(bag_path)
    if topic not in bag.types:
        raise ValueError(f"topic {topic!r} not in {bag.path}; it has: {', '.join(bag.topics)}")
    fields, rows = None, []
    for _, _msgtype, stamp, msg in bag.messages([topic]):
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
