"""Helpers of the tests that learn on the real joint_trajectory_controller (test/support/ros2control.py's
``MockArm``): our generator and learner started against it, what the controller logged, ``/joint_states`` as
the test hears them, and the operator's Trigger calls."""
import threading

import numpy as np

from rosproc import Proc, call_until_answered, client_node, taught_model, wait_for

CONTROLLER = "/arm_controller"


def brief_model(path):
    """A 1.5 s taught loop at ``path``: each rollout on the (mock) arm takes about 3 s with its approach."""
    return taught_model(path, duration=1.5, n_basis=10, seed=4, hold=0.2, ramp=0.5)


def generator(arm, model, cwd, *args, interface="action"):
    return Proc("generator", ["generator", "--ros-args", "-p", f"model:={model}", "-p", f"interface:={interface}",
                              "-p", f"controller:={CONTROLLER}", "-p", "approach_time:=0.5", *args], arm.env, cwd)


def learner(arm, model, out, cwd, n_updates=1, n_rollouts=2, *args):
    return Proc("learner", ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}",
                            "-p", f"n_updates:={n_updates}", "-p", f"n_rollouts:={n_rollouts}",
                            "-p", "max_in_flight:=1",
                            "-p", "variance:=4.0", "-p", "coordination:=none", *args], arm.env, cwd)


def bag_of(out):
    """The rollouts and updates the learner logged; the bag must read without warnings (closed cleanly)."""
    from dmp_learning.bags.reader import Bag
    bag = Bag(out / "rollouts")
    assert not bag.warnings, bag.warnings
    read = lambda topic: [m for *_, m in bag.messages([topic])] if bag.counts.get(topic) else []
    return read("/rollouts"), read("/updates")


def controller_says(arm):
    """How often the controller logged each step of a goal's life."""
    log = arm.log()
    return {k: log.count(text) for k, text in (("received", "Received new action goal"),
                                              ("accepted", "Accepted new action goal"),
                                              ("succeeded", "Goal reached, success!"),
                                              ("canceled", "Canceling active action goal because cancel callback"),
                                              ("deactivated", "Deactivating controllers: [ arm_controller ]"),
                                              ("rejected_end", "Velocity of last trajectory point"))}


def oks(gen):
    """Rollouts the worker reported executed."""
    import re
    return len(re.findall(r"rollout \S+ ok\b", gen.log()))


class StateWatch:
    """/joint_states heard by the test itself, in a thread, until ``close()``."""

    def __init__(self, env):
        from sensor_msgs.msg import JointState
        self.samples, self._stop = [], threading.Event()
        self._ready = threading.Event()

        def spin():
            with client_node(env, "state_watch") as (node, spin_once):
                node.create_subscription(JointState, "/joint_states", lambda m: self.samples.append(
                    (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, np.array(m.position),
                     np.array(m.velocity))), 100)
                self._ready.set()
                while not self._stop.is_set():
                    spin_once(0.05)

        self._thread = threading.Thread(target=spin, daemon=True)
        self._thread.start()
        self._ready.wait(30)

    def moving(self, speed=0.05):
        return bool(self.samples) and np.max(np.abs(self.samples[-1][2])) > speed

    def close(self):
        self._stop.set()
        self._thread.join(timeout=10)


def call_trigger(env, service, resend=True):
    """Call a std_srvs/Trigger service; the first response to come (with ``resend``, the request is sent again
    while none comes: :func:`rosproc.call_until_answered`; without, None where its response was lost)."""
    from std_srvs.srv import Trigger
    with client_node(env, "operator") as (node, spin):
        client = node.create_client(Trigger, service)
        assert wait_for(client.service_is_ready, 30, spin), f"no service {service}"
        answer = call_until_answered(client, Trigger.Request(), spin, resend_after=5.0 if resend else 30.0)
        assert answer is not None or not resend, f"no answer from {service}"
        return answer


def stop_all(*procs):
    return [p.stop() for p in procs]


def a_rollout_goal_just_began(arm, gen, watch, n_ok, approach_time=0.5):
    """Wait until ``n_ok`` rollouts were executed and the controller is early in the next rollout's own goal,
    the arm moving: an operator action taken now lands with most of the rollout still ahead, never in the last
    moments of a goal about to end.  A rollout's goal is told from its approach (``approach_time`` long, and
    skipped where the arm is at the start already) by still running past ``approach_time`` + 0.2 s."""
    import time

    assert wait_for(lambda: oks(gen) >= n_ok, 90), gen.log()
    seen = {"accepted": controller_says(arm)["accepted"], "at": None}

    def under_way():
        says, now = controller_says(arm), time.monotonic()
        if says["accepted"] != seen["accepted"]:           # a new goal: time it from here
            seen.update(accepted=says["accepted"], at=now if says["accepted"] > says["succeeded"] else None)
        elif says["succeeded"] >= says["accepted"]:
            seen["at"] = None                              # it ended: wait for the next one
        return seen["at"] is not None and now - seen["at"] > approach_time + 0.2

    assert wait_for(under_way, 60), arm.log()[-3000:]
    assert wait_for(watch.moving, 10), arm.log()[-3000:]


def farthest_from_path(q, path):
    """How far (Euclidean, rad) the farthest of the samples ``q`` (n × dof) lies from the polyline through the
    states ``path`` (m × dof) in their order.  An executed trajectory rebuilt by linear interpolation of the
    joint states lies on it wherever those states were all heard; a state one listener missed changes the chord,
    not the distance by a step's length."""
    q, path = np.asarray(q, dtype=float), np.asarray(path, dtype=float)
    a, d = path[:-1], np.diff(path, axis=0)                          # segments a + s d, s in [0, 1]
    length2 = np.maximum(np.einsum("sj,sj->s", d, d), 1e-300)
    s = np.clip(np.einsum("nsj,sj->ns", q[:, None, :] - a[None], d) / length2, 0.0, 1.0)
    gap = q[:, None, :] - (a[None] + s[..., None] * d[None])
    return float(np.sqrt(np.einsum("nsj,nsj->ns", gap, gap)).min(axis=1).max())
