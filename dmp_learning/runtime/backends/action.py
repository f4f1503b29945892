"""The ``action`` backend: each trajectory as a ``control_msgs/action/FollowJointTrajectory`` goal.

A result counts as success only if the goal SUCCEEDED with error code 0; a rejected, canceled or aborted goal
fails the rollout with the controller's status, code and text.  The action feedback (``desired`` at the
controller's stamps) must show the trajectory played on its own times; a speed-scaled execution fails the
rollout rather than being paired with the wrong reference times.  A goal of another client running on the
controller is never preempted: the worker waits up to ``busy_timeout`` s, then fails the rollout.
"""
from __future__ import annotations

import uuid

import numpy as np

from .. import jtc
from .robot import RESULT_MARGIN, RobotBackend


class ActionBackend(RobotBackend):
    """Goals through ``client`` (an action client: ``server_is_ready``, ``send_goal_async``) to ``target``.

    ``msgs`` also has ``goal(trajectory)`` (the goal with this worker's tolerances) and ``goal_uuid(bytes)``.
    """

    interface = "action"
    STOP_NOTE = "cancel requested"

    def __init__(self, *args, client, target, **kwargs):
        super().__init__(*args, **kwargs)
        self.client, self.target = client, target
        self.own_goals = set()                         # uuids of the goals this node sent
        self.running_goals = {}                        # uuid -> status of the controller's goals not ended

    def _link_down(self):
        return "" if self.client.server_is_ready() else f"no action server {self.target}"

    def on_goal_status(self, msg):
        """The action's ``_action/status`` (action_msgs/GoalStatusArray): the goals running on the controller."""
        self.running_goals = {bytes(s.goal_info.goal_id.uuid): s.status for s in msg.status_list
                              if s.status in jtc.RUNNING}

    def _foreign_goal(self):
        foreign = [u for u, status in self.running_goals.items() if u not in self.own_goals]
        if not foreign:
            return ""
        status = jtc.STATUS_NAMES[self.running_goals[foreign[0]]]
        return (f"another client's goal ({uuid.UUID(bytes=foreign[0])}, {status}) runs on {self.target}; "
                f"it is not preempted")

    def _dispatch(self, cur, msg):
        if not self.client.server_is_ready():
            self._fail(f"no action server {self.target}", status="lost")
            return
        goal_id = uuid.uuid4().bytes
        self.own_goals.add(goal_id)
        cur.goal = self.client.send_goal_async(self.msgs.goal(msg),
                                               feedback_callback=lambda fb, c=cur: self.on_feedback(c, fb),
                                               goal_uuid=self.msgs.goal_uuid(goal_id))

    def on_feedback(self, cur, msg):
        """A goal's feedback: the controller's desired positions at its stamps, kept for :meth:`_played`."""
        fb = msg.feedback
        idx = [list(fb.joint_names).index(j) for j in self.joints] if set(self.joints) <= set(fb.joint_names) else None
        if idx is None or len(fb.desired.positions) != len(fb.joint_names):
            return
        stamp = fb.header.stamp.sec + 1e-9 * fb.header.stamp.nanosec
        cur.feedback.append((stamp, np.asarray(fb.desired.positions, dtype=float)[idx]))

    def _finished(self, cur, now):
        if cur.result is None:
            if not cur.goal.done():
                return (False, f"no answer to the goal from {self.target}") if now > cur.sent + RESULT_MARGIN else None
            handle = cur.goal.result()
            if not handle.accepted:
                return False, f"goal rejected by {self.target} (the controller's log says why)"
            cur.handle, cur.result = handle, handle.get_result_async()
            if cur.phase == "rollout":
                why = self._lead_in_refused(cur, now)
                if why:
                    handle.cancel_goal_async()
                    return False, f"{why}; canceled"
        if not cur.result.done():
            # a controller that plays slower than the trajectory's times still reports progress: wait for it
            progressing = cur.feedback and now - self._feedback_age(cur) < 1.0
            if now > cur.deadline and not progressing:
                cur.handle.cancel_goal_async()
                return False, f"no result from {self.target} {RESULT_MARGIN:g} s after the end; canceled"
            return None
        res = cur.result.result()
        return jtc.result_outcome(res.status, res.result.error_code, res.result.error_string)

    def _feedback_age(self, cur):
        return cur.feedback[-1][0] if cur.feedback else -np.inf

    def _answered(self, cur):
        return cur.result is not None and cur.result.done()

    def _played(self, cur):
        times = np.array([s for s, _ in cur.feedback]) - cur.t0
        keep = (times >= 0) & (times <= cur.duration)
        return jtc.time_base_mismatch(cur.spline, times[keep], np.array([d for _, d in cur.feedback])[keep]
                                      if keep.any() else np.zeros((0, len(self.joints))))

    def _stop_motion(self, cur):
        """Cancel the goal under way; returns the cancel's future (None while the goal is not answered yet: it is
        canceled once accepted)."""
        if cur.handle is not None and cur.result is not None and not cur.result.done():
            return cur.handle.cancel_goal_async()
        if cur.goal is not None and not cur.goal.done():           # not answered yet: cancel once accepted
            cur.goal.add_done_callback(lambda f: f.result().cancel_goal_async() if f.result().accepted else None)
        return None
