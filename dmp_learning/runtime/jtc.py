"""What ros2_control's joint_trajectory_controller does with a trajectory, as plain numpy (ROS-free).

The simulator's ``realtime`` mode is a drop-in for a real arm's controller, and the generator drives either
the same way; both use this module so the rules live in one place:

Goal checks (:func:`validate`)
    Every controller joint must be named, in any order (extra joints -> ``INVALID_JOINTS``); every point has
    one position per joint, velocities and accelerations empty or one per joint, all finite, and
    ``time_from_start`` strictly increasing (-> ``INVALID_GOAL``).  A first point at ``time_from_start = 0``
    must lie within ``start_tolerance`` of the current position (the controller cannot jump); a first point
    later than 0 is reached from the current state, as the controller does.
Interpolation (:class:`Spline`)
    Between points, as the controller's ``splines`` method: linear where only positions are given, cubic
    Hermite with velocities, quintic Hermite with velocities and accelerations.  Before the start the arm
    holds the first sample; after the last point it holds the last position.
Tolerances (:class:`Tolerances`)
    Path tolerance (per joint, rad) is checked on every sample of the execution (violation ->
    ``PATH_TOLERANCE_VIOLATED``, the goal is aborted and the arm holds where it is); the goal tolerance is
    checked from the last point's time until ``goal_time`` later (-> ``GOAL_TOLERANCE_VIOLATED``; with
    ``goal_time`` 0 the controller waits for it indefinitely).  A tolerance of 0 is not checked.  A goal's own ``path_tolerance`` / ``goal_tolerance`` entries override the
    controller's per joint: > 0 sets it, -1 turns the check off, 0 keeps the controller's value.
The result codes are ``control_msgs/action/FollowJointTrajectory``'s.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5
CODE_NAMES = {SUCCESSFUL: "SUCCESSFUL", INVALID_GOAL: "INVALID_GOAL", INVALID_JOINTS: "INVALID_JOINTS",
              OLD_HEADER_TIMESTAMP: "OLD_HEADER_TIMESTAMP", PATH_TOLERANCE_VIOLATED: "PATH_TOLERANCE_VIOLATED",
              GOAL_TOLERANCE_VIOLATED: "GOAL_TOLERANCE_VIOLATED"}


class GoalError(ValueError):
    """A goal the controller refuses; ``code`` is the FollowJointTrajectory error code."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


@dataclass
class Points:
    """A trajectory's points in the controller's joint order: times (P,), positions (P, n), optional
    velocities and accelerations (P, n) or None."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray = None
    qdd: np.ndarray = None


def validate(joint_names, names, times, positions, velocities, accelerations, q_now, start_tolerance):
    """The checked :class:`Points` of a goal, reordered to ``joint_names``; raises :class:`GoalError`.

    ``names`` are the goal's joint names, ``times`` its points' ``time_from_start`` (s), ``positions`` etc. one
    sequence per point (velocities/accelerations may be empty sequences).
    """
    joint_names, names = list(joint_names), list(names)
    missing = [j for j in joint_names if j not in names]
    extra = [j for j in names if j not in joint_names]
    if missing or extra or len(set(names)) != len(names):
        raise GoalError(INVALID_JOINTS, f"goal joints {names} do not match the controller's {joint_names}"
                        + (f" (missing {missing})" if missing else "") + (f" (unknown {extra})" if extra else ""))
    if not len(times):
        raise GoalError(INVALID_GOAL, "the trajectory has no points")
    order = [names.index(j) for j in joint_names]
    n = len(names)
    t = np.asarray(times, dtype=float)
    if not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise GoalError(INVALID_GOAL, "time_from_start must be finite, >= 0 and strictly increasing")

    def block(rows, what, optional):
        lengths = {len(r) for r in rows}
        if optional and lengths == {0}:
            return None
        if lengths != {n}:
            raise GoalError(INVALID_GOAL, f"every point needs {n} {what}" + (" or none" if optional else "")
                            + f", got sizes {sorted(lengths)}")
        arr = np.asarray([list(r) for r in rows], dtype=float)[:, order]
        if not np.all(np.isfinite(arr)):
            raise GoalError(INVALID_GOAL, f"{what} hold NaN or infinite values")
        return arr

    q = block(positions, "positions", False)
    qd = block(velocities, "velocities", True)
    qdd = block(accelerations, "accelerations", True)
    if qdd is not None and qd is None:
        raise GoalError(INVALID_GOAL, "accelerations are given without velocities")
    if t[0] == 0.0:
        gap = np.abs(q[0] - np.asarray(q_now, dtype=float))
        j = int(np.argmax(gap))
        if gap[j] > start_tolerance:
            raise GoalError(INVALID_GOAL, f"the first point (at time 0) puts {joint_names[j]} {gap[j]:.4g} rad from "
                            f"where it is, more than the start tolerance {start_tolerance:g} rad")
    return Points(t, q, qd, qdd)


class Spline:
    """Piecewise polynomial through :class:`Points`, started from the current state ``(q0, qd0)`` when the
    first point is later than time 0.  :meth:`sample` evaluates positions, velocities and accelerations."""

    def __init__(self, points, q0, qd0=None):
        t, q = points.t, points.q
        n = q.shape[1]
        qd, qdd = points.qd, points.qdd
        order = 5 if qdd is not None else 3 if qd is not None else 1
        if t[0] > 0:                                     # from where the arm is to the first point
            t = np.concatenate([[0.0], t])
            q = np.vstack([np.asarray(q0, float)[None], q])
            v0 = np.zeros(n) if qd0 is None else np.asarray(qd0, float)
            qd = None if qd is None else np.vstack([v0[None], qd])
            qdd = None if qdd is None else np.vstack([np.zeros((1, n)), qdd])
        self.t = t
        self.end = float(t[-1])
        self.q_end = q[-1].copy()
        if len(t) == 1:                                  # one point at time 0: hold it
            self.coef = np.zeros((1, 6, n))
            self.coef[0, 0] = q[0]
            return
        T = np.diff(t)[:, None]
        p0, p1 = q[:-1], q[1:]
        c = np.zeros((len(T), 6, n))
        c[:, 0] = p0
        if order == 1:
            c[:, 1] = (p1 - p0) / T
        elif order == 3:
            v0, v1 = qd[:-1], qd[1:]
            c[:, 1] = v0
            c[:, 2] = (3 * (p1 - p0) - (2 * v0 + v1) * T) / T ** 2
            c[:, 3] = (2 * (p0 - p1) + (v0 + v1) * T) / T ** 3
        else:
            v0, v1, a0, a1 = qd[:-1], qd[1:], qdd[:-1], qdd[1:]
            c[:, 1] = v0
            c[:, 2] = a0 / 2
            c[:, 3] = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T ** 2) / (2 * T ** 3)
            c[:, 4] = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T ** 2) / (2 * T ** 4)
            c[:, 5] = (12 * (p1 - p0) - 6 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2 * T ** 5)
        self.coef = c

    def sample(self, times):
        """``(q, qd, qdd)`` at ``times`` (s from the trajectory's start), each (len(times), n)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        seg = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.coef) - 1)
        s = np.clip(times - self.t[seg], 0.0, None)[:, None]
        c = self.coef[seg]                                # (m, 6, n)
        q = c[:, 5]
        for k in (4, 3, 2, 1, 0):
            q = q * s + c[:, k]
        qd = ((((5 * c[:, 5] * s + 4 * c[:, 4]) * s + 3 * c[:, 3]) * s + 2 * c[:, 2]) * s + c[:, 1])
        qdd = (((20 * c[:, 5] * s + 12 * c[:, 4]) * s + 6 * c[:, 3]) * s + 2 * c[:, 2])
        after = times >= self.end
        if np.any(after):                                 # past the last point: hold it
            q[after], qd[after], qdd[after] = self.q_end, 0.0, 0.0
        return q, qd, qdd


@dataclass
class Tolerances:
    """Per-joint position tolerances (rad; 0: not checked) and the time allowed after the end (s)."""

    path: np.ndarray
    goal: np.ndarray
    goal_time: float = 0.0

    @classmethod
    def uniform(cls, n, path=0.0, goal=0.0, goal_time=0.0):
        return cls(np.full(n, float(path)), np.full(n, float(goal)), float(goal_time))

    def overridden(self, joint_names, path_entries=(), goal_entries=(), goal_time=None):
        """These tolerances with a goal's ``(name, position)`` entries applied (> 0 sets, -1 turns off)."""
        def apply(base, entries):
            out = base.copy()
            for name, value in entries:
                if name in joint_names and value != 0:
                    out[list(joint_names).index(name)] = 0.0 if value < 0 else float(value)
            return out
        return Tolerances(apply(self.path, path_entries), apply(self.goal, goal_entries),
                          self.goal_time if not goal_time else float(goal_time))


@dataclass
class Verdict:
    """What an execution step found: ``code`` None while the goal is still running."""

    code: int = None
    message: str = ""
    desired: tuple = field(default=None, repr=False)


def judge(spline, tol, joint_names, times, q_measured):
    """Check measured positions ``(m, n)`` at ``times`` (s from the start) against the spline and ``tol``.

    Returns a :class:`Verdict`: PATH_TOLERANCE_VIOLATED at the first sample off the path, SUCCESSFUL once past
    the end within the goal tolerance, GOAL_TOLERANCE_VIOLATED once past ``end + goal_time`` outside it (never
    with ``goal_time`` 0), else still running (code None).  ``desired`` holds the spline's samples.
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    q_measured = np.atleast_2d(np.asarray(q_measured, dtype=float))
    desired = spline.sample(times)
    err = np.abs(q_measured - desired[0])
    during = times <= spline.end
    checked = tol.path > 0
    off = during[:, None] & checked[None, :] & (err > tol.path[None, :])
    if off.any():
        i, j = np.argwhere(off)[0]
        return Verdict(PATH_TOLERANCE_VIOLATED, f"{joint_names[j]} was {err[i, j]:.4g} rad off the path at "
                       f"t = {times[i]:.3f} s (path tolerance {tol.path[j]:g} rad)", desired)
    after = np.flatnonzero(times >= spline.end)
    if after.size:
        goal_err = np.abs(q_measured[after] - spline.q_end)
        ok = np.all((tol.goal <= 0) | (goal_err <= tol.goal), axis=1)
        if ok.any():
            return Verdict(SUCCESSFUL, "", desired)
        if tol.goal_time > 0 and times[after[-1]] >= spline.end + tol.goal_time:
            j = int(np.argmax(goal_err[-1] - np.where(tol.goal > 0, tol.goal, np.inf)))
            return Verdict(GOAL_TOLERANCE_VIOLATED, f"{joint_names[j]} ended {goal_err[-1, j]:.4g} rad from the goal "
                           f"(goal tolerance {tol.goal[j]:g} rad, goal time {tol.goal_time:g} s)", desired)
    return Verdict(None, "", desired)
