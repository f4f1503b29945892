"""Using a model: a plan of the same movement from a new start, to a new goal, over a new duration (ROS-free).

A DMP generalises by its parameters of Eq. 1: the start ``y0``, the goal ``g`` and the time constant ``tau``.
:func:`plan` rolls the model out with the values asked for, its learned weights (both layers) unchanged, and
passes the result through the same safety gate as learning does (:class:`~.reference.ReferenceGenerator`).

Goal changes.  The package's forcing term is not scaled by ``g - y0`` (see :class:`~..core.dmp.Dmp`), so a
new goal moves the attractor only: the plan is the demonstrated motion plus the response of the critically
damped spring to the goal's shift, which cannot flip or grow when ``g`` comes close to ``y0`` or crosses it.

Duration.  Eq. 1 is invariant to a change of time scale: with ``tau' = k tau`` the positions are the same
curve in ``t / tau'``, velocities scale by ``1 / k`` and accelerations by ``1 / k^2``.  A plan refused for
its speed therefore tells by which factor it is too fast (:func:`slow_down_factor`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import safety
from .reference import Reference, ReferenceGenerator
from ..core.dmp import Dmp


class PlanError(ValueError):
    """A plan that cannot be made from the request (bad input, or the gate refuses it); ``str()`` says why."""


@dataclass(frozen=True)
class Plan:
    """A checked joint trajectory of a model: what ``play`` sends to the arm after the approach move."""

    joint_names: tuple
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    tau: float

    @property
    def duration(self):
        return float(self.t[-1])


def joint_values(text, joint_names, what="--goal"):
    """Joint values from ``text``: ``name=value,...`` (the joints not named keep ``None``) or one value per
    joint in the model's order.  Returns ``{name: value}``; raises :class:`PlanError` naming ``what``."""
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    if not items:
        raise PlanError(f"{what}: expected name=value[,name=value...] or {len(joint_names)} comma-separated "
                        f"values, got {text!r}")
    named = any("=" in s for s in items)
    out = {}
    if named:
        for item in items:
            name, sep, value = item.partition("=")
            name = name.strip()
            if not sep:
                raise PlanError(f"{what}: expected name=value, got {item!r}")
            if name not in joint_names:
                raise PlanError(f"{what}: unknown joint {name!r}; the model's joints are {', '.join(joint_names)}")
            out[name] = _number(value, f"{what} {name}")
    else:
        if len(items) != len(joint_names):
            raise PlanError(f"{what}: expected {len(joint_names)} values (one per joint: "
                            f"{', '.join(joint_names)}), got {len(items)}")
        out = {n: _number(v, f"{what} {n}") for n, v in zip(joint_names, items)}
    return out


def _number(text, what):
    try:
        value = float(text)
    except ValueError:
        raise PlanError(f"{what}: expected a number in rad, got {text!r}") from None
    if not np.isfinite(value):
        raise PlanError(f"{what}: expected a finite number in rad, got {text!r}")
    return value


def with_values(base, values, joint_names):
    """``base`` (d,) with the joints of ``values`` ({name: value}) replaced."""
    out = np.array(base, dtype=float)
    for name, value in values.items():
        out[list(joint_names).index(name)] = value
    return out


def generalised(dmp: Dmp, start=None, goal=None, tau=None):
    """The model with a new start ``y0``, goal ``g`` and time constant ``tau`` (Eq. 1), weights unchanged.

    The grid keeps its sample period ``dt``; a longer ``tau`` has proportionally more samples.
    """
    changes = {}
    if start is not None:
        changes["y0"] = np.asarray(start, dtype=float)
    if goal is not None:
        changes["goal"] = np.asarray(goal, dtype=float)
    if tau is not None:
        if not (np.isfinite(tau) and tau > 0):
            raise PlanError(f"--tau: expected a positive duration in s, got {tau!r}")
        changes.update(tau=float(tau), n_steps=dmp._steps_for(float(tau)))
    return replace(dmp, **changes) if changes else dmp


def slow_down_factor(qd, qdd, limits):
    """``(k, joint, what)``: the least factor ``k >= 1`` by which ``tau`` must grow for velocities (scaling as
    ``1/k``) and accelerations (``1/k^2``) to lie within the gate's limits; ``k = 1`` when they do."""
    v_lim = (1 - limits.margin) * np.asarray(limits.v_max, dtype=float)
    a_lim = (1 - limits.margin) * np.asarray(limits.a_max, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        kv = np.where(np.isfinite(v_lim), np.max(np.abs(qd), axis=0) / v_lim, 0.0)
        ka = np.where(np.isfinite(a_lim), np.sqrt(np.max(np.abs(qdd), axis=0) / a_lim), 0.0)
    j_v, j_a = int(np.argmax(kv)), int(np.argmax(ka))
    if max(kv[j_v], ka[j_a]) <= 1.0:
        return 1.0, None, None
    if kv[j_v] >= ka[j_a]:
        return float(kv[j_v]), limits.joint_names[j_v], "velocity"
    return float(ka[j_a]), limits.joint_names[j_a], "acceleration"


def plan(dmp: Dmp, limits: safety.Limits, start=None, goal=None, tau=None):
    """The model's movement from ``start`` to ``goal`` over ``tau`` s, checked by the gate.

    ``dmp`` must be in the robot's joint order (``Dmp.reordered``); ``start``/``goal`` default to the model's
    own, ``tau`` to its duration.  The plan starts at rest, as every rollout of learning does.

    Raises
    ------
    PlanError
        If a value is malformed, or the gate refuses the plan: its reason, and for speed the factor by which
        the plan is too fast with the least ``tau`` that would pass.
    """
    for name, value in (("--start", start), ("--goal", goal)):
        if value is not None and np.shape(value) != (dmp.n_dof,):
            raise PlanError(f"{name}: expected {dmp.n_dof} joint values, got shape {np.shape(value)}")
    model = generalised(dmp, start, goal, tau)
    gen = ReferenceGenerator(model, limits)
    try:
        ref = gen.reference(model.theta, model.theta_e if model.n_exc else None)
    except safety.Refused as exc:
        raise PlanError(_refusal(model, limits, exc)) from None
    return Plan(tuple(model.joint_names), ref.t, ref.q, ref.qd, ref.qdd, model.y0.copy(), model.goal.copy(),
                float(model.tau))


def _refusal(model, limits, exc):
    """The gate's reason, with the slow-down factor where the plan is too fast."""
    q, qd, qdd = model.rollout(from_rest=True)
    k, joint, what = slow_down_factor(qd, qdd, limits)
    low, high = limits.position_bounds
    inside = bool(np.all((q >= low) & (q <= high)))
    text = f"the safety gate refuses the plan: {exc}"
    if k > 1.0 and inside:
        text += (f"; it is {k:.3g}x too fast ({what} of {joint}): a duration of at least "
                 f"{k * model.tau:.3g} s (--tau) would pass the speed limits")
    return text


def approach(dmp: Dmp, limits: safety.Limits, q_now, q_start, duration):
    """The minimum-jerk move from the measured ``q_now`` to the plan's start, checked by the same gate
    (what learning runs before each rollout); raises :class:`PlanError` if it is unsafe."""
    try:
        return ReferenceGenerator(dmp, limits).approach(q_now, q_start, duration)
    except safety.Refused as exc:
        raise PlanError(f"the safety gate refuses the approach move to the start: {exc}") from None


def as_reference(p: Plan):
    """The plan as a :class:`~.reference.Reference` (what the controller clients send)."""
    return Reference(p.t, p.q, p.qd, p.qdd)


def request_from_points(joint_names, points, model_joints):
    """``(goal, start, tau)`` of a plan request given as trajectory points, as other nodes send it.

    ``points`` are ``(positions, time_from_start)`` pairs for the joints ``joint_names`` (a subset of
    ``model_joints``, any order).  The last point is the goal and its ``time_from_start`` the duration (0: the
    model's own); with two points, the first is the start.  Joints not named keep the model's values.
    Returns ``({name: goal}, {name: start} or None, tau or None)``; raises :class:`PlanError`.
    """
    names = [str(n) for n in joint_names]
    unknown = [n for n in names if n not in model_joints]
    if unknown:
        raise PlanError(f"joint_names: unknown joint(s) {', '.join(unknown)}; the model's joints are "
                        f"{', '.join(model_joints)}")
    if len(set(names)) != len(names):
        raise PlanError(f"joint_names: each joint once, got {names}")
    if not 1 <= len(points) <= 2:
        raise PlanError(f"points: expected 1 (the goal) or 2 (start, goal), got {len(points)}")
    values = []
    for k, (positions, _) in enumerate(points):
        positions = np.asarray(positions, dtype=float)
        if positions.shape != (len(names),) or not np.all(np.isfinite(positions)):
            raise PlanError(f"points[{k}].positions: expected {len(names)} finite values (one per joint_names), "
                            f"got {positions.tolist()}")
        values.append(dict(zip(names, positions.tolist())))
    duration = float(points[-1][1])
    if not (np.isfinite(duration) and duration >= 0):
        raise PlanError(f"points[{len(points) - 1}].time_from_start: expected a duration >= 0 s, got {duration}")
    return values[-1], (values[0] if len(points) == 2 else None), (duration or None)
