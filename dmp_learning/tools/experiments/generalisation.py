"""How a model behaves at goals it was not shown: a sweep of goals around the demonstrated one.

For each goal of the sweep the model is planned (:func:`~dmp_learning.runtime.play.plan`'s rollout, from rest)
in two formulations of Eq. 1:

``unscaled``  the package's: ``tau^2 y'' = alpha_z (beta_z (g - y) - tau y') + f(x)``, the forcing term fitted
              once and left as it is;
``scaled``    the classic one, ``... + f(x) (g - y0)``, i.e. the fitted forcing term multiplied per joint by
              ``(g - y0) / (g_demo - y0)``: it keeps the shape's proportions when the amplitude changes, and
              flips or grows without bound when ``g`` crosses or approaches ``y0``.

Measured per plan: the *overshoot*, the largest distance (rad, over joints and time) by which a joint leaves
the interval between its start and its goal; the *amplification*, the largest change of the motion against
the demonstrated one divided by the largest change of the goal (1 means the motion moves no further than the
goal did); and whether the safety gate refuses it, with the quantity it refuses first.  The demonstrated
motion's own overshoot is the baseline: a loop that returns to its start (the circle) leaves that interval
by its whole amplitude.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...runtime import safety
from ...runtime.play import generalised

OFFSETS = (-0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5)
FORMULATIONS = ("unscaled", "scaled")


@dataclass(frozen=True)
class Row:
    model: str
    formulation: str
    n_plans: int
    overshoot_demo: float       # rad, the model at its own goal
    overshoot_median: float     # rad, over the sweep
    overshoot_max: float        # rad, over the sweep
    worst_goal: str             # the sweep's goal with the largest overshoot
    refused: int                # plans the gate refuses
    at_start: float             # rad, overshoot with every joint's goal at its start (g = y0)
    amplification: float        # max over the sweep of max|q - q_demo| / max|g - g_demo|
    refusal: str                # what the gate refused first, over the sweep ("" if nothing)


def sweep_goals(dmp, offsets=OFFSETS):
    """``[(label, goal)]``: every offset added to all joints at once and to each joint alone, and the goal
    equal to the start (``g = y0``)."""
    out = [(f"all {d:+g}", dmp.goal + d) for d in offsets]
    for j, name in enumerate(dmp.joint_names):
        for d in offsets:
            if d:
                goal = dmp.goal.copy()
                goal[j] += d
                out.append((f"{name} {d:+g}", goal))
    out.append(("g = y0", dmp.y0.copy()))
    return out


def scaled_formulation(dmp, goal):
    """The model at ``goal`` in the classic formulation (forcing term scaled by ``(g - y0) / (g_demo - y0)``
    per joint); a joint whose demonstration ends where it starts gets an infinite scale if the goal moves."""
    amplitude = dmp.goal - dmp.y0
    change = np.asarray(goal, dtype=float) - dmp.y0
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(amplitude != 0, change / amplitude, np.where(change == 0, 1.0, np.inf))
    return replace(dmp, goal=np.asarray(goal, dtype=float), theta=dmp.theta * scale[:, None],
                   theta_e=dmp.theta_e * scale[:, None])


def overshoot(y0, goal, q):
    """Largest distance (rad) by which any joint of ``q`` (N, d) leaves ``[min(y0, g), max(y0, g)]``."""
    low, high = np.minimum(y0, goal), np.maximum(y0, goal)
    with np.errstate(invalid="ignore"):
        out = np.max(np.maximum(q - high, low - q))
    return float(max(out, 0.0)) if np.isfinite(out) else float("inf")


def _plan(dmp, goal, formulation, limits, q_demo):
    """(overshoot, refusal or "", amplification) of one goal in one formulation."""
    model = generalised(dmp, goal=goal) if formulation == "unscaled" else scaled_formulation(dmp, goal)
    with np.errstate(over="ignore", invalid="ignore"):
        q, qd, qdd = model.rollout(from_rest=True)
        shift = float(np.max(np.abs(model.goal - dmp.goal)))
        change = float(np.max(np.abs(q - q_demo)))
    try:
        safety.check(model.times(), q, qd, qdd, limits)
        refusal = ""
    except safety.Refused as exc:
        what = str(exc).split(" of ", 1)[0]
        at = str(exc).split(" at t = ", 1)[1].split(",", 1)[0] if " at t = " in str(exc) else ""
        refusal = f"{what} at t = {at}" if at else what
    amplification = change / shift if shift > 0 else (0.0 if change == 0 else float("inf"))
    return overshoot(model.y0, model.goal, q), refusal, (amplification if np.isfinite(change) else float("inf"))


def measure(name, dmp, limits, offsets=OFFSETS):
    """One :class:`Row` per formulation for ``dmp`` swept around its goal, checked against ``limits``."""
    goals = sweep_goals(dmp, offsets)
    q_demo = dmp.rollout(from_rest=True)[0]
    rows = []
    for formulation in FORMULATIONS:
        results = [_plan(dmp, goal, formulation, limits, q_demo) for _, goal in goals]
        over = np.array([r[0] for r in results])
        worst = int(np.argmax(np.where(np.isfinite(over), over, np.finfo(float).max)))
        refusals = sorted({r[1] for r in results if r[1]})
        rows.append(Row(name, formulation, len(goals), _plan(dmp, dmp.goal, formulation, limits, q_demo)[0],
                        float(np.median(over)), float(np.max(over)), goals[worst][0],
                        int(sum(bool(r[1]) for r in results)), results[-1][0],
                        float(max(r[2] for r in results)), "; ".join(refusals[:2])))
    return rows


def table(rows):
    """The rows as a Markdown table."""
    head = ("| model | formulation | plans | overshoot at the demo's goal (rad) | overshoot median (rad) | "
            "max (rad) | worst goal | g = y0 (rad) | amplification (max) | refused by the gate | first refusal |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(f"| {r.model} | {r.formulation} | {r.n_plans} | {r.overshoot_demo:.3g} | "
                     f"{r.overshoot_median:.3g} | {_big(r.overshoot_max)} | {r.worst_goal} | {_big(r.at_start)} | "
                     f"{_big(r.amplification)} | {r.refused} | {r.refusal or '-'} |")
    return "\n".join(lines)


def _big(x):
    return "inf" if not np.isfinite(x) else f"{x:.3g}"
