"""The default posture and the SRDF's group states (see the package docstring)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ._catalogue import POSTURE_NAMES, WAM7_Q_WORK


def _mid_range(model):
    """The middle of each joint's position range; 0 (pinocchio's neutral) where a joint has no finite limits,
    the nearest limit where it has one."""
    q = pin.neutral(model)
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    for joint in model.joints[1:]:
        if joint.nq != joint.nv:
            continue
        for k in range(joint.idx_q, joint.idx_q + joint.nq):
            lo, hi = low[k], high[k]
            if np.isfinite(lo) and np.isfinite(hi) and lo <= hi:
                q[k] = 0.5 * (lo + hi)
            elif np.isfinite(lo) or np.isfinite(hi):
                q[k] = min(max(q[k], lo), hi)
    return q


def _srdf_postures(full, srdf):
    """The SRDF's reference configurations of ``full``, name -> configuration, in order of preference (the first
    of :data:`POSTURE_NAMES` present, then by name); empty if the file holds none or pinocchio cannot read it."""
    try:
        pin.loadReferenceConfigurations(full, str(srdf), False)
        postures = {entry.key(): np.array(entry.data()) for entry in full.referenceConfigurations}
    except Exception:                   # an SRDF of another robot, or one pinocchio cannot read: no posture
        return {}
    order = [n for n in POSTURE_NAMES if n in postures] + sorted(n for n in postures if n not in POSTURE_NAMES)
    return {n: postures[n] for n in order}


def _default_posture(name, full, model, srdf):
    """``(q_default, source, postures)``; see the docstring of :mod:`dmp_learning.robot.model`."""
    if name == "wam7" and model.nq == WAM7_Q_WORK.size:
        return WAM7_Q_WORK.copy(), "WAM working configuration q_c", {}
    mid = _mid_range(model)
    found = _srdf_postures(full, srdf) if srdf is not None else {}
    if not found:
        return mid, "middle of the joint ranges", {}
    low, high = model.lowerPositionLimit, model.upperPositionLimit
    bounded = low <= high
    postures = {}
    for state, q_full in found.items():
        q = mid.copy()
        for jid in range(1, model.njoints):
            joint, full_joint = model.joints[jid], full.joints[full.getJointId(model.names[jid])]
            q[joint.idx_q:joint.idx_q + joint.nq] = q_full[full_joint.idx_q:full_joint.idx_q + full_joint.nq]
        if np.all(np.isfinite(q)) and not np.any((q < low)[bounded] | (q > high)[bounded]):
            postures[state] = q
    state = next(iter(found))
    if state not in postures:
        return mid, f"middle of the joint ranges (SRDF group state {state!r} is outside the limits)", postures
    return postures[state], f"SRDF group state {state!r} ({Path(srdf).name})", postures
