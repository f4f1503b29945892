"""Pieces the built-in tasks share: settings checks, the acceleration penalty, kinematics, loading by name.

Acceleration penalty (:class:`AccelPenalty`)
    ``accel_weight * sum_j w_j qdd_j^2`` per timestep, on the *commanded* accelerations (``qdd_cmd``), with
    ``w_j = 1`` unless ``joint_weights`` are given; with ``normalise`` the sum is divided by ``sum_j w_j`` (a
    weighted mean over the joints, the form of Eq. 12).  Units: ``accel_weight`` in s^4/rad^2 when the cost is
    dimensionless per step.
"""
from __future__ import annotations

import importlib

import numpy as np

from ..core.validation import finite_array, non_negative


def one_line(exc):
    """The first non-empty line of an exception's text (its type name when it has none)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[0] if lines else type(exc).__name__


def check_settings(task, params, accepted):
    """Raise a one-line ValueError for a setting of ``task`` that is not in ``accepted``."""
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        plural = "s" if len(unknown) > 1 else ""
        raise ValueError(f"task {task!r}: unknown setting{plural} {', '.join(map(repr, unknown))} in "
                         f"task_params/task_file; accepted: {', '.join(accepted)}")


def load_object(spec, what):
    """The object named ``package.module:name``; one-line ValueErrors naming ``what`` (e.g. ``"task"``)."""
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ValueError(f"{what} must have the form 'package.module:Name', got {spec!r}")
    module_name, attr = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:      # ImportError, but also whatever the module itself raises while importing
        raise ValueError(f"{what} {spec!r}: module {module_name!r} cannot be imported "
                         f"({type(exc).__name__}: {one_line(exc)})") from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{what} {spec!r}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def tool_kinematics(task, kinematics, frame, robot):
    """The tool's kinematics from a task's settings: ``kinematics`` (``"package.module:function"`` or a callable
    q -> positions) or ``frame`` (a frame of ``robot``; default its end-effector frame), not both."""
    if kinematics is None:
        return robot_kinematics(robot, frame)
    if frame is not None:
        raise ValueError(f"task {task!r}: give frame or kinematics, not both")
    kin = load_object(kinematics, "kinematics") if isinstance(kinematics, str) else kinematics
    if not callable(kin):
        raise ValueError(f"task {task!r}: kinematics must name a callable q -> positions, got {type(kin).__name__}")
    return kin


def check_joint_weights(task, params, context):
    """At start, not at the first rollout: ``joint_weights`` must give one weight per joint of the model, in the
    robot's joint order (the learner puts the model in that order)."""
    weights, names = params.get("joint_weights"), list(context.joint_names or [])
    if weights is not None and names and np.size(weights) != len(names):
        raise ValueError(f"task {task!r}: joint_weights must hold one weight per joint ({len(names)}, in this order: "
                         f"{', '.join(names)}), got {np.size(weights)}")


class AccelPenalty:
    """``weight * sum_j w_j qdd_j^2 [/ sum_j w_j]`` per timestep (see the module docstring)."""

    def __init__(self, weight, joint_weights=None, normalise=False, n_joints=None, name="accel_weight"):
        self.weight = non_negative(weight, name)
        self.joint_weights = None
        if joint_weights is not None:
            w = finite_array(joint_weights, "joint_weights", ndim=1)
            if n_joints is not None and w.size != n_joints:
                raise ValueError(f"joint_weights must hold one weight per joint ({n_joints}), got {w.size}")
            if np.any(w < 0) or not np.any(w > 0):
                raise ValueError("joint_weights must be non-negative and not all zero")
            self.joint_weights = w
        self.normalise = bool(normalise)

    def __call__(self, qdd):
        qdd = np.asarray(qdd, dtype=float)
        if self.joint_weights is None:
            squared = np.sum(qdd**2, axis=-1)
            return self.weight * (squared / qdd.shape[-1] if self.normalise else squared)
        w = self.joint_weights
        if qdd.shape[-1] != w.size:
            raise ValueError(f"qdd_cmd has {qdd.shape[-1]} joints but joint_weights holds {w.size} weights")
        if self.normalise:
            return self.weight * (qdd**2 @ w) / w.sum()
        return self.weight * (qdd**2 @ w)


def commanded_accelerations(rollout):
    """The rollout's commanded accelerations (``qdd_cmd``; ``qdd`` when it has none)."""
    qdd = rollout.qdd_cmd if rollout.qdd_cmd is not None else rollout.qdd
    if qdd is None:
        raise ValueError("the rollout carries no qdd_cmd (nor qdd): the acceleration penalty needs them")
    return finite_array(qdd, "qdd_cmd", ndim=(2, 3))


def positions(rollout, n_steps, n_joints=None, name="q"):
    """The executed positions ``q`` checked for N steps (and the number of joints)."""
    q = finite_array(rollout.q, name, ndim=(2, 3))
    if q.shape[-2] != n_steps or (n_joints is not None and q.shape[-1] != n_joints):
        joints = n_joints if n_joints is not None else "d"
        raise ValueError(f"{name} must have shape (N, {joints}) or (K, N, {joints}) with N = {n_steps} steps "
                         f"(the task's grid), got {q.shape}")
    return q


def robot_kinematics(robot, frame=None):
    """``q -> positions`` of the robot's end-effector frame (or of ``frame``), in the base frame (m)."""
    if robot is None:
        raise ValueError("the task needs a robot for its kinematics (or a kinematics function)")
    frame = robot.ee_frame if frame is None else frame
    robot.frame_id(frame)                                   # a one-line error listing the frames
    return _FramePosition(robot, frame)


class _FramePosition:
    def __init__(self, robot, frame):
        self.robot, self.frame = robot, frame

    def __call__(self, q):
        from ..robot.model import frame_position

        return frame_position(self.robot, q, self.frame)

    def __repr__(self):
        return f"{self.frame} of {self.robot.name}"
