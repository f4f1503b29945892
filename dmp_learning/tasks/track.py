"""Path tracking: follow a time-indexed target path of the tool or of the joints, given as a file (ROS-free core).

Sources (settings of the learner's ``task:=track``)
    ``file``: a CSV file with a header row naming its columns, in any order: ``t`` (s) and either ``x, y, z``
    (the tool, m, in the robot's base frame; ``x, y`` for a planar ``kinematics``) or joint names (rad; matched
    by name with the model's joints, any subset of them).  Lines starting with ``#`` are comments.
    ``bag`` (+ ``topic``): a rosbag2 folder, ``.mcap`` or ``.db3`` file, read with
    :mod:`dmp_learning.bags.reader`.  A ``sensor_msgs/msg/JointState`` topic gives a joint-space path (the
    model's joints that the messages carry); a ``geometry_msgs/msg/PoseStamped`` (its position) or
    ``geometry_msgs/msg/PointStamped`` topic a tool path.
    Times are the header stamps (the log time where a stamp is zero).  Without ``topic`` the bag's only
    JointState, PoseStamped or PointStamped topic is used (``/joint_states`` first).
Time
    The motion's ``t = 0`` is the file's time ``start`` (default: its first time), and the target at each step of
    the DMP's grid is the path interpolated linearly at ``start + t``.  Grid times beyond the path's last time
    (by more than half a grid step) are an error, unless ``outside: clamp``, which holds the last sample (and
    the first, for a ``start`` before the file's first time).
Immediate cost per step::

    J_i = weight * |e_i|^2 + accel_weight * sum_j w_j qdd_cmd_ij^2

with ``e_i`` the tool's distance from the target (m; forward kinematics of the *executed* ``q``) or the tracked
joints' difference from theirs (rad).  Terms ``"track"`` and ``"accel"``; errors ``"rms"`` and ``"max"`` of
``|e_i|`` over the steps (m), named ``"rms (rad)"`` and ``"max (rad)"`` for a joint-space path.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..core.validation import choice, finite_array, increasing_times, non_negative
from .base import Evaluation, Task
from .common import (AccelPenalty, check_joint_weights, check_settings, commanded_accelerations, positions,
                     robot_kinematics, tool_kinematics)

#: Default weight of the tracking term: m^-2 (errors count in cm^2) or rad^-2.
WEIGHT = 1e4
#: Default weight (s^4/rad^2) of the acceleration term (the circle task's).
ACCEL_WEIGHT = 4.0
OUTSIDE = ("error", "clamp")
SPACES = ("tool", "joint")
POSE_TYPES = {"geometry_msgs/msg/PoseStamped": lambda m: m.pose.position,
              "geometry_msgs/msg/PointStamped": lambda m: m.point}
JOINT_STATE = "sensor_msgs/msg/JointState"
TOOL_COLUMNS = ("x", "y", "z")


class TrackTask(Task):
    """Follow ``targets`` (N, D) on the grid: the tool's positions (``space="tool"``) or joints ``joints``.

    Parameters
    ----------
    grid : array_like (N,)
        The DMP's time grid (s).
    targets : array_like (N, D)
        Target per step: tool positions (m, D = 2 or 3) or joint positions (rad) of the joints ``joints``.
    space : {"tool", "joint"}
    joints : sequence of int
        For ``space="joint"``: the columns of ``q`` the targets are for.
    weight, accel_weight, joint_weights
        See the module docstring.
    kinematics : callable, optional
        ``q -> positions`` for the tool (default: the end-effector frame of ``robot``).
    robot : RobotModel, optional
    source : str
        Where the path came from, for :meth:`describe`.
    """

    name = "track"
    batched = True
    SETTINGS = ("file", "bag", "topic", "start", "outside", "weight", "accel_weight", "joint_weights", "frame",
                "kinematics")

    def __init__(self, grid, targets, space="tool", joints=None, weight=WEIGHT, accel_weight=ACCEL_WEIGHT,
                 joint_weights=None, kinematics=None, robot=None, source="", joint_names=None):
        self.grid = increasing_times(grid, "grid")
        self.space = choice(space, "space", SPACES)
        self.targets = finite_array(targets, "targets", shape=(self.grid.size, None))
        self.robot = robot
        if self.space == "tool":
            if self.targets.shape[1] not in (2, 3):
                raise ValueError(f"targets of the tool must be 2-D or 3-D positions, got {self.targets.shape[1]}")
            self.kinematics = robot_kinematics(robot) if kinematics is None else kinematics
            self.joints = None
        else:
            self.kinematics = None
            self.joints = np.asarray(joints if joints is not None else range(self.targets.shape[1]), dtype=int)
            if self.joints.size != self.targets.shape[1]:
                raise ValueError(f"joints must give the column of q of each of the {self.targets.shape[1]} "
                                 f"target joints, got {self.joints.size}")
        self.weight = non_negative(weight, "weight")
        self.accel = AccelPenalty(accel_weight, joint_weights)
        self.source = str(source)
        self.joint_names = None if joint_names is None else list(joint_names)

    @property
    def times(self):
        return self.grid

    @property
    def n_steps(self):
        return self.grid.size

    @property
    def units(self):
        return "m" if self.space == "tool" else "rad"

    # ----------------------------------------------------------------------------------------------------------
    @classmethod
    def from_params(cls, context, **params):
        """The task of the learner: the path of ``file`` (CSV) or of ``bag``/``topic`` on ``context``'s grid.

        Settings: ``file`` or ``bag`` (+ ``topic``), ``start`` (s), ``outside`` (``error`` or ``clamp``),
        ``weight``, ``accel_weight``, ``joint_weights``, ``frame`` (the robot's frame for a tool path, default its
        end-effector frame), ``kinematics`` (``"package.module:function"``, instead of ``frame``).
        """
        check_settings(cls.name, params, cls.SETTINGS)
        if context.times is None:
            raise ValueError("task 'track' needs the model's time grid (TaskContext.from_dmp)")
        file, bag = params.pop("file", None), params.pop("bag", None)
        topic = params.pop("topic", None)
        if (file is None) == (bag is None):
            raise ValueError("task 'track' needs exactly one of the settings file (a CSV path) or bag (+ topic)")
        if file is not None and topic is not None:
            raise ValueError("task 'track': topic goes with bag, not with file")
        names = list(context.joint_names or (context.robot.joint_names if context.robot is not None else []))
        if file is not None:
            t, columns, values = read_csv(file)
            space, columns, values = _split_columns(columns, values, names, f"file {file}")
            source = f"file {file}"
        else:
            t, space, columns, values, topic = read_bag(bag, topic, names)
            source = f"bag {bag} topic {topic}"
        targets = resample_path(t, values, context.times, params.pop("start", None),
                                params.pop("outside", "error"), source)
        kin, frame = params.pop("kinematics", None), params.pop("frame", None)
        kw = {}
        if space == "tool":
            kin = tool_kinematics(cls.name, kin, frame, context.robot)
            kw["kinematics"] = kin
            if context.q_initial is not None:
                got = np.shape(kin(np.asarray(context.q_initial)[0]))
                if got != (targets.shape[1],):
                    raise ValueError(f"task 'track': the path of {source} is {targets.shape[1]}-D "
                                     f"({', '.join(columns)}) but the kinematics give positions of shape {got}")
        else:
            if kin is not None or frame is not None:
                raise ValueError("task 'track': frame and kinematics are for a tool path, not a joint-space one")
            kw["joints"] = [names.index(c) for c in columns]
            kw["joint_names"] = columns
        check_joint_weights(cls.name, params, context)
        return cls(context.times, targets, space=space, robot=context.robot, source=source, **kw, **params)

    # ----------------------------------------------------------------------------------------------------------
    def errors_of(self, q):
        """``|e_i|^2`` per step, (N,) or (K, N), of executed positions ``q``."""
        if self.space == "tool":
            actual = np.asarray(self.kinematics(q), dtype=float)
        else:
            actual = q[..., self.joints]
        return np.sum((actual - self.targets) ** 2, axis=-1)

    def evaluate(self, rollout):
        """Terms ``track`` and ``accel``; errors ``rms``, ``max`` (m) or ``rms (rad)``, ``max (rad)``."""
        q = positions(rollout, self.n_steps)
        if self.space == "joint" and q.shape[-1] <= int(self.joints.max()):
            raise ValueError(f"q has {q.shape[-1]} joints but the target path is for joint column "
                             f"{int(self.joints.max())}")
        qdd = commanded_accelerations(rollout)
        if qdd.shape != q.shape:
            raise ValueError(f"qdd_cmd must have the shape of q, {q.shape}, got {qdd.shape}")
        e2 = self.errors_of(q)
        suffix = "" if self.space == "tool" else " (rad)"
        errors = {"rms" + suffix: np.sqrt(np.mean(e2, axis=-1)), "max" + suffix: np.sqrt(np.max(e2, axis=-1))}
        if q.ndim == 2:
            errors = {k: float(v) for k, v in errors.items()}
        return Evaluation.of({"track": self.weight * e2, "accel": self.accel(qdd)}, errors)

    def describe(self):
        what = "tool path" if self.space == "tool" else f"joint path of {', '.join(self.joint_names or [])}"
        return (f"track: {what} from {self.source or 'given targets'}, weight {self.weight:g}, "
                f"accel_weight {self.accel.weight:g}")


# ---------------------------------------------------------------------------------------------------- reading
def read_csv(path):
    """``(t, columns, values)`` of a CSV path file: times (M,), the other columns' names and values (M, C)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"task 'track': file {str(path)!r} cannot be read ({exc.strerror or exc})") from exc
    rows = [(n + 1, row) for n, row in enumerate(csv.reader(text.splitlines()))
            if row and not row[0].lstrip().startswith("#") and any(c.strip() for c in row)]
    if not rows:
        raise ValueError(f"task 'track': file {path} is empty; expected a header (t,x,y,z or t,<joint names>)")
    header = [c.strip() for c in rows[0][1]]
    if "t" not in header:
        raise ValueError(f"task 'track': file {path} must have a column t (s) in its header, got {','.join(header)}")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise ValueError(f"task 'track': file {path} names column(s) {', '.join(dup)} more than once")
    data = []
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise ValueError(f"task 'track': file {path} line {line} has {len(row)} values for {len(header)} columns")
        try:
            data.append([float(c) for c in row])
        except ValueError as exc:
            raise ValueError(f"task 'track': file {path} line {line} holds a value that is not a number "
                             f"({exc})") from exc
    if len(data) < 2:
        raise ValueError(f"task 'track': file {path} must hold at least 2 rows of samples, got {len(data)}")
    data = np.array(data)
    it = header.index("t")
    t = _times(data[:, it], f"file {path}")
    columns = [c for c in header if c != "t"]
    values = data[:, [header.index(c) for c in columns]]
    if not np.all(np.isfinite(values)):
        raise ValueError(f"task 'track': file {path} holds NaN or infinite values")
    return t, columns, values


def _times(t, source):
    t = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError(f"task 'track': the times of {source} must be finite")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise ValueError(f"task 'track': the times of {source} must be strictly increasing: sample {i + 2} "
                         f"(t = {float(t[i + 1]):g} s) does not follow sample {i + 1} (t = {float(t[i]):g} s)")
    return t


def _split_columns(columns, values, joint_names, source):
    """``(space, columns, values)`` in a fixed order: x, y[, z] for the tool, the model's order for joints."""
    cols = set(columns)
    if cols and cols <= set(TOOL_COLUMNS) and {"x", "y"} <= cols:
        order = [c for c in TOOL_COLUMNS if c in cols]
        return "tool", order, values[:, [columns.index(c) for c in order]]
    unknown = [c for c in columns if c not in joint_names]
    if not columns or unknown:
        raise ValueError(f"task 'track': {source} must have the columns t,x,y,z (the tool) or t and joint names "
                         f"({', '.join(joint_names) or 'the model has none'}); unknown column(s): "
                         f"{', '.join(unknown) or 'none besides t'}")
    order = [n for n in joint_names if n in cols]
    return "joint", order, values[:, [columns.index(c) for c in order]]


def read_bag(path, topic, joint_names):
    """``(t, space, columns, values, topic)`` of a path in a bag (see the module docstring)."""
    from ..bags.reader import Bag, joint_states

    try:
        bag = Bag(path)
    except (ValueError, OSError) as exc:
        raise ValueError(f"task 'track': bag {path}: {exc}") from exc
    usable = [t for t, m in bag.types.items() if m == JOINT_STATE or m in POSE_TYPES]
    if topic is None:
        if "/joint_states" in usable:
            topic = "/joint_states"
        elif len(usable) == 1:
            topic = usable[0]
        else:
            raise ValueError(f"task 'track': bag {path} has {len(usable) or 'no'} JointState/PoseStamped/"
                             f"PointStamped topics ({', '.join(sorted(usable)) or 'none'}); name one with topic")
    msgtype = bag.types.get(topic)
    if msgtype is None:
        raise ValueError(f"task 'track': topic {topic!r} is not in bag {path}; it has: {', '.join(bag.topics)}")
    source = f"bag {path} topic {topic}"
    if msgtype == JOINT_STATE:
        t, names, q, _, _ = joint_states(bag, topic)
        present = [n for n in joint_names if n in names]
        if not present:
            raise ValueError(f"task 'track': {source} carries none of the model's joints "
                             f"({', '.join(joint_names)}); it has {', '.join(names)}")
        return _times(t, source), "joint", present, q[:, [names.index(n) for n in present]], topic
    if msgtype not in POSE_TYPES:
        raise ValueError(f"task 'track': {source} is {msgtype}; expected sensor_msgs/msg/JointState, "
                         f"geometry_msgs/msg/PoseStamped or geometry_msgs/msg/PointStamped")
    from ..bags.types import stamp_ns

    get = POSE_TYPES[msgtype]
    stamps, points = [], []
    for _, _, log_ns, msg in bag.messages([topic]):
        header_ns = stamp_ns(msg.header.stamp)
        p = get(msg)
        stamps.append(header_ns if header_ns else log_ns)
        points.append((p.x, p.y, p.z))
    if len(points) < 2:
        raise ValueError(f"task 'track': {source} holds {len(points)} message(s); a path needs at least 2")
    stamps = np.asarray(stamps, dtype=np.int64)
    values = np.array(points, dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"task 'track': {source} holds NaN or infinite positions")
    return _times((stamps - stamps[0]) * 1e-9, source), "tool", list(TOOL_COLUMNS), values, topic


def resample_path(t, values, grid, start=None, outside="error", source="the path"):
    """The path ``values`` (M, D) at times ``t`` (M,) interpolated linearly at ``start + grid`` -> (N, D).

    ``start`` defaults to ``t[0]``.  Grid times beyond the path by more than half a grid step raise a one-line
    ValueError unless ``outside="clamp"`` (hold the end samples).
    """
    t = increasing_times(t, "t")
    grid = increasing_times(grid, "grid")
    values = finite_array(values, "values", shape=(t.size, None))
    choice(outside, "outside", OUTSIDE)
    start = float(t[0]) if start is None else _number(start, "start")
    want = start + grid
    half = 0.5 * float(np.min(np.diff(grid)))
    if outside == "error" and (want[0] < t[0] - half or want[-1] > t[-1] + half):
        raise ValueError(f"task 'track': {source} covers t = {t[0]:g} .. {t[-1]:g} s but the motion needs "
                         f"{want[0]:g} .. {want[-1]:g} s; give a longer path, another start, or outside: clamp")
    return np.stack([np.interp(want, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def _number(value, name):
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number (s), got {value!r}") from exc
    if not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number (s), got {value!r}")
    return value
