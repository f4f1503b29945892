"""What ros2_control's joint_trajectory_controller does with a trajectory, as plain numpy (ROS-free).

The simulator's ``realtime`` mode is a drop-in for a real arm's controller, and the generator drives either
the same way; both use this module so the rules live in one place:

Goal checks (:func:`validate`)
    Every controller joint must be named, in any order (extra joints -> ``INVALID_JOINTS``; missing ones too
    unless partial goals are allowed, when they hold where they are); there must be points; every point has
    one position per joint, velocities and accelerations empty or one per joint, all finite, and
    ``time_from_start`` strictly increasing; the last point's velocities must be zero (within single-precision
    epsilon) unless non-zero end velocities are allowed (-> ``INVALID_GOAL``).  There is no check of the first
    point against the arm: the controller moves from wherever it is.
Interpolation (:class:`Spline`)
    Between points, as the controller's ``splines`` method: linear where only positions are given, cubic
    Hermite with velocities, quintic Hermite with velocities and accelerations.  Before the first point, from
    the state the controller measured when it first sampled the trajectory to that point; after the last point
    it holds the last position.
Tolerances (:class:`Tolerances`)
    Path tolerance (per joint, rad and rad/s) is checked on every sample of the execution (violation ->
    ``PATH_TOLERANCE_VIOLATED``, the goal is aborted and the arm holds where it is); the goal tolerance
    (position, and velocity: ``stopped_velocity_tolerance``) is checked from the last point's time until
    ``goal_time`` later (-> ``GOAL_TOLERANCE_VIOLATED``; with ``goal_time`` 0 the controller waits for it
    indefinitely).  A tolerance of 0 is not checked.  A goal's own ``path_tolerance`` / ``goal_tolerance`` entries
    and ``goal_time_tolerance`` override the controller's per joint: > 0 sets it, -1 turns the check off, 0 keeps
    the controller's value; an entry for an unknown joint, or another negative value, makes the goal run with
    the controller's tolerances throughout.  (Velocity errors are the controller's only where it commands
    velocity or effort, as the simulator does; a position-commanded controller checks positions only.  An
    entry's acceleration is read, and an illegal one voids the goal's tolerances, but never enforced: the
    controller computes acceleration errors only with acceleration state and command interfaces.)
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
#: The controller's "zero" for the last point's velocity (``allow_nonzero_velocity_at_trajectory_end: false``
#: rejects a goal whose last velocity exceeds single-precision epsilon).
ZERO = float(np.finfo(np.float32).eps)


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


def validate(joint_names, names, times, positions, velocities, accelerations, q_hold=None, *,
             allow_nonzero_end_velocity=False, allow_partial=False):
    """The checked :class:`Points` of a goal, reordered to ``joint_names``; raises :class:`GoalError`.

    ``names`` are the goal's joint names, ``times`` its points' ``time_from_start`` (s), ``positions`` etc. one
    sequence per point (velocities/accelerations may be empty sequences).  ``q_hold``: where the controller
    holds each joint, for the joints a partial goal leaves out.
    """
    joint_names, names = list(joint_names), list(names)
    missing = [j for j in joint_names if j not in names]
    extra = [j for j in names if j not in joint_names]
    if (missing and not allow_partial) or extra or not names or len(set(names)) != len(names):
        raise GoalError(INVALID_JOINTS, f"goal joints {names} do not match the controller's {joint_names}"
                        + (f" (missing {missing})" if missing else "") + (f" (unknown {extra})" if extra else ""))
    if not len(times):
        raise GoalError(INVALID_GOAL, "the trajectory has no points")
    k = len(names)
    t = np.asarray(times, dtype=float)
    if not np.all(np.isfinite(t)) or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise GoalError(INVALID_GOAL, "time_from_start must be finite, >= 0 and strictly increasing")
    hold = np.zeros(len(joint_names)) if q_hold is None else np.asarray(q_hold, dtype=float)

    def block(rows, what, optional, fill):
        lengths = {len(r) for r in rows}
        if optional and lengths == {0}:
            return None
        if lengths != {k}:
            raise GoalError(INVALID_GOAL, f"every point needs {k} {what}" + (" or none" if optional else "")
                            + f", got sizes {sorted(lengths)}")
        given = np.asarray([list(r) for r in rows], dtype=float)
        if not np.all(np.isfinite(given)):
            raise GoalError(INVALID_GOAL, f"{what} hold NaN or infinite values")
        arr = np.repeat(np.asarray(fill, dtype=float)[None], len(rows), axis=0)
        arr[:, [joint_names.index(j) for j in names]] = given
        return arr

    q = block(positions, "positions", False, hold)
    qd = block(velocities, "velocities", True, np.zeros(len(joint_names)))
    qdd = block(accelerations, "accelerations", True, np.zeros(len(joint_names)))
    if qdd is not None and qd is None:
        raise GoalError(INVALID_GOAL, "accelerations are given without velocities")
    if qd is not None and not allow_nonzero_end_velocity:
        j = int(np.argmax(np.abs(qd[-1])))
        if abs(qd[-1, j]) > ZERO:
            raise GoalError(INVALID_GOAL, f"Velocity of last trajectory point of joint {joint_names[j]} is not "
                            f"zero: {qd[-1, j]:.15f}")
    return Points(t, q, qd, qdd)


class Spline:
    """Piecewise polynomial through :class:`Points`, started from the state ``(q0, qd0)`` the controller
    measured at ``t_before`` (s from the trajectory's start; a goal stamped in the future is first sampled
    before its start, at a negative time) when the first point is later than that.  :meth:`sample` evaluates
    positions, velocities and accelerations."""

    def __init__(self, points, q0, qd0=None, t_before=0.0):
        t, q = points.t, points.q
        n = q.shape[1]
        qd, qdd = points.qd, points.qdd
        order = 5 if qdd is not None else 3 if qd is not None else 1
        if t[0] > t_before:                              # from where the arm is to the first point
            t = np.concatenate([[float(t_before)], t])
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


#: The controller's default ``constraints.stopped_velocity_tolerance`` (rad/s at the goal).
STOPPED_VELOCITY = 0.01


def _resolve(default, value):
    """A goal's tolerance value over the controller's: > 0 sets it, -1 erases it (0), 0 keeps the default;
    ValueError for another negative value (the controller then uses its defaults throughout)."""
    if value > 0:
        return float(value)
    if abs(value + 1.0) < ZERO:
        return 0.0
    if value < 0:
        raise ValueError(f"illegal tolerance {value!r}")
    return default


@dataclass
class Tolerances:
    """Per-joint tolerances (0: not checked): positions ``path``/``goal`` (rad), velocities
    ``path_velocity``/``goal_velocity`` (rad/s), and the time allowed after the end (s)."""

    path: np.ndarray
    goal: np.ndarray
    goal_time: float = 0.0
    path_velocity: np.ndarray = None
    goal_velocity: np.ndarray = None

    def __post_init__(self):
        n = len(self.path)
        if self.path_velocity is None:
            self.path_velocity = np.zeros(n)
        if self.goal_velocity is None:
            self.goal_velocity = np.zeros(n)

    @classmethod
    def uniform(cls, n, path=0.0, goal=0.0, goal_time=0.0, stopped_velocity=0.0):
        return cls(np.full(n, float(path)), np.full(n, float(goal)), float(goal_time), np.zeros(n),
                   np.full(n, float(stopped_velocity)))

    def overridden(self, joint_names, path_entries=(), goal_entries=(), goal_time=None):
        """These tolerances with a goal's entries applied, as the controller does: each entry
        ``(name, position[, velocity[, acceleration]])``; an unknown joint or an illegal value: these tolerances
        unchanged.  An acceleration is only checked for being legal: the controller computes no acceleration error
        without acceleration state and command interfaces, so it never enforces one here."""
        joint_names = list(joint_names)
        out = Tolerances(self.path.copy(), self.goal.copy(), self.goal_time, self.path_velocity.copy(),
                         self.goal_velocity.copy())
        try:
            if goal_time is not None:
                out.goal_time = _resolve(self.goal_time, goal_time)
            for entries, pos, vel in ((path_entries, out.path, out.path_velocity),
                                      (goal_entries, out.goal, out.goal_velocity)):
                for name, *values in entries:
                    i = joint_names.index(name)                 # ValueError: unknown joint
                    pos[i] = _resolve(pos[i], values[0])
                    if len(values) > 1:
                        vel[i] = _resolve(vel[i], values[1])
                    if len(values) > 2:
                        _resolve(0.0, values[2])
        except ValueError:
            return self
        return out


@dataclass
class Verdict:
    """What an execution step found: ``code`` None while the goal is still running."""

    code: int = None
    message: str = ""
    desired: tuple = field(default=None, repr=False)
    canceled: bool = False                 # the goal ends CANCELED (preempted, deactivated), not ABORTED


def judge(spline, tol, joint_names, times, q_measured, qd_measured=None):
    """Check measured positions ``(m, n)`` (and velocities, where given) at ``times`` (s from the start) against
    the spline and ``tol``.

    Returns a :class:`Verdict`: PATH_TOLERANCE_VIOLATED at the first sample off the path, SUCCESSFUL once past
    the end within the goal tolerance, GOAL_TOLERANCE_VIOLATED once past ``end + goal_time`` outside it (never
    with ``goal_time`` 0), else still running (code None).  ``desired`` holds the spline's samples.
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    q_measured = np.atleast_2d(np.asarray(q_measured, dtype=float))
    desired = spline.sample(times)
    err = np.abs(q_measured - desired[0])
    err_v = np.zeros_like(err) if qd_measured is None else np.abs(np.atleast_2d(qd_measured) - desired[1])
    during = times < spline.end
    off_q = err > np.where(tol.path > 0, tol.path, np.inf)[None, :]
    off_v = err_v > np.where(tol.path_velocity > 0, tol.path_velocity, np.inf)[None, :]
    off = during[:, None] & (off_q | off_v)
    if off.any():
        i, j = np.argwhere(off)[0]
        what = (f"{err[i, j]:.4g} rad off the path" if off_q[i, j] else f"{err_v[i, j]:.4g} rad/s off the path's "
                f"velocity")
        limit = f"{tol.path[j]:g} rad" if off_q[i, j] else f"{tol.path_velocity[j]:g} rad/s"
        return Verdict(PATH_TOLERANCE_VIOLATED, f"{joint_names[j]} was {what} at t = {times[i]:.3f} s (path "
                       f"tolerance {limit})", desired)
    after = np.flatnonzero(times >= spline.end)
    if after.size:
        goal_err = np.abs(q_measured[after] - spline.q_end)
        ok = np.all((tol.goal <= 0) | (goal_err <= tol.goal), axis=1)
        ok &= np.all((tol.goal_velocity <= 0) | (err_v[after] <= tol.goal_velocity), axis=1)
        if ok.any():
            return Verdict(SUCCESSFUL, "", desired)
        if tol.goal_time > 0 and times[after[-1]] >= spline.end + tol.goal_time:
            j = int(np.argmax(goal_err[-1] - np.where(tol.goal > 0, tol.goal, np.inf)))
            return Verdict(GOAL_TOLERANCE_VIOLATED, f"Aborted due to goal_time_tolerance exceeding by "
                           f"{times[after[-1]] - spline.end:.6f} seconds ({joint_names[j]} ended "
                           f"{goal_err[-1, j]:.4g} rad from the goal, goal tolerance {tol.goal[j]:g} rad)", desired)
    return Verdict(None, "", desired)


# ---------------------------------------------------------------------------------------------------------------
# Goals a default-configured controller accepts and executes as planned


#: ``action_msgs/GoalStatus`` codes, and those of a goal still running.
STATUS_NAMES = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED", 5: "CANCELED",
                6: "ABORTED"}
SUCCEEDED = 4
RUNNING = (1, 2, 3)


@dataclass
class Commanded:
    """What is sent for one rollout: the reference on its own grid, then (where it does not end at rest) a
    settle segment bringing it to rest.  ``n_ref`` rows are the reference's; the rest is the settle segment."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    n_ref: int

    @property
    def settle(self):
        """Length (s) of the settle segment (0 when the reference ends at rest)."""
        return float(self.t[-1] - self.t[self.n_ref - 1])


def at_rest(t, q, qd, qdd, settle):
    """The reference ``(t, q, qd, qdd)`` (each (N, n), ``t`` uniform) ending at rest, as a :class:`Commanded`.

    A reference whose last velocity and acceleration are within :data:`ZERO` ends there (they are set to exactly
    0).  Otherwise a settle segment of ``settle`` s (rounded up to whole steps, at least two) follows on the same
    grid: the quintic from the last state ``(q_T, qd_T, qdd_T)`` to rest at
    ``q_T + qd_T settle / 2 + qdd_T settle^2 / 12``: the distance a velocity falling smoothly to zero from
    ``qd_T`` (a cubic starting with slope ``qdd_T``) covers, so the segment adds no motion of its own.  It is
    executed and gated like the rest, but is no part of the rollout the task scores (the reference's ``N``
    rows).
    """
    t, q, qd, qdd = (np.asarray(a, dtype=float) for a in (t, q, qd, qdd))
    n = len(t)
    v, a = qd[-1], qdd[-1]
    if np.all(np.abs(v) <= ZERO) and np.all(np.abs(a) <= ZERO):
        qd, qdd = qd.copy(), qdd.copy()
        qd[-1] = qdd[-1] = 0.0
        return Commanded(t, q, qd, qdd, n)
    dt = float(t[1] - t[0]) if n > 1 else float(settle)
    steps = max(int(np.ceil(settle / dt - 1e-9)), 2)
    span = steps * dt
    q_rest = q[-1] + v * span / 2 + a * span ** 2 / 12
    spline = Spline(Points(np.array([0.0, span]), np.stack([q[-1], q_rest]), np.stack([v, 0 * v]),
                           np.stack([a, 0 * a])), q[-1])
    s = np.arange(1, steps + 1) * dt
    sq, sqd, sqdd = spline.sample(s)
    sq[-1], sqd[-1], sqdd[-1] = q_rest, 0.0, 0.0           # exactly at rest (the sample at the end is the hold)
    return Commanded(np.concatenate([t, t[-1] + s]), np.vstack([q, sq]), np.vstack([qd, sqd]),
                     np.vstack([qdd, sqdd]), n)


def lead_in(q_now, qd_now, q_first, duration, dt):
    """What the controller plays before a trajectory's first point: from the state it measures when it first
    samples the goal to the first point (at rest), over the ``duration`` s until that point's time.

    It interpolates between a state with positions and velocities (no accelerations from a position + velocity
    state interface) and the first point: a cubic; with acceleration states a quintic.  Both are returned,
    sampled every ``dt`` s: ``[(t, q, qd, qdd), (t, q, qd, qdd)]``, for the safety gate.
    """
    q_now, q_first = np.asarray(q_now, float), np.asarray(q_first, float)
    v0 = np.zeros_like(q_now) if qd_now is None else np.asarray(qd_now, float)
    steps = max(int(np.ceil(duration / dt)), 2)
    t = np.linspace(0.0, duration, steps + 1)
    knots = np.array([0.0, duration])
    out = []
    for qdd in (None, np.zeros((2, len(q_now)))):
        spline = Spline(Points(knots, np.stack([q_now, q_first]), np.stack([v0, 0 * v0]), qdd), q_now)
        out.append((t, *spline.sample(t)))
    return out


def result_outcome(status, error_code, error_string):
    """``(ok, detail)`` of a FollowJointTrajectory result as ros2_control means it: a success only when the goal
    SUCCEEDED with error code 0; otherwise the status, the controller's code and its text.  (A canceled goal
    returns an empty result, code 0: that is no success.)"""
    status_name = STATUS_NAMES.get(status, str(status))
    if status == SUCCEEDED and error_code == SUCCESSFUL:
        return True, ""
    code = f"{CODE_NAMES.get(error_code, error_code)} ({error_code})"
    text = f": {error_string}" if error_string else ""
    return False, f"{status_name}, error code {code}{text}"


#: s either side of the nominal time within which the controller's sampled reference must match ours: the
#: stamps' jitter and a late first sample on a loaded machine; a speed slider at 90 % lags 0.1 s a second.
TIME_BASE_SLACK = 0.05
#: rad the controller's sampled reference may differ from ours at the same time (numerics, its lead-in from the
#: measured state within the start tolerance).
TIME_BASE_TOLERANCE = 2e-3


def time_base_mismatch(spline, times, desired, slack=TIME_BASE_SLACK, tol=TIME_BASE_TOLERANCE):
    """Whether the controller played our trajectory on our time base.

    ``times`` (s from the trajectory's start, by the controller's stamps) and ``desired`` ``(m, n)``: the
    reference the controller reports it was following then (action feedback ``desired``, or
    ``~/controller_state``'s ``reference``).  A sample matches when the spline comes within ``tol`` of it within
    ``slack`` s of its time.  Returns None when every sample matches, else a one-line reason naming the first that
    does not and the reference time it corresponds to (a speed-scaled controller plays the reference slower).
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    desired = np.atleast_2d(np.asarray(desired, dtype=float))
    if not times.size:
        return None
    offsets = np.linspace(-slack, slack, 31)
    window = np.clip(times[:, None] + offsets[None, :], 0.0, None)               # (m, 31)
    q, qd, _ = spline.sample(window.reshape(-1))
    q = q.reshape(len(times), len(offsets), -1)
    err = np.max(np.abs(q - desired[:, None, :]), axis=2).min(axis=1)
    # between two window samples the spline moves up to |qd| * spacing: allow half of that
    speed = np.max(np.abs(qd.reshape(len(times), len(offsets), -1)), axis=(1, 2))
    tol = tol + speed * (offsets[1] - offsets[0]) / 2
    bad = np.flatnonzero(err > tol)
    if not bad.size:
        return None
    i = int(bad[0])
    grid = np.linspace(0.0, spline.end, max(int(spline.end / 0.002), 2) + 1)
    nearest = float(grid[np.argmin(np.max(np.abs(spline.sample(grid)[0] - desired[i]), axis=1))])
    return (f"at t = {times[i]:.3f} s the controller was following our trajectory's point of t = {nearest:.3f} s "
            f"({err[i]:.3g} rad from the point due then): it played the trajectory at another speed than its times "
            f"(speed scaling?), so its execution cannot be paired with the reference")
