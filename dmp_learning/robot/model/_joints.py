"""The model's degrees of freedom and their limits: the joints kept, the others locked, rotor inertias, limits."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...core.validation import finite_array
from ._catalogue import WAM7_ARMATURE


def _kept_joints(joints, all_joints, name):
    """``joints`` checked against the robot's: a non-empty list of distinct names of its joints."""
    listed = ", ".join(all_joints)
    try:
        given = None if isinstance(joints, str) else list(joints)
    except TypeError:
        given = None
    if given is None or not all(isinstance(j, str) for j in given):
        raise ValueError(f"joints must be a list of joint names of robot {name!r} ({listed}), got {joints!r}")
    joints = given
    if not joints:
        raise ValueError(f"joints must name at least one joint of robot {name!r} ({listed}), got none")
    unknown = [j for j in joints if j not in all_joints]
    if unknown:
        raise ValueError(f"joints {', '.join(unknown)} are not joints of robot {name!r}; its joints: {listed}")
    twice = sorted({j for j in joints if joints.count(j) > 1})
    if twice:
        raise ValueError(f"joints must name each joint once; {', '.join(twice)} listed twice")
    return joints


def _reduced(full, lock):
    """``(model, locked)``: ``full`` with the joints named in ``lock`` locked at their neutral value clipped into
    their limits (``pinocchio.buildReducedModel``), and ``{name: value}`` of those joints."""
    if not lock:
        return full, {}
    q_lock = pin.neutral(full)
    low, high = full.lowerPositionLimit, full.upperPositionLimit
    bounded = low <= high
    q_lock[bounded] = np.clip(q_lock[bounded], low[bounded], high[bounded])
    ids = [full.getJointId(j) for j in lock]
    locked = {}
    for j, jid in zip(lock, ids):
        joint = full.joints[jid]
        value = q_lock[joint.idx_q:joint.idx_q + joint.nq]
        locked[j] = float(value[0]) if joint.nq == 1 else value.tolist()
    return pin.buildReducedModel(full, ids, q_lock), locked


def _last_body_frame(model, last_joint=None):
    last_joint = model.njoints - 1 if last_joint is None else last_joint
    for frame in reversed(model.frames):
        if frame.type == pin.FrameType.BODY and frame.parentJoint == last_joint:
            return frame.name
    return model.frames[len(model.frames) - 1].name


def _set_armature(model, armature, wam_joints=None):
    """``armature=True``: the WAM's published values for the bundled WAM's joints that are kept (looked up by
    name, so a WAM with some joints locked gets each joint's own value), no change for other robots."""
    if armature is True:
        if wam_joints is not None:
            table = {f"wam_j{i + 1}": value for i, value in enumerate(WAM7_ARMATURE)}
            model.armature = np.array([table[j] for j in wam_joints])
        return
    if armature is False or armature is None:
        model.armature = np.zeros(model.nv)
        return
    model.armature = finite_array(armature, "armature", shape=(model.nv,)).copy()
    if np.any(model.armature < 0):
        raise ValueError("armature must be non-negative")


def _position_limits(model):
    """Per-DoF position limits (length nv); joints whose nq differs from nv (continuous, spherical) get +-inf."""
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    for joint in model.joints[1:]:
        if joint.nq == joint.nv:
            qs, vs = slice(joint.idx_q, joint.idx_q + joint.nq), slice(joint.idx_v, joint.idx_v + joint.nv)
            lower[vs] = model.lowerPositionLimit[qs]
            upper[vs] = model.upperPositionLimit[qs]
    return lower, upper


def _positive_or_inf(values):
    values = np.array(values, dtype=float)
    values[~(values > 0)] = np.inf
    return values
