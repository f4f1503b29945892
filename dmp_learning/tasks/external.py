"""The ``external`` task: rollouts scored by the user's own node (a vision system, a person), ROS-free part.

The learner publishes every executed rollout and waits, at most ``timeout`` s, for its cost on a topic; a
rollout whose cost does not come fails with that reason, and the run goes on (an update in which no rollout
got its cost stops the run, as any update in which nothing executed).

Topics (relative to the learner's namespace; settings ``rollout_topic`` and ``cost_topic``)
    ``task/rollout`` (trajectory_msgs/JointTrajectory, published by the learner)
        ``header.frame_id`` is the rollout's id, ``header.stamp`` when it was published, ``joint_names`` the
        model's joints; one point per timestep of the DMP's grid with the *executed* ``positions``,
        ``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` (from 0).
    ``task/cost`` (std_msgs/Float64MultiArray, published by the user's node)
        ``layout.dim[0].label`` is the rollout id it scores, and ``data`` either holds one immediate cost per
        timestep (``N`` values, as the rollout's points) or one total (a single value, counted at the last
        timestep: PI2 then gives every timestep of the rollout the same cost-to-go).

Both are reliable (keep-all).  From a shell, a person can score a rollout with::

    ros2 topic echo /task/rollout --field header.frame_id
    ros2 topic pub --once /task/cost std_msgs/msg/Float64MultiArray \\
        "{layout: {dim: [{label: r1765-u0-k3, size: 1, stride: 1}]}, data: [4.2]}"
"""
from __future__ import annotations

import numpy as np

from .base import Task
from .common import check_settings

DEFAULT_TIMEOUT = 60.0


class ExternalTask(Task):
    """Costs that arrive from outside the learner.

    Parameters
    ----------
    n_steps : int
        Timesteps of the DMP's grid (the length of a per-timestep answer).
    timeout : float
        Seconds the learner waits for a rollout's cost after publishing it.
    rollout_topic, cost_topic : str
        Where the learner publishes the rollouts and listens for their costs.
    """

    name = "external"
    SETTINGS = ("timeout", "rollout_topic", "cost_topic")
    asynchronous = True            # the learner publishes rollouts and waits; evaluate() is never called

    def __init__(self, n_steps, timeout=DEFAULT_TIMEOUT, rollout_topic="task/rollout", cost_topic="task/cost"):
        self.n_steps = int(n_steps)
        if self.n_steps < 1:
            raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
        try:
            self.timeout = float(timeout)
        except (TypeError, ValueError):
            self.timeout = float("nan")
        if not (np.isfinite(self.timeout) and self.timeout > 0):
            raise ValueError(f"task setting timeout must be a positive number of seconds, got {timeout!r}")
        for name, topic in (("rollout_topic", rollout_topic), ("cost_topic", cost_topic)):
            if not isinstance(topic, str) or not topic.strip() or " " in topic:
                raise ValueError(f"task setting {name} must be a topic name, got {topic!r}")
        self.rollout_topic, self.cost_topic = rollout_topic, cost_topic

    @classmethod
    def from_params(cls, context, **params):
        check_settings(cls.name, params, cls.SETTINGS)
        return cls(len(context.times), **params)

    def costs_from_answer(self, values):
        """Per-timestep costs ``(N,)`` from an answer: N immediate costs, or one total (put at the last step).

        Raises
        ------
        ValueError
            For another number of values, or a NaN or infinite one.
        """
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size not in (1, self.n_steps):
            raise ValueError(f"the cost answer must hold 1 value (a total) or {self.n_steps} (one per timestep), "
                             f"got {values.size}")
        if not np.all(np.isfinite(values)):
            raise ValueError("the cost answer holds NaN or infinite values")
        if values.size == self.n_steps:
            return values.copy()
        costs = np.zeros(self.n_steps)
        costs[-1] = values[0]
        return costs

    def evaluate(self, rollout):
        raise ValueError("the external task's costs come from the user's node over ROS (task/cost); "
                         "it cannot score rollouts in-process")

    def describe(self):
        return f"external (costs from {self.cost_topic}, {self.timeout:g} s timeout)"
