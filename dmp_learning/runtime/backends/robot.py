"""What the robot backends share (``action`` and ``topic``): one rollout at a time on a joint_trajectory_controller.

A rollout goes through phases: ``start`` (waiting for the controller to be free and the arm at rest), ``approach``
(a minimum-jerk move to the reference's start, gated like the rollout), ``ready`` (the arm checked at the start),
``rollout`` (the reference brought to rest, stamped ``start_delay`` s ahead), ``verdict`` (a failed goal waits
for the controller's state: paused or failed?).  The executed trajectory is rebuilt from the joint states of
the reference's window.  While the controller_manager says the controller is not active the worker pauses: the
rollouts it holds go back to the learner as ``paused``.

As ros2_control's controller means its interface:

* Goals a default-configured controller accepts: the last point at rest (a rollout that does not end at rest gets
  a settle segment of ``settle_segment`` s bringing it to rest: executed and gated, not scored; see
  :func:`dmp_learning.runtime.jtc.at_rest`); ``path_tolerance``, ``goal_tolerance`` and ``goal_time_tolerance``
  set in every goal.
* Before the approach and before the rollout the measured state is checked: joint states newer than
  ``state_timeout``, every joint slower than ``rest_velocity``, and before the rollout within ``start_tolerance``
  of its first point.  What the controller plays before the stamped start (from its measured state to the first
  point) is gated too: for half of ``start_delay`` before the goal is sent, and for the time left until the
  stamped start once it is accepted (a goal accepted too late for that is canceled).
* The executed trajectory is rebuilt from the joint states stamped within the reference (matched by joint name,
  other joints ignored).
* ``controller_manager``'s ``list_controllers`` is polled: while the controller is not active (an e-stop, a
  deactivation) the worker takes no rollout and resumes when it is active again.
* At shutdown the goal under way is canceled (the controller then holds the arm where it is).

Subclasses say how a trajectory is sent, when it has ended and how a motion is stopped.  The node passes in its
clock, logger, the joint states' :class:`~dmp_learning.nodes.common.PublisherWatch`, the controller_manager's
``list_controllers`` client and a message factory ``msgs`` with ``trajectory(traj, start)`` (a JointTrajectory
stamped ``start`` on the node's clock, or unstamped for 0) and ``hold(q)`` (one point at ``q``, now).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .. import jtc, safety
from ..streaming import StateBuffer, executed_on_reference_grid
from . import Backend

RESULT_MARGIN = 10.0           # s past a trajectory's end before an unanswered goal counts as lost
ROBOT_TICK = 0.02              # s between steps of a robot rollout (light on the executor, which also takes the states)
LEAD_IN_MARGIN = 0.02          # s: an update period or two from a goal's acceptance to the controller's first sample
STATE_WAIT = 3.0               # s a rollout waits for fresh joint states, the arm at rest or at its start
VERDICT_WAIT = 2.0             # s a failed goal waits for the controller's state (paused or failed?)
# s a finished rollout waits for the joint states up to its end: they come on another DDS reader than the
# controller's answer, and on a loaded machine the last ones arrive after it
STATE_MARGIN = 5.0


@dataclass
class RobotRollout:
    """A rollout on a robot: the approach to its start, then the reference itself, each sent as one
    trajectory (``phase`` says which is under way)."""

    id: str
    ref: object                             # the reference (what the task scores)
    cmd: object = None                      # jtc.Commanded: the reference brought to rest (what is sent)
    phase: str = "start"                    # start | approach | ready | rollout | verdict
    since: float = 0.0                      # node-clock time the phase began
    t0: float = 0.0                         # node-clock time the current trajectory starts at
    duration: float = 0.0                   # its length (s)
    sent: float = 0.0                       # node-clock time it was sent
    deadline: float = 0.0                   # after this the controller's answer counts as lost
    spline: object = None                   # what the controller plays from t0 (rollout phase)
    feedback: list = field(default_factory=list)   # (controller stamp, desired q) of the action feedback
    goal: object = None                     # action: the future of the goal handle
    handle: object = None                   # action: the accepted goal's handle
    result: object = None                   # action: the future of its result
    pending: str = ""                       # verdict phase: the failure, until the controller's state is known
    poll: int = 0                           # verdict phase: controller_manager answers seen before it
    waiting: str = ""                       # why it waits (logged once)
    lead_from: tuple = None                 # rollout: (q, qd) measured when it was sent
    ended: object = None                    # node-clock time the controller said the rollout was over


class RobotBackend(Backend):
    """One rollout at a time on the controller ``controller_name``; subclasses send the trajectories.

    ``settings`` holds the node's parameters as they are now (``approach_time``, ``start_delay``,
    ``settle_segment``, ``goal_tolerance``, ``state_timeout``, ``start_tolerance``, ``rest_velocity``,
    ``busy_timeout``, ...); ``cm_client`` is the ``list_controllers`` client (``service_is_ready``,
    ``call_async``) or None with ``cm_note`` saying why the controller's state is not checked.
    """

    STOP_NOTE = ""          # what :meth:`stopped` says when the stop was not confirmed

    def __init__(self, gen, joints, answers, settings, clock, log, msgs, states_topic, state_watch,
                 controller_name, manager="", cm_client=None, cm_request=None, cm_note=""):
        self.gen, self.joints, self.answers, self.settings = gen, list(joints), answers, settings
        self.now, self.log, self.msgs = clock, log, msgs
        self.states = StateBuffer(self.joints)
        self.states_topic, self.state_watch = states_topic, state_watch
        self.controller_name = controller_name
        self.queue, self.current = deque(), None
        self.paused = None                                 # why the worker is paused, or None
        self.not_ready = ""                                # why the robot cannot take a rollout (logged once)
        self.manager, self.cm_client, self.cm_request, self.cm_note = manager, cm_client, cm_request, cm_note
        self.cm_call, self.cm_answers = None, 0

    # ---- the worker's side
    def ready(self):
        return not self.paused and not self.why_not_ready()

    def why_not_ready(self):
        """Why the robot cannot take a rollout now ('' if it can)."""
        latest = self.states.latest
        if latest is None or self.now() - latest[0] > 1.0:
            return f"no joint_states on {self.states_topic} (matched by the names {self.joints})"
        return self._link_down()

    def _link_down(self):
        """Why the controller cannot be reached ('' if it can)."""
        return ""

    def poll(self):
        self.state_watch.poll()
        self._poll_manager()
        why = self.why_not_ready()
        if why and why != self.not_ready:
            self.log.warning(f"not ready: {why}", throttle_duration_sec=10.0)
        self.not_ready = why
        return {"paused": self.paused} if self.paused else {}

    def take(self, rid, ref, last=False):
        if self.paused:
            self.answers.answer(rid, "paused", self.paused)
        else:
            self.queue.append(RobotRollout(rid, ref))

    def cancel(self, rid, why):
        """Cancel rollout ``rid`` (the goal under way, or one waiting in the queue): the arm holds."""
        for waiting in list(self.queue):
            if waiting.id == rid:
                self.queue.remove(waiting)
                self.answers.answer(rid, "failed", why)
        cur = self.current
        if cur is not None and cur.id == rid:
            self._stop_motion(cur)
            self._fail(why)

    def stop(self):
        cur = self.current
        if cur is None or cur.phase not in ("approach", "rollout", "verdict"):
            return None
        return cur.id, self._stop_motion(cur)

    def stopped(self, future):
        return "goal canceled, the arm holds" if future is not None and future.done() else self.STOP_NOTE

    # ---- the robot's state and the controller's
    def on_state(self, msg):
        """A sensor_msgs/JointState (unstamped ones take the node's time)."""
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.add(stamp if stamp > 0 else self.now(), msg.name, msg.position, msg.velocity, msg.effort)

    def _poll_manager(self):
        """Ask the controller_manager for the controller's state (one call at a time); the answer may pause or
        resume the worker."""
        if self.cm_client is None:
            if self.cm_note:
                self.log.info(self.cm_note)
                self.cm_note = ""
            return
        if self.cm_call is not None or not self.cm_client.service_is_ready():
            return
        self.cm_call = self.cm_client.call_async(self.cm_request())
        self.cm_call.add_done_callback(self.on_controllers)

    def on_controllers(self, future):
        """The answer of ``list_controllers``: pause while the controller is not active, resume when it is."""
        self.cm_call = None
        try:
            listed = {c.name: c.state for c in future.result().controller}
        except Exception as exc:                            # the service went away mid-call
            self.log.warning(f"{self.manager}/list_controllers failed: {exc}", throttle_duration_sec=10.0)
            return
        self.cm_answers += 1
        state = listed.get(self.controller_name)
        if state == "active":
            if self.paused:
                self.log.info(f"controller {self.controller_name} is active again: resuming")
            self.paused = None
            return
        why = (f"controller {self.controller_name} is {state}" if state else
               f"controller {self.controller_name} is not loaded") + f" ({self.manager}/list_controllers)"
        if why != self.paused:
            self.log.warning(f"{why}: pausing this worker; no rollout is taken until it is active again")
        self.paused = why
        while self.queue:                                   # not started: back to the learner, at no cost
            self.answers.answer(self.queue.popleft().id, "paused", why)

    # ---- one step, every ROBOT_TICK s
    def tick(self):
        now = self.now()
        if self.current is None and self.queue:
            if self.paused:
                while self.queue:
                    self.answers.answer(self.queue.popleft().id, "paused", self.paused)
                return
            self.current = self.queue.popleft()
            self.current.phase, self.current.since = "start", now
        cur = self.current
        if cur is None:
            return
        if cur.phase in ("start", "ready"):
            if self.paused:                                 # nothing sent yet: back to the learner, unspent
                self._fail(self.paused, status="paused")
                return
            self._prepare(cur, now)
            return
        if cur.phase == "verdict":
            self._verdict(cur, now)
            return
        if self.paused and not self._answered(cur):
            # a deactivated controller may never answer the goal it held (in Jazzy's release its cancel is an
            # invalid transition of the goal's state): give the rollout back now
            self._stop_motion(cur)
            self._fail(f"{self.paused}; the goal under way ({cur.phase}) was abandoned", status="paused")
            return
        finished = self._finished(cur, now)
        if finished is None:
            return
        ok, detail = finished
        if not ok:
            self._goal_failed(cur, f"{cur.phase}: {detail}")
        elif cur.phase == "approach":
            cur.phase, cur.since = "ready", now
        else:
            cur.ended = now if cur.ended is None else cur.ended
            latest = self.states.latest
            if (latest is None or latest[0] < cur.t0 + float(cur.ref.t[-1])) and now - cur.ended < STATE_MARGIN:
                return                                      # the states up to the end are still on their way
            self._collect(cur)

    # ---- before a goal: the controller free, the arm at rest (and at the rollout's start)
    def _wait(self, cur, now, why, limit, status="failed"):
        """Keep ``cur`` waiting for ``why`` to clear; after ``limit`` s fail it with ``why``."""
        if now - cur.since > limit:
            self._fail(why, status=status)
            return
        if why != cur.waiting:
            self.log.info(f"rollout {cur.id} waits: {why}", throttle_duration_sec=5.0)
        cur.waiting = why

    def _foreign_goal(self):
        """A goal of another client running on the controller, as a sentence, or ''."""
        return ""

    def _approach_start(self, now):
        """The stamp of an approach sent ``now`` (0: unstamped, the controller starts it at once)."""
        return 0.0

    def _prepare(self, cur, now):
        """Phase start (before the approach) or ready (after it): send the approach or the rollout once the
        controller is free and the measured state allows it."""
        s = self.settings
        busy = self._foreign_goal()
        if busy:
            self._wait(cur, now, busy, s.busy_timeout)
            return
        q, qd, why = self.states.start_state(now, s.state_timeout, s.rest_velocity, self.states_topic)
        if why:
            self._wait(cur, now, why, STATE_WAIT, status="lost" if "moving" not in why else "failed")
            return
        gap = np.abs(q - cur.ref.q[0])
        j = int(np.argmax(gap))
        if gap[j] > s.start_tolerance:
            if cur.phase == "ready":
                self._wait(cur, now, f"after the approach {self.joints[j]} is {gap[j]:.4g} rad from the rollout's "
                                     f"start (start_tolerance {s.start_tolerance:g} rad)", STATE_WAIT)
                return
            try:
                approach = self.gen.approach(q, cur.ref.q[0], s.approach_time)
            except safety.Refused as exc:
                self._fail(f"approach: the move to the start is unsafe ({exc})", status="refused")
                return
            self._send(cur, approach, self._approach_start(now), "approach")
            return
        ref = cur.ref
        cur.cmd = jtc.at_rest(ref.t, ref.q, ref.qd, ref.qdd, s.settle_segment)
        try:
            safety.check(cur.cmd.t, cur.cmd.q, cur.cmd.qd, cur.cmd.qdd, self.gen.limits)
            for t, lq, lqd, lqdd in jtc.lead_in(q, qd, ref.q[0], s.start_delay / 2, self.gen.dmp.dt):
                safety.check(t, lq, lqd, lqdd, self.gen.limits)
        except safety.Refused as exc:
            self._fail(f"the settle segment or the controller's move to the first point is unsafe ({exc})",
                       status="refused")
            return
        cur.lead_from = (q, qd)
        self._send(cur, cur.cmd, now + s.start_delay, "rollout")

    # ---- goals
    def _send(self, cur, traj, start, phase):
        """Send ``traj`` (stamped ``start``, or at once for 0) as the current trajectory of ``phase``."""
        now = self.now()
        cur.phase, cur.since, cur.sent, cur.waiting = phase, now, now, ""
        cur.t0 = start if start > 0 else now
        cur.duration = float(traj.t[-1] - traj.t[0])
        cur.deadline = cur.t0 + cur.duration + RESULT_MARGIN
        cur.feedback, cur.goal, cur.handle, cur.result = [], None, None, None
        cur.spline = jtc.Spline(jtc.Points(traj.t - traj.t[0], traj.q, traj.qd, traj.qdd), traj.q[0])
        self._dispatch(cur, self.msgs.trajectory(traj, start))

    def _dispatch(self, cur, msg):
        """Hand the JointTrajectory ``msg`` of ``cur`` to the controller."""
        raise NotImplementedError

    def _finished(self, cur, now):
        """``(ok, detail)`` once the current trajectory has ended, else None."""
        raise NotImplementedError

    def _answered(self, cur):
        """Whether the controller has answered the trajectory under way."""
        return False

    def _stop_motion(self, cur):
        """Stop the motion under way; returns a future to wait for, or None."""
        raise NotImplementedError

    def _played(self, cur):
        """After the rollout: why what the controller played does not match what was sent ('' if it does)."""
        return ""

    def _lead_in_refused(self, cur, now):
        """Once the rollout's goal is accepted: the controller starts its move to the first point at its next
        update and must reach the point at the stamped start, so that move lasts at least until then from now.
        Why it cannot be allowed (it would be faster than the gate allows, or the start has passed), or ''."""
        left = cur.t0 - now - LEAD_IN_MARGIN
        if left <= 0:
            return (f"the goal was accepted {now - cur.sent:.3f} s after it was sent, too close to its stamped "
                    f"start ({self.settings.start_delay:g} s after sending): the controller would jump to the first "
                    f"point")
        try:
            for t, q, qd, qdd in jtc.lead_in(cur.lead_from[0], cur.lead_from[1], cur.ref.q[0], left, self.gen.dmp.dt):
                safety.check(t, q, qd, qdd, self.gen.limits)
        except safety.Refused as exc:
            return (f"the goal was accepted {now - cur.sent:.3f} s after it was sent: the controller's move to the "
                    f"first point in the {left:.3f} s left is unsafe ({exc})")
        return ""

    # ---- after a goal
    def _goal_failed(self, cur, detail):
        """A goal failed: before the rollout is failed, ask whether the controller is still active (if not, the
        worker pauses and the rollout goes back to the learner unspent)."""
        if self.cm_client is None or not self.cm_client.service_is_ready():
            self._fail(detail)
            return
        cur.phase, cur.since, cur.pending, cur.poll = "verdict", self.now(), detail, self.cm_answers
        if self.cm_call is not None:
            cur.poll += 1                                  # the call under way may predate the failure
        self._poll_manager()

    def _verdict(self, cur, now):
        if self.cm_answers <= cur.poll and now - cur.since < VERDICT_WAIT:
            return
        if self.paused:
            self._fail(f"{self.paused}; {cur.pending}", status="paused")
        else:
            self._fail(cur.pending)

    def _collect(self, cur):
        ref = cur.ref
        self.current = None
        why = self._played(cur)
        if why:
            self.answers.answer(cur.id, "failed", f"rollout: {why}")
            return
        t, q, qd, eff = self.states.window(cur.t0, cur.t0 + float(ref.t[-1] - ref.t[0]))
        try:
            q, qd, qdd, eff = executed_on_reference_grid(t, q, qd, eff, ref.t - ref.t[0])
        except ValueError as exc:
            self.answers.answer(cur.id, "failed", f"joint_states on {self.states_topic}: {exc}")
            return
        settle = f"settle segment {cur.cmd.settle:.2f} s (not scored)" if cur.cmd.settle > 0 else ""
        self.answers.executed(cur.id, ref, q, qd, qdd, eff, detail=settle)

    def _fail(self, detail, status="failed"):
        cur, self.current = self.current, None
        self.answers.answer(cur.id, status, detail)
