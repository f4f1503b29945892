"""The safety gate: a reference that leaves the robot's limits is never sent to it (ROS-free).

What is checked, per joint and at every sample of a reference ``(t, q, qd, qdd)``:

position      within ``[lower + m R, upper - m R]`` (``R`` the joint's range; a continuous joint has none);
velocity      ``|qd| <= (1 - m) v_max``;
acceleration  ``|qdd| <= (1 - m) a_max``, and ``<= (1 - m) d_max`` where the joint slows down (``qd qdd < 0``);
jerk          ``|dqdd/dt| <= (1 - m) j_max``, from the differences of ``qdd`` between samples and the steps from
              rest into the first sample and back to rest after the last one, each over one sample period
              (the arm stands still before a reference and holds its last point after it);
torque        ``|tau| <= (1 - m) tau_max`` with ``tau = M(q) qdd + h(q, qd)``, the inverse dynamics of the
              robot's model (Pinocchio's rnea, rotor inertias included);
workspace     optionally, the position of one frame inside a box ``[low, high]`` (m, in the URDF's base frame).

``m`` is the ``margin``.  Anything non-finite fails.  A refused reference names the first violation in that
order of checks: the joint (or frame), the time, the value and the bound, in one line.

Where the limits come from (:meth:`Limits.from_robot`)
    position, velocity and effort: the URDF's ``<limit>``; a velocity or effort of 0 there means "not set".
    A ros2_control ``joint_limits`` file (:func:`load_joint_limits`) adds per-joint limits; where it and the
    URDF both give one, the tighter is used (the file never loosens the URDF).  Acceleration, deceleration
    and jerk, which a URDF cannot hold, come from the file, else from the ``acceleration_limit`` and
    ``jerk_limit`` defaults (deceleration: the acceleration limit).  A joint left without a velocity,
    acceleration, jerk or effort limit is refused when the gate is built, with the reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..robot.bounds import MARGIN, position_bounds

ACCELERATION_LIMIT = 10.0     # rad/s^2 for joints without their own; far above the demonstrations'
JERK_LIMIT = 1000.0           # rad/s^3 likewise: the acceleration default reached from rest in 10 ms

#: The keys of one joint's entry in a ros2_control ``joint_limits`` parameter block that the gate uses.
USED_KEYS = ("has_position_limits", "min_position", "max_position", "has_velocity_limits", "max_velocity",
             "has_acceleration_limits", "max_acceleration", "has_deceleration_limits", "max_deceleration",
             "has_jerk_limits", "max_jerk", "has_effort_limits", "max_effort")
#: Keys of that layout the gate accepts and does not use (wrap-around and soft limits act in the controller).
IGNORED_KEYS = ("angle_wraparound", "has_soft_limits", "k_position", "k_velocity", "soft_lower_limit",
                "soft_upper_limit")
_KINDS = ("velocity", "acceleration", "deceleration", "jerk", "effort")


class Refused(Exception):
    """A reference (or the weights that produced it) failed the safety gate; ``str()`` says why."""


@dataclass(frozen=True)
class Workspace:
    """A box the frame ``frame`` must stay in: ``low <= p <= high`` (m, per axis, URDF base frame)."""

    frame: str
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def of(cls, frame, low, high):
        """A checked box; ValueError naming the bad field."""
        box = []
        for name, value in (("workspace_min", low), ("workspace_max", high)):
            arr = np.asarray(value, dtype=float)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be three finite numbers [x, y, z] in metres, got {list(np.ravel(arr))}")
            box.append(arr)
        if not isinstance(frame, str) or not frame:
            raise ValueError(f"workspace_frame must name a frame of the robot, got {frame!r}")
        if np.any(box[0] >= box[1]):
            raise ValueError(f"workspace_min must be below workspace_max on every axis, got {box[0].tolist()} and "
                             f"{box[1].tolist()}")
        return cls(frame, box[0], box[1])


@dataclass(frozen=True)
class Limits:
    """Per-joint limits in the robot's joint order (see the module docstring).

    ``j_max``, ``d_max``, ``tau_max`` None: that check is not made (``d_max`` None: the acceleration limit
    holds for slowing down too).  ``robot`` (a :class:`~dmp_learning.robot.model.RobotModel`) is needed for the
    torque and workspace checks.  ``sources`` says, per kind of limit, where each joint's value came from.
    """

    joint_names: tuple
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    margin: float = MARGIN
    j_max: np.ndarray = None
    d_max: np.ndarray = None
    tau_max: np.ndarray = None
    robot: object = field(default=None, repr=False)
    workspace: Workspace = None
    sources: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_robot(cls, robot, acceleration_limit=ACCELERATION_LIMIT, margin=MARGIN, jerk_limit=JERK_LIMIT,
                   joint_limits=None, workspace=None):
        """The limits of ``robot``: its URDF's, a ``joint_limits`` file's (a path, or its parsed mapping from
        :func:`load_joint_limits`), the defaults ``acceleration_limit`` and ``jerk_limit`` for joints the file
        gives none (0: no default), and ``workspace`` (a :class:`Workspace` or None).

        Raises ValueError naming the joint and the missing limit, or the bad value.
        """
        if not 0 <= margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {margin!r}")
        for name, value in (("acceleration_limit", acceleration_limit), ("jerk_limit", jerk_limit)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0 (0: every joint needs its own), got {value!r}")
        origin = "no joint_limits file"
        if isinstance(joint_limits, (str, Path)):
            origin = f"joint_limits file {joint_limits}"
            joint_limits = load_joint_limits(joint_limits, robot.joint_names)
        elif joint_limits:
            origin = "joint_limits"
            joint_limits = _checked_entries(joint_limits, "joint_limits", robot.joint_names)
        joint_limits = joint_limits or {}
        names = list(robot.joint_names)
        q_lower, q_upper = np.array(robot.q_lower, float), np.array(robot.q_upper, float)
        found = {kind: np.full(len(names), np.inf) for kind in _KINDS}
        sources = {kind: [""] * len(names) for kind in _KINDS}
        urdf = {"velocity": _set_or_inf(robot.v_max), "effort": _set_or_inf(robot.tau_max)}
        defaults = {"acceleration": acceleration_limit, "jerk": jerk_limit}
        for i, joint in enumerate(names):
            entry = joint_limits.get(joint, {})
            if entry.get("has_position_limits"):
                q_lower[i] = max(q_lower[i], entry["min_position"])
                q_upper[i] = min(q_upper[i], entry["max_position"])
                if not q_lower[i] < q_upper[i]:
                    raise ValueError(f"joint_limits.{joint}: min_position/max_position leave no range inside the "
                                     f"URDF's ({q_lower[i]:g} .. {q_upper[i]:g})")
            for kind in _KINDS:
                given = entry.get(f"max_{kind}") if entry.get(f"has_{kind}_limits") else None
                candidates = []
                if kind in urdf and np.isfinite(urdf[kind][i]):
                    candidates.append((urdf[kind][i], "URDF"))
                if given is not None:
                    candidates.append((float(given), "joint_limits"))
                if not candidates and kind in defaults and defaults[kind] > 0:
                    candidates.append((float(defaults[kind]), f"{kind}_limit"))
                if not candidates and kind == "deceleration":
                    continue                                   # filled from the acceleration limit below
                if not candidates:
                    raise ValueError(_missing(joint, kind, origin))
                found[kind][i], sources[kind][i] = min(candidates, key=lambda c: c[0])
            if not np.isfinite(found["deceleration"][i]):
                found["deceleration"][i], sources["deceleration"][i] = found["acceleration"][i], "acceleration"
        if workspace is not None:
            robot.frame_id(workspace.frame)                     # ValueError listing the robot's frames
            _configuration(robot, np.zeros((1, robot.nv)))      # ValueError for joints it cannot map
        return cls(tuple(names), q_lower, q_upper, found["velocity"], found["acceleration"], float(margin),
                   j_max=found["jerk"], d_max=found["deceleration"], tau_max=found["effort"], robot=robot,
                   workspace=workspace, sources=sources)

    @property
    def position_bounds(self):
        return position_bounds(self.q_lower, self.q_upper, self.margin)

    def describe(self):
        """One line for a log: where each kind of limit comes from, and the workspace box."""
        parts = []
        for kind, per_joint in self.sources.items():
            counts = {}
            for source in per_joint:
                counts[source] = counts.get(source, 0) + 1
            parts.append(f"{kind} from " + ", ".join(f"{s} ({n})" for s, n in counts.items()))
        if self.workspace is not None:
            w = self.workspace
            parts.append(f"workspace: {w.frame} in [{', '.join(f'{v:g}' for v in w.low)}] .. "
                         f"[{', '.join(f'{v:g}' for v in w.high)}] m")
        return "; ".join(parts) + f"; margin {self.margin:g}"


def check(t, q, qd, qdd, limits):
    """Raise :class:`Refused` naming the first violation (joint, value, time, bound); return None if safe."""
    verdict = screen(t, np.asarray(q)[None], np.asarray(qd)[None], np.asarray(qdd)[None], limits)[0]
    if verdict is not None:
        raise Refused(verdict)


def screen(t, q, qd, qdd, limits):
    """The gate on K references of one time grid at once: ``q, qd, qdd`` of shape (K, N, n).

    Returns a list of K entries: None for a safe reference, else the one-line reason it is refused.  The
    inverse dynamics and the frame positions are computed for all accepted-so-far references together.
    """
    t = np.asarray(t, dtype=float)
    arrays = [np.asarray(a) for a in (q, qd, qdd)]
    n = len(limits.joint_names)
    for name, arr in zip(("position", "velocity", "acceleration"), arrays):
        if arr.ndim != 3 or arr.shape[1:] != (len(t), n):
            raise Refused(f"{name} reference has shape {arr.shape[1:]}, expected ({len(t)}, {n})")
    q, qd, qdd = (np.asarray(a, dtype=float) for a in arrays)
    verdicts = [None] * q.shape[0]
    for k in range(q.shape[0]):
        for name, arr in (("position", q[k]), ("velocity", qd[k]), ("acceleration", qdd[k])):
            if not np.all(np.isfinite(arr)):
                verdicts[k] = f"{name} reference has NaN or infinite values"
                break
    m = limits.margin
    low, high = limits.position_bounds
    kept = 1.0 - m
    tests = [("position", q, low, high, "rad", t),
             ("velocity", qd, -kept * limits.v_max, kept * limits.v_max, "rad/s", t),
             ("acceleration", qdd, -kept * limits.a_max, kept * limits.a_max, "rad/s^2", t)]
    if limits.d_max is not None:
        slowing = np.where(qd * qdd < 0, qdd, 0.0)
        tests.append(("deceleration", slowing, -kept * limits.d_max, kept * limits.d_max, "rad/s^2", t))
    if limits.j_max is not None and len(t) > 1:
        jerk, t_jerk = _jerk(t, qdd)
        tests.append(("jerk", jerk, -kept * limits.j_max, kept * limits.j_max, "rad/s^3", t_jerk))
    for name, arr, lo, hi, unit, times in tests:
        _first_violation(verdicts, name, arr, lo, hi, unit, times, limits)
    if limits.robot is not None and limits.tau_max is not None:
        todo = [k for k, v in enumerate(verdicts) if v is None]
        if todo:
            from ..robot.model import inverse_dynamics
            tau = np.full(q.shape, 0.0)
            with np.errstate(all="ignore"):
                tau[todo] = inverse_dynamics(limits.robot, _configuration(limits.robot, q[todo]), qd[todo],
                                             qdd[todo])
            _first_violation(verdicts, "torque", tau, -kept * limits.tau_max, kept * limits.tau_max, "N m", t,
                             limits, note="; inverse dynamics of the robot's model")
    if limits.robot is not None and limits.workspace is not None:
        todo = [k for k, v in enumerate(verdicts) if v is None]
        if todo:
            _workspace(verdicts, todo, t, q, limits)
    return verdicts


def load_joint_limits(path, joint_names=None):
    """The per-joint entries of a ros2_control ``joint_limits`` YAML file: ``{joint: {key: value}}``.

    The file holds ``joint_limits: {<joint>: {has_velocity_limits: true, max_velocity: 2.0, ...}}`` at its
    top level, or in one node's ``ros__parameters`` (a ROS parameters file).  Every entry is checked (see
    :func:`_checked_entries`); entries for joints not in ``joint_names`` (a gripper's) are kept but unused.
    ValueError naming the file, the joint and the key for anything else.
    """
    import yaml

    path = Path(path).expanduser()
    if not path.is_file():
        raise ValueError(f"joint_limits file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"joint_limits file {path} is not YAML: {' '.join(str(exc).split())}") from None
    blocks = []
    if isinstance(data, dict) and "joint_limits" in data:
        blocks.append(("joint_limits", data["joint_limits"]))
    elif isinstance(data, dict):
        for node, body in data.items():
            params = body.get("ros__parameters") if isinstance(body, dict) else None
            if isinstance(params, dict) and "joint_limits" in params:
                blocks.append((f"{node}.ros__parameters.joint_limits", params["joint_limits"]))
    if len(blocks) != 1:
        where = "none" if not blocks else ", ".join(b[0] for b in blocks)
        raise ValueError(f"joint_limits file {path} must hold one 'joint_limits:' mapping (at the top level or in "
                         f"one node's ros__parameters), found {where}")
    return _checked_entries(blocks[0][1], f"{path}: {blocks[0][0]}", joint_names)


# ---------------------------------------------------------------------------------------------------- helpers

def _checked_entries(block, where, joint_names=None):
    """``block`` checked: a mapping joint -> mapping of :data:`USED_KEYS` / :data:`IGNORED_KEYS`, ``has_*``
    booleans, ``max_*``/``min_*`` finite numbers (``max_*`` of velocity and beyond > 0), every ``has_*: true``
    with its values and no value without its ``has_*: true`` (ros2_control would ignore it silently)."""
    if not isinstance(block, dict) or not block:
        raise ValueError(f"{where} must map joint names to their limits, got {block!r}")
    out = {}
    for joint, entry in block.items():
        if not isinstance(entry, dict):
            raise ValueError(f"{where}.{joint} must be a mapping of limits, got {entry!r}")
        for key, value in entry.items():
            if key not in USED_KEYS + IGNORED_KEYS:
                raise ValueError(f"{where}.{joint}.{key} is not a joint_limits key; expected one of "
                                 f"{', '.join(USED_KEYS + IGNORED_KEYS)}")
            if key.startswith("has_") or key == "angle_wraparound":
                if not isinstance(value, bool):
                    raise ValueError(f"{where}.{joint}.{key} must be true or false, got {value!r}")
            elif key in USED_KEYS and (isinstance(value, bool) or not isinstance(value, (int, float))
                                       or not np.isfinite(value)):
                raise ValueError(f"{where}.{joint}.{key} must be a finite number, got {value!r}")
        for kind, keys in (("position", ("min_position", "max_position")),
                           *((k, (f"max_{k}",)) for k in _KINDS)):
            flag = entry.get(f"has_{kind}_limits")
            given = [k for k in keys if k in entry]
            if flag and len(given) != len(keys):
                raise ValueError(f"{where}.{joint}.has_{kind}_limits is true but {' and '.join(keys)} "
                                 f"{'is' if len(keys) == 1 else 'are'} not all given")
            if given and flag is None:
                raise ValueError(f"{where}.{joint}.{given[0]} is given without has_{kind}_limits: true "
                                 f"(ros2_control ignores it then); add has_{kind}_limits: true or remove it")
            if flag and kind != "position" and not entry[keys[0]] > 0:
                raise ValueError(f"{where}.{joint}.{keys[0]} must be > 0, got {entry[keys[0]]!r}")
            if flag and kind == "position" and not entry["min_position"] < entry["max_position"]:
                raise ValueError(f"{where}.{joint}: min_position must be below max_position, got "
                                 f"{entry['min_position']!r} and {entry['max_position']!r}")
        out[str(joint)] = dict(entry)
    if joint_names is not None and not set(out) & set(joint_names):
        raise ValueError(f"{where} names none of the robot's joints ({', '.join(joint_names)}); it has "
                         f"{', '.join(out)}")
    return out


def _missing(joint, kind, origin):
    why = {"velocity": "its URDF <limit velocity> is 0 or missing (0 means not set)",
           "effort": "its URDF <limit effort> is 0 or missing (0 means not set)",
           "acceleration": "URDFs hold none and acceleration_limit is 0",
           "jerk": "URDFs hold none and jerk_limit is 0"}[kind]
    unit = {"velocity": "rad/s", "effort": "N m", "acceleration": "rad/s^2", "jerk": "rad/s^3"}[kind]
    return (f"joint {joint} has no {kind} limit: {why}, and {origin} gives one; set joint_limits.{joint}."
            f"has_{kind}_limits: true and max_{kind} ({unit}) in a joint_limits file")


def _set_or_inf(values):
    values = np.array(values, dtype=float)
    values[~(values > 0)] = np.inf
    return values


def _jerk(t, qdd):
    """``dqdd/dt`` between consecutive samples of ``qdd`` (K, N, n), with the step from rest into the first
    sample and the step back to rest after the last, each over one sample period: shape (K, N + 1, n), and the
    time of each (the later sample's; the step to rest at the last sample's time plus one period)."""
    dt = np.diff(t)
    k, _, n = qdd.shape
    rest = np.zeros((k, 1, n))
    steps = np.diff(np.concatenate([rest, qdd, rest], axis=1), axis=1)
    periods = np.concatenate([[dt[0]], dt, [dt[-1]]])
    return steps / periods[None, :, None], np.concatenate([t, [t[-1] + dt[-1]]])


def _first_violation(verdicts, name, arr, lo, hi, unit, times, limits, note=""):
    """Fill ``verdicts[k]`` (still None) with the first sample of ``arr[k]`` outside ``[lo, hi]``."""
    bad = (arr < lo) | (arr > hi)
    for k in np.flatnonzero(bad.any(axis=(1, 2))):
        if verdicts[k] is not None:
            continue
        i, j = np.argwhere(bad[k])[0]
        value = arr[k, i, j]
        bound = hi[j] if value > hi[j] else lo[j]
        verdicts[k] = (f"{name} of {limits.joint_names[j]} is {value:.4g} {unit} at t = {times[i]:.3f} s, beyond "
                       f"the limit {bound:.4g} {unit} (margin {limits.margin:g} included{note})")


def _workspace(verdicts, todo, t, q, limits):
    from ..robot.model import frame_position

    box = limits.workspace
    p = frame_position(limits.robot, _configuration(limits.robot, q[todo]), box.frame)      # (K', N, 3)
    bad = (p < box.low) | (p > box.high)
    for row, k in enumerate(todo):
        if not bad[row].any():
            continue
        i, axis = np.argwhere(bad[row])[0]
        value = p[row, i, axis]
        side, bound = ("above", box.high[axis]) if value > box.high[axis] else ("below", box.low[axis])
        verdicts[k] = (f"workspace: {box.frame} is at ({', '.join(f'{v:.4g}' for v in p[row, i])}) m at t = "
                       f"{t[i]:.3f} s, its {'xyz'[axis]} = {value:.4g} m {side} the box's {bound:g} m")


def _configuration(robot, q):
    """Pinocchio configurations (..., nq) of joint positions ``q`` (..., nv): revolute and prismatic joints as
    they are, an unbounded revolute (continuous) joint as (cos, sin).  ValueError for other joints."""
    model = robot.model
    if model.nq == model.nv:
        return q
    out = np.empty(q.shape[:-1] + (model.nq,))
    for joint in model.joints[1:]:
        if joint.nq == joint.nv:
            out[..., joint.idx_q:joint.idx_q + joint.nq] = q[..., joint.idx_v:joint.idx_v + joint.nv]
        elif joint.nq == 2 and joint.nv == 1:
            out[..., joint.idx_q] = np.cos(q[..., joint.idx_v])
            out[..., joint.idx_q + 1] = np.sin(q[..., joint.idx_v])
        else:
            raise ValueError(f"the gate cannot map joint positions of a {joint.shortname()} joint to a "
                             f"configuration")
    return out
