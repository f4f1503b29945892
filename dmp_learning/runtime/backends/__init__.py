"""The generator's backends (ROS-free): one per controller interface, behind :class:`Backend`.

=========  =======================================  ===========================================================
interface  backend                                  executes a reference as
=========  =======================================  ===========================================================
batch      :class:`~.batch.BatchBackend`            one request to the sim in batch mode, with the references
                                                    of the requests that came together
action     :class:`~.action.ActionBackend`          a FollowJointTrajectory goal to a joint_trajectory_controller
topic      :class:`~.topic.TopicBackend`            a JointTrajectory on the controller's topic, confirmed from
                                                    its controller_state
=========  =======================================  ===========================================================

The robot backends (action, topic) share :class:`~.robot.RobotBackend`: the approach to each rollout's start,
the checks of the measured state, pausing while the controller is not active, and rebuilding the executed
trajectory from the joint states.  Each backend is given the ROS entities it talks through (publishers,
clients, message factories) by the node, so its decisions are tested without ROS.
"""
from __future__ import annotations


class Backend:
    """What the worker asks of the robot or simulator that executes its references.

    The worker hands each gated reference to :meth:`take`; the backend answers the request itself (through the
    worker's :class:`~dmp_learning.runtime.worker.Answers`) when it is executed, refused, lost or paused.
    """

    interface = ""          # batch | action | topic: announced to the learner
    target = ""             # the topic or action the references go to (for log lines)

    def ready(self):
        """Whether the robot or simulator can take a rollout now."""
        raise NotImplementedError

    def poll(self):
        """Health checks, at every announcement; returns the announcement's extra fields (``{"paused": why}``)."""
        return {}

    def take(self, rid, ref, last=False):
        """Execute reference ``ref`` of request ``rid``; ``last``: the learner sends no other request for now."""
        raise NotImplementedError

    def cancel(self, rid, why):
        """Give up request ``rid`` (the learner stopped): the motion under way stops, the arm holds."""

    def stop(self):
        """At shutdown: stop the motion under way.  ``None`` if there was none, else ``(request id, future)``
        with the future (or None) the caller may wait for; :meth:`stopped` then says what happened."""
        return None

    def stopped(self, future):
        """One line on how the motion was stopped (after :meth:`stop`)."""
        return ""
