"""The WAM circle-tracking task of Sec. IV-B: fit a circle to a demonstrated wrist path, cost rollouts against it.

The paper teaches a 7-DoF WAM to move its wrist around a circle by hand ("very inaccurate"), fits "the best
circle" to that motion and learns with PI2 on "a point-to-point deviation from that circle, plus an
acceleration-penalizing term".  This module supplies the task; the circle and its fit are
:mod:`dmp_learning.core.geometry` (:func:`~dmp_learning.core.geometry.fit_circle`).  It is ROS-free.

Tracking cost: time-indexed targets (``mode="time"``, default) rather than the nearest circle point
    Target ``i`` is ``circle.point(phi_i)`` where ``phi_i`` is the demonstration's own unwrapped angle about
    the fitted circle at step ``i``, smoothed with a Savitzky-Golay filter (cubic, ``smoothing`` s window) so
    that sensor noise does not become part of the target.  This keeps the demonstrated timing and penalises
    only the geometric error of the demonstration (radial and out-of-plane wobble).  The alternative,
    ``mode="nearest"`` (squared distance to the nearest point of the circle), is also available but has a
    degenerate optimum: standing still anywhere on the circle costs nothing, and any partial arc is as good
    as the full loop, so PI2 would be rewarded for shrinking the motion (the acceleration term pushes that
    way too).

Immediate cost per timestep (:meth:`CircleTask.costs`)::

    J_i = track_weight * |p(q_i) - target_i|^2  +  accel_weight * sum_j qdd_ij^2

with ``p`` the wrist-centre position (m) from forward kinematics and ``qdd`` in rad/s^2.  Units and scales:

* ``track_weight = 1e4`` m^-2 (default): the tracking term is the squared error in cm^2.  The built-in
  demonstration (:func:`~dmp_learning.robot.teach.circle_demonstration`, seed 0) deviates from its own
  time-indexed targets by 1.4 mm RMS, i.e. 0.02 cm^2 per step (225 summed over its 11001 steps at 500 Hz).
* ``accel_weight`` in s^4/rad^2.  The same demonstration's joint accelerations (Savitzky-Golay over 0.5 s, which
  removes the sensor noise and matches the noise-free value) sum to 14 (rad/s^2)^2 over the steps, about
  1.3e-3 per step.  :meth:`CircleTask.from_demonstration` by default *calibrates* the weight so that the
  acceleration term is ``accel_share = 0.2`` of the demonstration's total cost (the tracking term dominates,
  the smoothness term still matters); on the built-in demonstration this gives 3.98, the value of
  :data:`ACCEL_WEIGHT` = 4 used when a task is built directly.  Other seeds give 4-17 (their tracking error
  differs); pass ``accel_weight`` to fix it instead.
* Costs are not normalised by the number of steps (as in the via-point task, Eq. 12), so they scale with the
  sample rate; PI2 only compares rollouts, so this does not matter for learning.

Time grid
    A task is built for a fixed number of steps ``N``: the grid of the DMP being learned, i.e. the
    demonstration resampled uniformly at its rate and trimmed of its still ends exactly as
    :func:`~dmp_learning.core.demonstration.fit_recording` does (optionally resampled again to ``n_steps``
    samples).  :meth:`CircleTask.costs` requires trajectories with exactly ``N`` steps and raises
    ``ValueError`` otherwise.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from ..core.geometry import Circle, circle_shape, fit_circle, tracking_error
from ..core.validation import choice, finite_array, non_negative, positive
from ..robot.model import forward_kinematics
from .base import Evaluation, Task
from .common import check_settings, commanded_accelerations

#: Default weight of the tracking term (m^-2): the squared wrist error counts in cm^2.
TRACK_WEIGHT = 1e4
#: Default weight of the acceleration term (s^4 / rad^2); see the module docstring.
ACCEL_WEIGHT = 4.0
#: Default share of the acceleration term in the demonstration's cost, for :meth:`CircleTask.from_demonstration`.
ACCEL_SHARE = 0.2
MODES = ("time", "nearest")
#: Default limit of :func:`~dmp_learning.core.geometry.circle_shape`'s residual: RMS distance of the path from
#: its circle / radius.
MAX_RESIDUAL = 0.08
#: Default least angle (degrees) the path must sweep about the fitted centre.
MIN_SWEEP_DEG = 270.0


def wrist_path(robot, q):
    """Wrist (end-effector frame) positions (m) of joint trajectories ``q`` (N, nq) or (K, N, nq)."""
    return forward_kinematics(robot, q)


def smooth_angles(angles, dt, smoothing=0.5):
    """Savitzky-Golay (cubic) smoothing of an unwrapped angle sequence over a window of ``smoothing`` s."""
    angles = finite_array(angles, "angles", ndim=1)
    window = _window(smoothing, dt, angles.size)
    if window <= 3:
        return angles.copy()
    return signal.savgol_filter(angles, window, 3, mode="interp")


def check_circle(points, max_residual=MAX_RESIDUAL, min_sweep_deg=MIN_SWEEP_DEG, what="the tool path"):
    """:func:`~dmp_learning.core.geometry.circle_shape` of ``points``, or a one-line ValueError saying why they are
    not close to a circle.

    Refused: a residual above ``max_residual`` (a fraction of the radius) or a sweep below ``min_sweep_deg``
    (degrees), or points on one line.  The message gives the measured values and the limits.
    """
    max_residual = positive(max_residual, "max_residual")
    min_sweep_deg = non_negative(min_sweep_deg, "min_sweep_deg")
    try:
        shape = circle_shape(points)
    except ValueError as exc:
        raise ValueError(f"task 'circle': {what} is not close to a circle ({exc})") from exc
    problems = []
    if shape.residual > max_residual:
        problems.append(f"its RMS distance from the best-fitting circle (radius {shape.circle.radius:.3g} m) is "
                        f"{100 * shape.residual:.1f} % of the radius, above the limit max_residual = "
                        f"{max_residual:g} ({100 * max_residual:g} %)")
    if shape.sweep_deg < min_sweep_deg:
        problems.append(f"it sweeps {shape.sweep_deg:.0f} deg about the circle's centre, below the limit "
                        f"min_sweep_deg = {min_sweep_deg:g}")
    if problems:
        raise ValueError(f"task 'circle': {what} is not close to a circle: " + "; ".join(problems)
                         + " (set max_residual / min_sweep_deg in task_params to accept it)")
    return shape


class CircleTask(Task):
    """Circle tracking with the wrist centre: immediate costs of executed joint trajectories for PI2.

    As a :class:`~dmp_learning.tasks.base.Task` (the learner's ``task:=circle``), :meth:`evaluate` scores the
    *executed* positions ``q`` against the targets and the *commanded* accelerations ``qdd_cmd``; its terms are
    ``"track"`` and ``"accel"``, its errors ``"rms"`` and ``"max"`` (m) of the wrist from the targets (from the
    circle in ``mode="nearest"``).  :meth:`from_params` builds it from the model's initial motion.

    Parameters
    ----------
    robot : RobotModel
        Supplies the forward kinematics of the wrist (its ``ee_frame``).
    circle : Circle
        The circle to track (normally :func:`fit_circle` of the demonstrated wrist path).
    target_angles : array_like, shape (N,)
        Angle (rad) of the target point on ``circle`` at each of the N steps (used by ``mode="time"``; it also
        fixes N in both modes).
    track_weight : float
        Weight (m^-2) of the squared wrist error; default 1e4 (error counted in cm^2).
    accel_weight : float
        Weight (s^4/rad^2) of the summed squared joint accelerations; default :data:`ACCEL_WEIGHT`.
    mode : {"time", "nearest"}
        Compare the wrist with the time-indexed target point (default) or with the nearest circle point.
    dt : float, optional
        Step of the grid (s), kept for reference (``times``).
    """

    name = "circle"
    batched = True
    #: Settings accepted by :meth:`from_params` (task_params / task_file).
    SETTINGS = ("mode", "smoothing", "track_weight", "accel_weight", "accel_share", "max_residual",
                "min_sweep_deg")

    def __init__(self, robot, circle, target_angles, track_weight=TRACK_WEIGHT, accel_weight=ACCEL_WEIGHT,
                 mode="time", dt=None):
        if not isinstance(circle, Circle):
            raise ValueError(f"circle must be a Circle, got {type(circle).__name__}")
        self.robot = robot
        self.circle = circle
        self.target_angles = finite_array(target_angles, "target_angles", ndim=1).copy()
        if self.target_angles.size < 2:
            raise ValueError(f"target_angles must hold at least 2 steps, got {self.target_angles.size}")
        self.targets = circle.point(self.target_angles)
        self.track_weight = non_negative(track_weight, "track_weight")
        self.accel_weight = non_negative(accel_weight, "accel_weight")
        self.mode = choice(mode, "mode", MODES)
        self.dt = None if dt is None else positive(dt, "dt")

    @property
    def n_steps(self):
        return self.target_angles.size

    @property
    def times(self):
        """Times of the grid (s, from 0); requires ``dt``."""
        if self.dt is None:
            raise ValueError("this task was built without dt: its times are unknown")
        return np.arange(self.n_steps) * self.dt

    # ----------------------------------------------------------------------------------------------------------
    @classmethod
    def from_demonstration(cls, robot, t, q, *, rate=None, n_steps=None, trim=True, still_threshold=0.02,
                           mode="time", smoothing=0.5, track_weight=TRACK_WEIGHT, accel_weight=None,
                           accel_share=ACCEL_SHARE):
        """Build the task from a demonstrated joint trajectory.

        Steps: resample ``(t, q)`` uniformly at ``rate`` Hz (default: its median rate) and, if ``trim``, drop
        the still ends exactly as :func:`~dmp_learning.core.demonstration.fit_recording` does (so the grid is the
        DMP's); if ``n_steps`` is given, resample the result linearly onto ``n_steps`` uniform samples over the
        same duration.  The wrist path (forward kinematics) is fitted with :func:`fit_circle`, and the target
        angles are its unwrapped angles about the circle smoothed over ``smoothing`` s.

        Parameters
        ----------
        rate : float, optional
            Resampling rate (Hz); default: the recording's median rate.
        n_steps : int, optional
            Number of steps of the task's grid (default: whatever resampling and trimming leave).
        trim, still_threshold
            Trim the still ends with :func:`~dmp_learning.core.demonstration.trim_still` at this threshold (rad/s).
        mode : {"time", "nearest"}
        smoothing : float
            Window (s) of the Savitzky-Golay smoothing of the target angles (and of the calibration below).
        track_weight : float
            Weight of the tracking term (m^-2).
        accel_weight : float, optional
            Weight of the acceleration term (s^4/rad^2).  Default: calibrated with ``accel_share``.
        accel_share : float in (0, 1)
            Used when ``accel_weight`` is None: the weight is set so that on the demonstration (positions
            smoothed over ``smoothing`` s for the tracking term, accelerations from a Savitzky-Golay
            differentiator over the same window, which removes the sensor noise) the acceleration term makes up
            this fraction of the total cost.

        Returns
        -------
        CircleTask
        """
        from ..core.demonstration import resample, trim_still
        from ..core.dmp import differentiate

        t_u, q_u = resample(t, q, rate)
        if q_u.shape[1] != robot.nq:
            raise ValueError(f"q must have {robot.nq} columns (the robot's joints), got {q_u.shape[1]}")
        if trim:
            first, last = trim_still(t_u, q_u, still_threshold)
            t_u, q_u = t_u[first:last + 1] - t_u[first], q_u[first:last + 1]
        if n_steps is not None:
            n_steps = int(n_steps)
            if n_steps < 2:
                raise ValueError(f"n_steps must be an integer >= 2, got {n_steps}")
            grid = np.linspace(0.0, t_u[-1], n_steps)
            q_u = np.stack([np.interp(grid, t_u, q_u[:, j]) for j in range(q_u.shape[1])], axis=1)
            t_u = grid
        dt = float(t_u[1] - t_u[0])
        wrist = wrist_path(robot, q_u)
        circle = fit_circle(wrist)
        angles = smooth_angles(np.unwrap(circle.angle_of(wrist)), dt, smoothing)
        if accel_weight is None:
            share = float(accel_share)
            if not 0.0 < share < 1.0:
                raise ValueError(f"accel_share must be in (0, 1), got {accel_share!r}")
            probe = cls(robot, circle, angles, track_weight=track_weight, accel_weight=1.0, mode=mode, dt=dt)
            q_s = smooth_joints(q_u, dt, smoothing)
            _, ydd = differentiate(q_u, dt, window=_window(smoothing, dt, q_u.shape[0]))
            track, accel = probe.cost_terms(q_s, None, ydd)
            accel_weight = share / (1.0 - share) * track.sum() / max(accel.sum(), 1e-300)
        return cls(robot, circle, angles, track_weight=track_weight, accel_weight=accel_weight, mode=mode, dt=dt)

    @classmethod
    def from_params(cls, context, **params):
        """The task of the learner: the circle of the model's initial motion (``context.q_initial`` on
        ``context.times``), as :func:`~dmp_learning.tools.experiments.circle_bench.circle_task` builds it.

        Settings: ``mode``, ``smoothing``, ``track_weight``, ``accel_weight``, ``accel_share`` (as in
        :meth:`from_demonstration`) and ``max_residual`` (default :data:`MAX_RESIDUAL`), ``min_sweep_deg``
        (default :data:`MIN_SWEEP_DEG`): the initial motion's wrist path is refused (ValueError) unless it is
        close to a circle by :func:`check_circle`.
        """
        check_settings(cls.name, params, cls.SETTINGS)
        if context.robot is None:
            raise ValueError("task 'circle' needs the robot (its forward kinematics); the context has none")
        if context.q_initial is None or context.times is None:
            raise ValueError("task 'circle' needs the model's initial motion (TaskContext.from_dmp)")
        limits = {k: params.pop(k) for k in ("max_residual", "min_sweep_deg") if k in params}
        check_circle(wrist_path(context.robot, context.q_initial), what="the initial motion's wrist path",
                     **limits)
        return cls.from_demonstration(context.robot, context.times, context.q_initial, trim=False, **params)

    # ----------------------------------------------------------------------------------------------------------
    def _squared_error(self, wrist):
        """Squared distance (m^2) of wrist positions from the targets (``"time"``) or the circle."""
        if self.mode == "time":
            return np.sum((wrist - self.targets) ** 2, axis=-1)
        return self.circle.distance(wrist) ** 2

    def _check(self, y, ydd, yd=None, names=("y", "ydd", "yd")):
        y = finite_array(y, names[0], ndim=(2, 3))
        nq = self.robot.nq
        if y.shape[-2:] != (self.n_steps, nq):
            raise ValueError(f"{names[0]} must have shape (N, {nq}) or (K, N, {nq}) with N = {self.n_steps} "
                             f"steps (the task's grid), got {y.shape}")
        ydd = finite_array(ydd, names[1], ndim=(2, 3))
        if ydd.shape != y.shape:
            raise ValueError(f"{names[1]} must have the shape of {names[0]}, {y.shape}, got {ydd.shape}")
        if yd is not None:
            yd = finite_array(yd, names[2], ndim=(2, 3))
            if yd.shape != y.shape:
                raise ValueError(f"{names[2]} must have the shape of {names[0]}, {y.shape}, got {yd.shape}")
        return y, ydd

    def cost_terms(self, y, yd, ydd):
        """The weighted tracking and acceleration terms separately: ``(track, accel)``, each (N,) or (K, N)."""
        y, ydd = self._check(y, ydd, yd)
        err2 = self._squared_error(wrist_path(self.robot, y))
        return self.track_weight * err2, self.accel_weight * np.sum(ydd**2, axis=-1)

    def evaluate(self, rollout):
        """Terms ``track`` (executed ``q``) and ``accel`` (commanded ``qdd_cmd``); errors ``rms``, ``max`` (m).

        The costs equal :meth:`costs` ``(q, qd_cmd, qdd_cmd)``.
        """
        q, qdd = self._check(rollout.q, commanded_accelerations(rollout), names=("q", "qdd_cmd", "qd_cmd"))
        err2 = self._squared_error(wrist_path(self.robot, q))
        dist = np.sqrt(err2)
        errors = {"rms": np.sqrt(np.mean(err2, axis=-1)), "max": np.max(dist, axis=-1)}
        if q.ndim == 2:
            errors = {k: float(v) for k, v in errors.items()}
        return Evaluation.of({"track": self.track_weight * err2, "accel": self.accel_weight * np.sum(qdd**2, axis=-1)},
                             errors)

    def describe(self):
        c = self.circle
        return (f"circle: radius {c.radius:.3f} m about ({', '.join(f'{x:.3f}' for x in c.centre)}) m, "
                f"{self.mode}-indexed, track_weight {self.track_weight:g}, accel_weight {self.accel_weight:.3g}")

    def costs(self, y, yd, ydd):
        """Immediate costs per timestep of executed joint trajectories.

        Parameters
        ----------
        y, yd, ydd : array_like, shape (N, nq) or (K, N, nq)
            Joint positions, velocities (unused; may be None) and accelerations, with N = :attr:`n_steps`.

        Returns
        -------
        ndarray, shape (N,) or (K, N)

        Raises
        ------
        ValueError
            If ``y`` does not have N steps and the robot's joints, or ``yd``/``ydd`` differ from it in shape.
        """
        track, accel = self.cost_terms(y, yd, ydd)
        return track + accel

    def tracking_error(self, y):
        """:func:`tracking_error` of joint trajectories ``y``: from the targets (``mode="time"``) or the circle."""
        y = finite_array(y, "y", ndim=(2, 3))
        wrist = wrist_path(self.robot, y)
        return tracking_error(self.circle, wrist, self.targets if self.mode == "time" else None)


def smooth_joints(q, dt, smoothing=0.5):
    """Savitzky-Golay (cubic) smoothing of joint trajectories ``q`` (N, d) along time over ``smoothing`` s."""
    window = _window(smoothing, dt, q.shape[0])
    if window <= 3:
        return np.array(q, dtype=float)
    return signal.savgol_filter(q, window, 3, axis=0, mode="interp")


def _window(smoothing, dt, n):
    """Odd number of samples nearest ``smoothing`` seconds, at most ``n``."""
    window = int(round(positive(smoothing, "smoothing") / dt)) | 1
    return min(window, n if n % 2 else n - 1)

