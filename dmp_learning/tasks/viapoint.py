"""Via-point tasks: the tool through points at given times (any robot), and the planar arm of Eq. 12 (Sec. IV-A).

:class:`ViaPoints` (the learner's ``task:=viapoint``)
    One or more via-points ``p_m`` (2-D or 3-D, m), each with its time ``t_m`` (s) and tolerance ``r_m`` (m),
    an optional goal ``p_g`` (reached at the last step, tolerance ``r_g``) and an acceleration penalty.  With
    ``i_m`` the step of the DMP's grid nearest ``t_m`` and ``x_i`` the tool position at step ``i`` (forward
    kinematics of the *executed* joint positions), the immediate cost is::

        J_i = sum_m [i = i_m] weight * max(|x_i - p_m| - r_m, 0)^2
              + [i = N - 1] weight * max(|x_i - p_g| - r_g, 0)^2
              + accel_weight * sum_j w_j qdd_cmd_ij^2 [/ sum_j w_j]

    so within its tolerance a point costs nothing and beyond it the squared excess (a tolerance of 0 gives the
    squared distance itself).  The acceleration term is on the *commanded* accelerations, as in every task of
    this package (:mod:`dmp_learning.tasks.common`).  Terms: ``"accel"``, ``"via"`` (all via-points),
    ``"goal"``; errors: ``"via 1"``, ``"via 2"``, ... and ``"goal"``, the distances (m) of the tool from each
    point at its time.  Kinematics: the robot's end-effector frame (or the setting ``frame``) by default, or any
    callable ``q (..., d) -> positions (..., 2 or 3)``.
:class:`ViaPointTask`: Eq. 12
    A planar arm of ``d = 10`` links of 0.1 m (1 m in all), joint angles relative to the previous link, moves for
    0.5 s sampled at 50 Hz (26 samples, t = 0 .. 0.5 s) from every joint at 0 (end-effector at (1, 0)) to every
    joint at pi/11, which puts the end-effector exactly at (0, 0.6955): the link angles are then k pi/11, whose
    cosines cancel in pairs and whose sines add to cot(pi/22)/10.  The initial policy is the minimum-jerk joint
    trajectory between the two.  Immediate cost per timestep (Eq. 12)::

        J_i = [t_i = 0.3] |p_i - (0.5, 0.5)|^2 + [t_i = 0.5] |p_i - (0, 0.6955)|^2
              + 1e-6 * sum_s (d + 1 - s) qdd_s(t_i)^2 / sum_s (d + 1 - s)

    where ``p_i`` is the end-effector position and ``qdd`` the DMP's joint accelerations; the weights favour
    smooth motion of the proximal joints, which move the whole arm.  It is :class:`ViaPoints` with one
    via-point, a goal, tolerances 0, ``weight = 1``, the planar arm's kinematics (:class:`PlanarArm`) and the
    joint weights ``d + 1 - s`` normalised by their sum (``ViaPoints.eq12()`` builds the same).
Built-in demonstration points (:func:`viapoints_in_workspace`)
    When the learner is given neither ``points`` nor ``goal``, it chooses one via-point at mid-time and a goal
    that the robot can reach by construction (see the function).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.dmp import minimum_jerk
from ..core.validation import finite_array, increasing_times, non_negative, positive
from ..robot.bounds import position_bounds
from .base import Evaluation, Rollout, Task
from .common import (AccelPenalty, check_joint_weights, check_settings, commanded_accelerations, positions,
                     robot_kinematics, tool_kinematics)

#: Default weight (m^-2) of the via-point and goal terms of :class:`ViaPoints`: errors count in cm^2.
WEIGHT = 1e4
#: Default weight (s^4/rad^2) of the acceleration term (that of the circle task, ``tasks.circle.ACCEL_WEIGHT``).
ACCEL_WEIGHT = 4.0
#: Share of the acceleration term in the initial motion's cost when the via-point task chooses its own points.
DEFAULT_ACCEL_SHARE = 0.3


class PlanarArm:
    """Forward kinematics of a planar arm of ``n_dof`` equal links: ``q`` (..., d) relative angles -> (..., 2)."""

    def __init__(self, n_dof=10, link_length=0.1):
        self.n_dof, self.link_length = int(n_dof), float(link_length)

    def __call__(self, q):
        angles = np.cumsum(q, axis=-1)
        return self.link_length * np.stack([np.cos(angles).sum(-1), np.sin(angles).sum(-1)], axis=-1)

    def __repr__(self):
        return f"planar arm of {self.n_dof} x {self.link_length:g} m links"


class ViaPoints(Task):
    """The tool through via-points at their times, optionally to a goal, smoothly (see the module docstring).

    Parameters
    ----------
    grid : array_like, shape (N,)
        The DMP's time grid (s); rollouts must have N steps.
    points : array_like, shape (M, D)
        Via-points (m), D = 2 or 3 (what ``kinematics`` returns); M may be 0 when there is a goal.
    times : array_like, shape (M,)
        Time (s) of each via-point, within the grid; the step nearest it carries the point.
    tolerance : float or array_like (M,)
        Radius (m) within which a via-point costs nothing; default 0.
    goal : array_like, shape (D,), optional
        Position (m) for the last step.
    goal_tolerance : float
        Its tolerance (m).
    weight : float
        Weight (m^-2) of the squared excess distances; default :data:`WEIGHT`.
    accel_weight : float
        Weight (s^4/rad^2) of the acceleration term; default :data:`ACCEL_WEIGHT`.
    joint_weights : array_like (d,), optional
        Per-joint weights of the acceleration term (default 1 each).
    normalise_joint_weights : bool
        Divide the weighted sum of squared accelerations by the sum of the weights (Eq. 12).
    kinematics : callable, optional
        ``q (..., d) -> positions (..., D)``; default: the end-effector frame of ``robot``.
    robot : RobotModel, optional
        For the default kinematics.
    """

    name = "viapoint"
    batched = True
    SETTINGS = ("points", "times", "tolerance", "goal", "goal_tolerance", "weight", "accel_weight",
                "joint_weights", "frame", "kinematics")

    def __init__(self, grid, points=(), times=(), tolerance=0.0, goal=None, goal_tolerance=0.0, weight=WEIGHT,
                 accel_weight=ACCEL_WEIGHT, joint_weights=None, normalise_joint_weights=False, kinematics=None,
                 robot=None):
        self.grid = increasing_times(grid, "grid")
        self.robot = robot
        self.kinematics = robot_kinematics(robot) if kinematics is None else kinematics
        if not callable(self.kinematics):
            raise ValueError(f"kinematics must be a callable q -> positions, got {type(kinematics).__name__}")
        pts = np.asarray(points, dtype=float) if np.size(points) else np.zeros((0, 0))
        if pts.ndim == 1:
            pts = pts[None]
        self.points = finite_array(pts, "points", ndim=2)
        self.via_times = finite_array(np.atleast_1d(np.asarray(times, dtype=float)) if np.size(times)
                                      else np.zeros(0), "times", ndim=1)
        m = self.points.shape[0]
        if self.via_times.size != m:
            raise ValueError(f"times must hold one time (s) per via-point ({m}), got {self.via_times.size}")
        tol = np.broadcast_to(np.asarray(tolerance, dtype=float), (m,)) if np.ndim(tolerance) == 0 \
            else np.asarray(tolerance, dtype=float)
        self.tolerances = finite_array(tol, "tolerance", shape=(m,)).copy()
        if np.any(self.tolerances < 0):
            raise ValueError(f"tolerance must be non-negative (m), got {self.tolerances.tolist()}")
        self.goal = None if goal is None else finite_array(goal, "goal", ndim=1)
        self.goal_tolerance = non_negative(goal_tolerance, "goal_tolerance")
        if m == 0 and self.goal is None:
            raise ValueError("points must hold at least one via-point ([[x, y, z], ...] with their times) unless "
                             "a goal is given")
        dims = {self.points.shape[1]} if m else set()
        dims |= set() if self.goal is None else {self.goal.size}
        if len(dims) > 1 or not dims <= {2, 3}:
            raise ValueError(f"points and goal must be 2-D or 3-D positions of one dimension, got "
                             f"points of shape {self.points.shape} and goal {None if goal is None else list(goal)}")
        self.dim = dims.pop()
        t0, t1 = self.grid[0], self.grid[-1]
        half = 0.5 * float(np.min(np.diff(self.grid)))
        for k, t in enumerate(self.via_times):
            if not t0 - half <= t <= t1 + half:
                raise ValueError(f"times[{k}] = {t:g} s is outside the motion, which lasts {t0:g} .. {t1:g} s")
        self.steps = np.array([int(np.argmin(np.abs(self.grid - t))) for t in self.via_times], dtype=int)
        self.weight = non_negative(weight, "weight")
        self.accel = AccelPenalty(accel_weight, joint_weights, normalise_joint_weights)

    @property
    def times(self):
        """The task's time grid (s)."""
        return self.grid

    @property
    def n_steps(self):
        return self.grid.size

    @property
    def accel_weight(self):
        return self.accel.weight

    # ----------------------------------------------------------------------------------------------------------
    @classmethod
    def eq12(cls, **kw):
        """The planar via-point task of Eq. 12 (Sec. IV-A): :class:`ViaPointTask` ``(**kw)``."""
        return ViaPointTask(**kw)

    @classmethod
    def from_params(cls, context, **params):
        """The task of the learner on ``context``'s grid, from the settings (see the class and docs/tasks.md).

        ``points``/``times``/``tolerance``, ``goal``/``goal_tolerance``, ``weight``, ``accel_weight``,
        ``joint_weights``, ``frame`` (a frame of the robot for the tool, default its end-effector frame) and
        ``kinematics`` (``"package.module:function"``, a callable ``q -> positions``).  With neither ``points``
        nor ``goal`` the points are :func:`default_points`.
        """
        check_settings(cls.name, params, cls.SETTINGS)
        if context.times is None:
            raise ValueError("task 'viapoint' needs the model's time grid (TaskContext.from_dmp)")
        kin = tool_kinematics(cls.name, params.pop("kinematics", None), params.pop("frame", None), context.robot)
        if "points" not in params and "goal" not in params:
            for name, value in default_points(context, kin).items():
                params.setdefault(name, value)                  # an accel_weight given by the user stays
        elif "times" not in params and np.size(params.get("points", ())):
            raise ValueError("task 'viapoint': times must give the time (s) of each of the points")
        check_joint_weights(cls.name, params, context)
        task = cls(context.times, kinematics=kin, robot=context.robot, **params)
        if context.q_initial is not None:
            got = np.shape(kin(np.asarray(context.q_initial)[0]))
            if got != (task.dim,):
                raise ValueError(f"task 'viapoint': the points are {task.dim}-D but the kinematics give "
                                 f"positions of shape {got}")
        return task

    # ----------------------------------------------------------------------------------------------------------
    def _term(self, tool, target, tolerance):
        d2 = np.sum((tool - target) ** 2, axis=-1)
        if tolerance == 0.0:
            return self.weight * d2, d2
        return self.weight * np.maximum(np.sqrt(d2) - tolerance, 0.0) ** 2, d2

    def evaluate(self, rollout):
        """Terms ``accel``, ``via``, ``goal``; errors ``via 1`` .. ``via M``, ``goal`` (m)."""
        q = positions(rollout, self.n_steps)
        qdd = commanded_accelerations(rollout)
        if qdd.shape != q.shape:
            raise ValueError(f"qdd_cmd must have the shape of q, {q.shape}, got {qdd.shape}")
        terms = {"accel": self.accel(qdd)}
        errors = {}
        # the whole path goes through the kinematics, not only the steps that carry a point: numpy's vectorised
        # cos/sin may round an element differently depending on the array around it, and Eq. 12's costs must
        # stay bit-identical to the path-wide computation of the paper's task
        tool = np.asarray(self.kinematics(q), dtype=float)           # (..., N, D)
        if self.points.shape[0]:
            via = np.zeros(q.shape[:-1])
            for m, (i, p, r) in enumerate(zip(self.steps, self.points, self.tolerances)):
                cost, d2 = self._term(tool[..., i, :], p, r)
                via[..., i] += cost
                errors[f"via {m + 1}"] = np.sqrt(d2)
            terms["via"] = via
        if self.goal is not None:
            goal = np.zeros(q.shape[:-1])
            cost, d2 = self._term(tool[..., -1, :], self.goal, self.goal_tolerance)
            goal[..., -1] += cost
            errors["goal"] = np.sqrt(d2)
            terms["goal"] = goal
        if q.ndim == 2:
            errors = {k: float(v) for k, v in errors.items()}
        return Evaluation.of(terms, errors)

    def describe(self):
        parts = [f"via {m + 1} ({', '.join(f'{x:.3f}' for x in p)}) m at {t:g} s"
                 + (f" +- {r:g} m" if r else "")
                 for m, (p, t, r) in enumerate(zip(self.points, self.via_times, self.tolerances))]
        if self.goal is not None:
            parts.append(f"goal ({', '.join(f'{x:.3f}' for x in self.goal)}) m"
                         + (f" +- {self.goal_tolerance:g} m" if self.goal_tolerance else ""))
        return f"viapoint: {'; '.join(parts)}; weight {self.weight:g}, accel_weight {self.accel.weight:g}"


class ViaPointTask(ViaPoints):
    """The 10-DoF planar-arm via-point task of Eq. 12 (Sec. IV-A), a :class:`ViaPoints` (module docstring)."""

    def __init__(self, n_dof=10, link_length=0.1, duration=0.5, rate=50.0, via_point=(0.5, 0.5), t_via=0.3,
                 goal_point=(0.0, 0.6955), accel_weight=1e-6):
        self.n_dof, self.link_length = int(n_dof), float(link_length)
        self.duration, self.rate = positive(duration, "duration"), positive(rate, "rate")
        self.via_point, self.t_via, self.goal_point = tuple(via_point), float(t_via), tuple(goal_point)
        grid = np.arange(int(round(self.duration * self.rate)) + 1) / self.rate
        weights = self.n_dof + 1 - np.arange(1, self.n_dof + 1)
        super().__init__(grid, points=[via_point], times=[t_via], goal=goal_point, weight=1.0,
                         accel_weight=accel_weight, joint_weights=weights, normalise_joint_weights=True,
                         kinematics=PlanarArm(self.n_dof, self.link_length))

    @property
    def goal_angles(self):
        return np.full(self.n_dof, np.pi / (self.n_dof + 1))

    def demonstration(self):
        """Times and the minimum-jerk joint trajectory ``(t, y, yd, ydd)`` from zero to the goal angles."""
        t = self.times
        y, yd, ydd = minimum_jerk(np.zeros(self.n_dof), self.goal_angles, t)
        return t, y, yd, ydd

    def end_effector(self, q):
        """Planar forward kinematics, ``q`` (..., d) relative joint angles -> (..., 2) positions."""
        return self.kinematics(q)


# ---------------------------------------------------------------------------------------------- demo points
def default_points(context, kinematics=None, accel_share=DEFAULT_ACCEL_SHARE):
    """The via-point task's settings when the user gives no points: ``{"points", "times", "goal",
    "accel_weight"}`` (plain lists and floats, for a YAML file).

    The via-point, at mid-time, is :func:`viapoints_in_workspace`'s (5-10 cm from the initial tool path, reachable
    by construction).  The goal is where the model ends: the tool at the DMP's joint goal ``g``.  PI2 learns the
    DMP's weights, not ``g`` (Eqs. 1-3), and the motion converges to ``g`` as the forcing term fades, so a goal
    elsewhere could not be learned; the goal term then keeps the learned motion arriving where it should.
    ``accel_weight`` is set so that on the initial motion the acceleration term is ``accel_share`` of the cost
    (as the circle task calibrates its own): with the fixed default of 4 s^4/rad^2, the accelerations of a
    10 s loop made 80 % of the panda demo's cost, and learning smoothed the loop instead of reaching the point.
    """
    if context.q_initial is None:
        raise ValueError("task 'viapoint' needs points (or the initial motion to choose them)")
    kin = robot_kinematics(context.robot) if kinematics is None else kinematics
    chosen = viapoints_in_workspace(context.robot, context.times, context.q_initial, kinematics=kin,
                                    with_goal=False)         # the goal is the model's end, below
    end = context.q_initial[-1] if context.dmp is None else np.asarray(context.dmp.goal, dtype=float)
    settings = {"points": np.round(chosen.points, 4).tolist(),
                "times": [round(float(t), 4) for t in chosen.times],
                "goal": np.round(np.asarray(kin(end), dtype=float), 4).tolist()}
    if context.dmp is not None:
        share = float(accel_share)
        if not 0.0 < share < 1.0:
            raise ValueError(f"accel_share must be in (0, 1), got {accel_share!r}")
        _, _, ydd = context.dmp.rollout(from_rest=True)
        probe = ViaPoints(context.times, kinematics=kin, robot=context.robot, accel_weight=1.0, **settings)
        ev = probe.evaluate(Rollout(t=context.times, q=context.q_initial, qdd_cmd=ydd, robot=context.robot))
        points, accel = float(ev.terms["via"].sum() + ev.terms["goal"].sum()), float(ev.terms["accel"].sum())
        settings["accel_weight"] = float(f"{share / (1.0 - share) * points / max(accel, 1e-300):.3g}")
    return settings


class WorkspacePoints(NamedTuple):
    """Via-points chosen by :func:`viapoints_in_workspace`: ``points`` (1, 3), ``times`` (1,), ``goal`` (3,),
    and the configurations ``q_via``, ``q_goal`` whose tool positions they are."""

    points: np.ndarray
    times: np.ndarray
    goal: np.ndarray
    q_via: np.ndarray
    q_goal: np.ndarray


def viapoints_in_workspace(robot, times, q_initial, min_offset=0.05, max_offset=0.10, step=0.3, margin=0.05,
                           seed=0, kinematics=None, tries=200, with_goal=True):
    """One via-point at mid-time and a goal that ``robot`` can reach, away from its initial tool path.

    The via-point is the tool position (``kinematics``, default the end-effector frame) of the initial motion's
    configuration at the step nearest mid-time, with every joint moved by up to ``step`` rad (uniform draws from
    ``numpy.random.default_rng(seed)``, kept ``margin`` rad inside the joint limits and inside the safety gate's
    position bounds, :mod:`dmp_learning.runtime.safety` with its default margin), so it is reachable by
    construction by a motion the gate lets through; a draw is kept when it moves the tool between ``min_offset``
    and ``max_offset`` m from where the initial motion has it at that time (the draw is tried at full size, then
    halved three times).  The goal is chosen likewise from the last configuration (``with_goal=False``: none is
    searched, and ``goal`` and ``q_goal`` are None).  Deterministic: the same arguments give the same points.

    Returns
    -------
    WorkspacePoints
    """
    times = increasing_times(times, "times")
    q_initial = finite_array(q_initial, "q_initial", shape=(times.size, None))
    kin = robot_kinematics(robot) if kinematics is None else kinematics
    d = q_initial.shape[1]
    lower, upper = np.full(d, -np.inf), np.full(d, np.inf)
    if robot is not None:
        gate_low, gate_high = position_bounds(robot.q_lower, robot.q_upper)
        lower = np.maximum(np.asarray(robot.q_lower, dtype=float) + margin, gate_low)[:d]
        upper = np.minimum(np.asarray(robot.q_upper, dtype=float) - margin, gate_high)[:d]
    min_offset, max_offset = positive(min_offset, "min_offset"), positive(max_offset, "max_offset")
    if max_offset <= min_offset:
        raise ValueError(f"max_offset ({max_offset:g} m) must exceed min_offset ({min_offset:g} m)")
    rng = np.random.default_rng(seed)
    i_mid = int(np.argmin(np.abs(times - 0.5 * (times[0] + times[-1]))))

    def perturbed(q, what):
        ref = np.asarray(kin(q), dtype=float)
        for _ in range(int(tries)):
            delta = rng.uniform(-step, step, d)
            for scale in (1.0, 0.5, 0.25, 0.125):
                qp = np.clip(q + scale * delta, np.minimum(lower, q), np.maximum(upper, q))
                p = np.asarray(kin(qp), dtype=float)
                if min_offset <= np.linalg.norm(p - ref) <= max_offset:
                    return p, qp
        raise ValueError(f"no {what} found {min_offset:g}-{max_offset:g} m from the initial tool path within "
                         f"{step:g} rad of its configuration in {tries} tries")

    p_via, q_via = perturbed(q_initial[i_mid], "via-point")
    p_goal, q_goal = perturbed(q_initial[-1], "goal") if with_goal else (None, None)
    return WorkspacePoints(points=p_via[None], times=np.array([times[i_mid]]), goal=p_goal, q_via=q_via,
                           q_goal=q_goal)
