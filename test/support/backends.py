"""Stand-ins for the ROS entities a generator backend is given (publishers, clients, futures, a logger, a message
factory), so the backends and the worker run in the unit tier without rclpy or DDS."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from dmp_learning.runtime import wire

WAM = [f"wam_j{i}" for i in range(1, 8)]


class Log:
    """A logger that keeps its lines as ``(level, text)``."""

    def __init__(self):
        self.lines = []

    def _log(self, level):
        return lambda text, **_: self.lines.append((level, text))

    def __getattr__(self, level):
        if level in ("info", "warning", "error"):
            return self._log(level)
        raise AttributeError(level)

    def said(self, words, level=None):
        return any(words in text and (level is None or lvl == level) for lvl, text in self.lines)


class Publisher:
    """What was published; ``readers`` subscriptions matched."""

    def __init__(self, readers=1):
        self.sent, self.readers = [], readers

    def publish(self, msg):
        self.sent.append(msg)

    def get_subscription_count(self):
        return self.readers


class Timer:
    def __init__(self, callback):
        self.callback, self.resets, self.cancels = callback, 0, 0

    def reset(self):
        self.resets += 1

    def cancel(self):
        self.cancels += 1


class Future:
    """A future done once :meth:`set` is called."""

    def __init__(self, value=None, done=False):
        self.value, self._done, self.callbacks = value, done, []

    def done(self):
        return self._done

    def result(self):
        return self.value

    def set(self, value):
        self.value, self._done = value, True
        for cb in self.callbacks:
            cb(self)

    def add_done_callback(self, cb):
        self.callbacks.append(cb)
        if self._done:
            cb(self)


class Client:
    """An action client (``send_goal_async``) or a service client (``call_async``) that keeps what it was sent."""

    def __init__(self, ready=True):
        self.ready, self.goals, self.calls = ready, [], []

    def server_is_ready(self):
        return self.ready

    service_is_ready = server_is_ready

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        future = Future()
        self.goals.append(SimpleNamespace(goal=goal, feedback=feedback_callback, uuid=goal_uuid, future=future))
        return future

    def call_async(self, request):
        future = Future()
        self.calls.append(future)
        return future


class GoalHandle:
    def __init__(self, accepted=True):
        self.accepted, self.result_future, self.canceled = accepted, Future(), 0

    def get_result_async(self):
        return self.result_future

    def cancel_goal_async(self):
        self.canceled += 1
        return Future(done=True)


class Messages:
    """The message factory: plain records of what would be sent."""

    def trajectory(self, traj, start):
        return SimpleNamespace(kind="trajectory", t=traj.t, q=traj.q, start=start)

    def hold(self, q):
        return SimpleNamespace(kind="hold", q=np.array(q))

    def goal(self, trajectory):
        return SimpleNamespace(kind="goal", trajectory=trajectory)

    def goal_uuid(self, goal_id):
        return bytes(goal_id)


def settings(**changed):
    """The generator's robot parameters at their defaults (as in nodes/generator.py), with ``changed``."""
    values = dict(approach_time=2.0, start_delay=0.2, settle_time=0.1, settle_segment=0.2, path_tolerance=0.0,
                  goal_tolerance=0.05, goal_time_tolerance=1.0, state_timeout=0.1, start_tolerance=0.01,
                  rest_velocity=0.01, busy_timeout=10.0)
    values.update(changed)
    return SimpleNamespace(**values)


class Clock:
    def __init__(self, now=1000.0):
        self.t = now

    def __call__(self):
        return self.t


def joint_state(stamp, names, q):
    """A sensor_msgs/JointState-like record."""
    sec = int(stamp)
    stamp_msg = SimpleNamespace(sec=sec, nanosec=int(round((stamp - sec) * 1e9)))
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp_msg), name=list(names), position=list(q), velocity=[],
                           effort=[])


def request(rid, theta, worker, joints=WAM, **meta):
    """A serialized rollout request of weights ``theta`` addressed to ``worker``."""
    return wire.encode(wire.pack("rollout_request", rid, {"theta": np.asarray(theta).reshape(1, -1)}, list(joints),
                                 worker=worker, **meta))


def decoded(outbox):
    return [wire.decode(m) for m in outbox]
