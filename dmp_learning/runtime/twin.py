"""A simulated arm behind a joint_trajectory_controller, as plain numpy (ROS-free): the ``sim`` node's realtime mode.

:class:`ControllerTwin` keeps what the controller keeps -- the trajectory it follows (:class:`Execution`), where
it holds the arm between trajectories, whether it and the joint_state_broadcaster are active -- and advances the
simulated arm to a clock in control periods.  The rules for goals, splines and tolerances are
:mod:`dmp_learning.runtime.jtc`'s; the node turns messages into calls of this class and its results into messages.

An execution's ``goal`` is the action goal it answers (an object with ``is_cancel_requested``; None for a
trajectory from the topic) and ``done`` the future its answer is set on (``done()``, ``set_result(verdict)``).
``log`` is a logger with ``info``, ``warning`` and ``error`` that accept ``throttle_duration_sec``, as rclpy's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import jtc

BROADCASTER = "joint_state_broadcaster"
FEEDBACK_PERIOD = 0.05          # s between action feedback messages (the controller's action_monitor_rate, 20 Hz)
MAX_CATCH_UP = 1.0              # s of simulated time one control tick may catch up after a stall


class Execution:
    """The trajectory the simulated controller is following: its spline, start time and tolerances, and the
    action goal it answers (None for a trajectory from the topic)."""

    def __init__(self, spline, t0, tol, goal=None):
        self.spline, self.t0, self.tol, self.goal = spline, t0, tol, goal
        self.tau = None                          # trajectory time (s from t0) simulated so far; slower when scaled
        self.verdict = None
        self.done = None                         # the future the goal's answer is set on
        self.last_feedback = -np.inf

    def cancel_requested(self):
        return self.goal is not None and self.goal.is_cancel_requested


@dataclass
class Tick:
    """One control tick: ``times`` (steps + 1,) from the last simulated time, the reference followed there and
    the simulator's result (``res.q[0]`` is the state the tick started from); ``tau`` the trajectory's own times
    (None while holding) and ``execution`` the trajectory followed (None while holding)."""

    times: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    res: object
    tau: np.ndarray = None
    execution: Execution = None

    def published(self, rate, publish_rate):
        """Indices of the samples to publish on joint_states: every publish period of the tick, the last
        included (all of them after a stall of the timer)."""
        steps = self.times.size - 1
        every = max(int(round(rate / publish_rate)), 1)
        return range(steps - every * ((steps - 1) // every), steps + 1, every)


class ControllerTwin:
    """The simulated controller ``name`` and its arm: ``sim`` a :class:`~dmp_learning.robot.simulator.
    ComputedTorqueSim`, ``joints`` its joint names, ``q``/``qd`` the state it starts at (at rest)."""

    def __init__(self, sim, joints, q, qd, tolerances, *, name, log, active=True, speed_scaling=1.0,
                 allow_nonzero_end_velocity=False, allow_partial=False):
        self.sim, self.joints, self.log = sim, list(joints), log
        self.q, self.qd = np.array(q, dtype=float), np.array(qd, dtype=float)
        self.q_meas = self.q.copy()
        self.tolerances, self.speed_scaling = tolerances, speed_scaling
        self.allow_end_velocity, self.allow_partial = allow_nonzero_end_velocity, allow_partial
        self.name = name
        self.states = {name: "active" if active else "inactive", BROADCASTER: "active"}
        self.execution = None
        self.hold = self.q.copy()                         # where the arm is held between trajectories
        self._unanswered = []                             # goals a deactivation left without an answer
        self._last = None                                 # the simulated time reached

    @property
    def running(self):
        return self.states[self.name] == "active"

    @property
    def broadcasting(self):
        return self.states[BROADCASTER] == "active"

    # ------------------------------------------------------------------------------------------ trajectories
    def plan(self, names, times, positions, velocities, accelerations, stamp, now, tolerances, goal=None):
        """Check a trajectory as the controller does (``stamp`` its header's, s; 0: start now); an
        :class:`Execution` reached from the state now, or :class:`jtc.GoalError`."""
        points = jtc.validate(self.joints, names, times, positions, velocities, accelerations, self.hold,
                              allow_nonzero_end_velocity=self.allow_end_velocity, allow_partial=self.allow_partial)
        t0 = stamp if stamp > 0 else now
        if t0 + points.t[-1] < now:
            raise jtc.GoalError(jtc.OLD_HEADER_TIMESTAMP, f"the trajectory ended {now - t0 - points.t[-1]:.3f} s "
                                "ago (header.stamp in the past)")
        return Execution(jtc.Spline(points, self.q_meas, self.qd, t_before=now - t0), t0, tolerances, goal)

    def follow_topic(self, execution):
        """A trajectory from the topic: it replaces a running goal's trajectory and keeps the goal, its tolerances
        and its answer; otherwise it replaces whatever runs."""
        current = self.execution
        if current is not None and current.goal is not None:
            execution.goal, execution.done, execution.tol = current.goal, current.done, current.tol
            self.execution = execution
            return
        self.replace(execution)

    def replace(self, execution):
        """A new goal replaces the running one.  The controller means to answer the old goal CANCELED with
        INVALID_GOAL ("Current goal cancelled due to new incoming action."), but drops its handle first, which
        cancels it with an empty result: that is what its client gets, here too."""
        if self.execution is not None and self.execution.goal is not None:
            self.finish(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
        for dropped in self._unanswered:                  # goals a deactivation left unanswered are dropped now
            if not dropped.done():
                dropped.set_result(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
        self._unanswered = []
        self.execution = execution

    def finish(self, verdict, reached_end=False, answer=True):
        """End the current trajectory with ``verdict``: the arm holds the last point when the trajectory reached
        its end (as the controller keeps commanding it), where it is otherwise (aborted, canceled, stopped).
        ``answer=False`` leaves its goal unanswered until the next goal is accepted."""
        execution, self.execution = self.execution, None
        at_end = reached_end and execution is not None and execution.spline is not None
        self.hold = execution.spline.q_end.copy() if at_end else self.q_meas.copy()
        if execution is None:
            return
        if verdict.code != jtc.SUCCESSFUL:
            self.log.warning(f"trajectory ended: {jtc.CODE_NAMES[verdict.code]}: {verdict.message}")
        if execution.done is not None and not execution.done.done():
            if answer:
                execution.done.set_result(verdict)
            else:
                self._unanswered.append(execution.done)

    def switch(self, name, active):
        """Activate or deactivate a controller; deactivating the trajectory controller cancels its goal and holds
        the arm where it is, as the controller's on_deactivate does."""
        was = self.states.get(name) == "active"
        self.states[name] = "active" if active else "inactive"
        if name == self.name and was and not active:
            # The controller means to cancel the goal (INVALID_GOAL, "Current goal cancelled during deactivate
            # transition."), but in this release its goal handle refuses the transition from EXECUTING: the
            # goal stays unanswered until the next accepted goal drops it (then CANCELED, empty result).
            self.finish(jtc.Verdict(jtc.INVALID_GOAL, "Current goal cancelled during deactivate transition.",
                                    canceled=True), answer=False)
        if name == self.name and active and not was:
            self.hold = self.q_meas.copy()                # activation holds the state it finds
        if was != active:
            self.log.info(f"{'activated' if active else 'deactivated'} {name}")

    def set_tolerances(self, **change):
        """Change the controller's ``path``, ``goal``, ``goal_time`` or ``goal_velocity`` tolerance."""
        t = self.tolerances
        self.tolerances = jtc.Tolerances(change.get("path", t.path), change.get("goal", t.goal),
                                         change.get("goal_time", t.goal_time), t.path_velocity,
                                         change.get("goal_velocity", t.goal_velocity))

    # ----------------------------------------------------------------------------------------------- control
    def advance(self, now):
        """Advance the arm to ``now`` in control periods, following the current trajectory (at ``speed_scaling``
        of its times); the :class:`Tick`, or None when no control period has passed or the simulation failed."""
        if self._last is None or now < self._last:
            self._last = now                     # the first tick, or a simulated clock that started or was reset
            return None
        if now - self._last > MAX_CATCH_UP:
            self.log.warning(f"the simulation fell {now - self._last:.2f} s behind the clock; "
                             f"skipping all but {MAX_CATCH_UP:g} s", throttle_duration_sec=5.0)
            self._last = now - MAX_CATCH_UP
        steps = int((now - self._last) * self.sim.rate + 1e-9)
        if steps < 1:
            return None
        grid = np.arange(steps + 1) / self.sim.rate       # relative: absolute clock times lose the last digits
        times = self._last + grid
        self._last = times[-1]
        ex = self.execution
        if ex is not None and ex.cancel_requested():
            self.finish(jtc.Verdict(jtc.SUCCESSFUL, "", canceled=True))
            ex = None
        tau = None
        if ex is None:
            q_ref = np.repeat(self.hold[None], steps + 1, axis=0)
            qd_ref = qdd_ref = np.zeros_like(q_ref)
        else:
            if ex.tau is None:                            # from the simulated time it starts at (it may lag the clock)
                ex.tau = float(times[0] - ex.t0)
            tau = ex.tau + grid * self.speed_scaling     # the trajectory's own time, slower when speed-scaled
            ex.tau = float(tau[-1])
            q_ref, qd_ref, qdd_ref = ex.spline.sample(tau)
            qd_ref, qdd_ref = qd_ref * self.speed_scaling, qdd_ref * self.speed_scaling ** 2
        try:
            res = self.sim.run(grid, q_ref, qd_ref, qdd_ref, q0=self.q, qd0=self.qd)
        except ValueError as exc:                          # e.g. friction the integrator cannot hold here
            self.log.error(f"simulation step failed, the arm holds: {exc}", throttle_duration_sec=5.0)
            if ex is not None:
                self.finish(jtc.Verdict(jtc.PATH_TOLERANCE_VIOLATED, f"the simulation failed: {exc}"))
            return None
        self.q, self.qd = res.q_true[-1].copy(), res.qd_true[-1].copy()
        self.q_meas = res.q[-1].copy()
        return Tick(times, q_ref, qd_ref, qdd_ref, res, tau, ex)

    def judge(self, tick, now):
        """The tolerances over ``tick``: ends the trajectory on a verdict; the desired state (positions,
        velocities) to send as the goal's feedback when one is due, else None."""
        ex = tick.execution
        if ex is None:
            return None
        res = tick.res
        # the measured velocities against the trajectory's, in its own time
        verdict = jtc.judge(ex.spline, ex.tol, self.joints, tick.tau[1:], res.q[1:], res.qd[1:] / self.speed_scaling)
        if verdict.code is not None:
            self.finish(verdict, reached_end=verdict.code == jtc.SUCCESSFUL)
        elif ex.goal is not None and now - ex.last_feedback >= FEEDBACK_PERIOD:
            ex.last_feedback = now
            return verdict.desired
        return None
