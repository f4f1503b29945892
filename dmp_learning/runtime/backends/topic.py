"""The ``topic`` backend: each trajectory on the controller's ``joint_trajectory`` topic.

The controller answers nothing there (it drops an invalid message, and ignores the topic while inactive), so
execution is confirmed from its ``controller_state``: the controller must have followed the trajectory, on its
times, to the end, and the arm must end within ``goal_tolerance`` of the last point.  Nothing says when the
controller starts a trajectory stamped "now", so approaches are stamped ``start_delay`` s ahead as well.
"""
from __future__ import annotations

import numpy as np

from .. import jtc
from ..streaming import StateBuffer
from .robot import RobotBackend


class TopicBackend(RobotBackend):
    """Trajectories published by ``publisher`` (``publish``, ``get_subscription_count``) on ``target``;
    ``state_publishers()`` counts the publishers of ``state_topic`` (the controller's controller_state)."""

    interface = "topic"
    STOP_NOTE = "hold commanded"

    def __init__(self, *args, publisher, target, state_topic, state_publishers, **kwargs):
        super().__init__(*args, **kwargs)
        self.publisher, self.target = publisher, target
        self.state_topic, self.state_publishers = state_topic, state_publishers
        self.controller_state = StateBuffer(self.joints)     # the controller's reference, by its stamps

    def _link_down(self):
        if self.publisher.get_subscription_count() == 0:
            return f"no controller listens on {self.target}"
        if self.state_publishers() == 0:
            return (f"no {self.state_topic} from the controller: its execution of a trajectory could not be "
                    f"confirmed, so the worker takes no rollout")
        return ""

    def on_controller_state(self, msg):
        """A control_msgs/JointTrajectoryControllerState: the reference the controller followed, by its stamps."""
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.controller_state.add(stamp, msg.joint_names, msg.reference.positions)

    def _approach_start(self, now):
        # nothing says when the controller starts a trajectory stamped "now": stamp it ahead, so its
        # controller_state can be checked against it
        return now + self.settings.start_delay

    def _dispatch(self, cur, msg):
        if self.publisher.get_subscription_count() == 0:
            self._fail(f"no controller listens on {self.target}", status="lost")
            return
        self.publisher.publish(msg)

    def _finished(self, cur, now):
        if now < cur.t0 + cur.duration + self.settings.settle_time:
            return None
        return self._confirmed(cur)

    def _confirmed(self, cur):
        """``(ok, detail)`` from the controller's controller_state over the trajectory: it must have followed
        our trajectory, on its times, to the end."""
        t, ref, _, _ = self.controller_state.window(cur.t0, cur.t0 + cur.duration)
        inside = (t >= 0) & (t <= cur.duration) if t.size else t.astype(bool)
        if not inside.any() or t[-1] < cur.duration - 0.05:
            return False, (f"{self.state_topic} did not report the controller following the trajectory to its end "
                           f"(inactive, or it dropped the message as invalid: its log says why)")
        why = jtc.time_base_mismatch(cur.spline, t[inside], ref[inside])
        if why:
            return False, f"the controller did not play what was sent: {why}"
        tolerance = self.settings.goal_tolerance
        if tolerance > 0 and self.states.latest is not None:
            gap = np.abs(self.states.latest[1] - cur.spline.q_end)
            j = int(np.argmax(gap))
            if gap[j] > tolerance:
                return False, (f"{self.joints[j]} ended {gap[j]:.4g} rad from the last point (goal_tolerance "
                               f"{tolerance:g} rad)")
        return True, ""

    def _stop_motion(self, cur):
        """Command a hold where the arm is (during an approach or a rollout); no future to wait for."""
        if cur.phase in ("approach", "rollout") and self.states.latest is not None:
            self.publisher.publish(self.msgs.hold(self.states.latest[1]))
        return None
