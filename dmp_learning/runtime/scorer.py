"""The handshake with a node of the user's that scores rollouts, for the external task (ROS-free).

The learner publishes each executed rollout on the task's rollout topic (``trajectory_msgs/JointTrajectory``,
the job id in ``header.frame_id``) and waits for its cost on the task's cost topic (``std_msgs/Float64MultiArray``,
the job id in ``layout.dim[0].label``): one value per time step, or one total.  A rollout whose cost does not
come within the task's ``timeout`` fails; an answer the task cannot read fails its rollout with the reason.

No rollout is sent before a node subscribes to the rollout topic (one published before that would be lost);
without one for ``no_worker_timeout`` seconds the run stops.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: trajectory_msgs/JointTrajectoryPoint fields and the Outcome arrays they carry
POINT_FIELDS = (("positions", "q"), ("velocities", "qd"), ("accelerations", "qdd"), ("effort", "effort"))


@dataclass
class ScoreRequest:
    """What to publish for one rollout to be scored: ``times`` from 0 (s), and per point field its rows."""
    job_id: str
    joint_names: list
    times: np.ndarray
    columns: dict          # point field -> list of rows, one per time


class ExternalScorer:
    """The rollouts waiting for their cost from the task's scoring node (``task``: an external task: its
    ``timeout``, ``cost_topic`` and ``costs_from_answer``); ``topic_name`` (the rollout topic) and ``folder``
    (the run's output) are for the logs."""

    def __init__(self, task, joint_names, topic_name, folder, log):
        self.task = task
        self.joint_names = list(joint_names)
        self.topic_name = topic_name
        self.folder = folder
        self.log = log
        self.awaiting = {}                                # job id -> (outcome, deadline)
        self.since = None                                 # since when no scoring node is subscribed
        self.timed_out = False

    def waiting(self, now, listening, patience):
        """True while no scoring node listens (``listening``: the rollout topic has a subscriber); after
        ``patience`` s of that, ``timed_out`` is set and the run should stop."""
        if listening:
            self.since = None
            return False
        if self.since is None:
            self.since = now
            self.log.warning(f"external task: waiting for a node that scores rollouts (a subscriber of "
                             f"{self.topic_name})")
        elif now - self.since > patience:
            self.log.error(f"external task: no node subscribed to {self.topic_name} for {patience:.0f} s; stopping "
                           f"with everything done so far saved in {self.folder}")
            self.timed_out = True
        return True

    def ask(self, job_id, outcome, now):
        """The executed rollout ``outcome`` of ``job_id`` waits for its cost until ``now + timeout``; returns what
        to publish for it (the columns the outcome holds for every time step)."""
        shape = np.shape(outcome.q)
        columns = {point: np.asarray(getattr(outcome, name)).tolist() for point, name in POINT_FIELDS
                   if getattr(outcome, name) is not None and np.shape(getattr(outcome, name)) == shape}
        self.awaiting[job_id] = (outcome, now + self.task.timeout)
        return ScoreRequest(job_id, self.joint_names, outcome.t - outcome.t[0], columns)

    def answer(self, label, data):
        """The cost answer ``data`` for rollout ``label``: its outcome, with its costs or failed with the reason;
        None if no rollout of that id waits for its cost."""
        if label not in self.awaiting:
            return None
        outcome, _ = self.awaiting.pop(label)
        try:
            outcome.costs = self.task.costs_from_answer(data)
        except ValueError as exc:
            outcome.status, outcome.detail = "failed", f"external task: {exc}"
        return outcome

    def expire(self, now):
        """``(job id, outcome)`` of every rollout whose cost did not come by its deadline: failed, with why."""
        out = []
        for jid, (outcome, deadline) in list(self.awaiting.items()):
            if now > deadline:
                del self.awaiting[jid]
                outcome.status = "failed"
                outcome.detail = (f"external task: no cost for {jid} on {self.task.cost_topic} within "
                                  f"{self.task.timeout:g} s")
                out.append((jid, outcome))
        return out
