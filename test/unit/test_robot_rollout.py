"""A rollout on a robot (a joint_trajectory_controller): the generator rebuilds what the arm did from the
joint states, which travel on another DDS reader than the controller's answer.  The topic backend is built
without ROS and its tick called directly, so what is checked does not depend on timing."""
import time

import numpy as np
import pytest
from backends import Clock, Log, Messages, Publisher, decoded, settings

from dmp_learning.runtime.backends.robot import STATE_MARGIN, RobotRollout
from dmp_learning.runtime.backends.topic import TopicBackend
from dmp_learning.runtime.worker import Answers


@pytest.fixture(scope="module")
def gate(short_model):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.robot.model import load_robot
    from dmp_learning.runtime import safety
    from dmp_learning.runtime.reference import ReferenceGenerator

    robot = load_robot("wam7")
    return ReferenceGenerator(Dmp.load(short_model).reordered(robot.joint_names), safety.Limits.from_robot(robot))


def topic_backend(gen, clock, **changed):
    joints = list(gen.dmp.joint_names)
    answers = Answers("w1", joints, Publisher(readers=0), Log())
    backend = TopicBackend(gen, joints, answers, settings(**changed), clock, Log(), Messages(), "joint_states",
                           None, "joint_trajectory_controller", publisher=Publisher(),
                           target="joint_trajectory_controller/joint_trajectory",
                           state_topic="joint_trajectory_controller/controller_state", state_publishers=lambda: 1)
    return backend, answers


def finished_rollout(gen):
    """A topic backend whose current rollout ended (its trajectory and settle time are over), on a clock near
    the wall time (as a node's)."""
    clock = Clock(time.time())
    backend, answers = topic_backend(gen, clock, settle_time=0.0)
    ref = gen.reference(gen.dmp.theta)
    end = float(ref.t[-1])
    now = clock()
    backend.current = RobotRollout("r1", ref, phase="rollout", t0=now - end - 0.5, duration=end, deadline=now + 60)
    backend._confirmed = lambda cur: (True, "")          # the controller's state is the subject of other tests
    return backend, answers, ref


def states(backend, ref, t_from, t_to):
    """Joint states along the reference, stamped on the node's clock, for reference times in [t_from, t_to]."""
    t0 = backend.current.t0
    for t, q in zip(ref.t, ref.q):
        if t_from <= t <= t_to:
            backend.states.add(t0 + t, backend.joints, q)


def test_a_finished_rollout_waits_for_the_joint_states_up_to_its_end(gate):
    backend, answers, ref = finished_rollout(gate)
    backend.current.cmd = _cmd(ref)
    end = float(ref.t[-1])
    states(backend, ref, 0.0, end - 0.3)               # the last 0.3 s of states are still on their way
    backend.tick()
    assert decoded(answers.outbox) == [] and backend.current is not None
    states(backend, ref, end - 0.3 + 1e-9, end)
    backend.tick()
    (result,) = decoded(answers.outbox)
    assert result.id == "r1" and result.meta["status"] == "ok", result.meta
    assert backend.current is None
    # the states were the reference itself (stamped at ~1e9 s on the node clock: float rounding of 1e-7 s)
    assert np.allclose(result.group("q"), ref.q, atol=1e-6)


def test_states_that_never_reach_the_end_fail_the_rollout_with_the_reason(gate):
    backend, answers, ref = finished_rollout(gate)
    backend.current.cmd = _cmd(ref)
    states(backend, ref, 0.0, float(ref.t[-1]) - 0.3)
    backend.tick()
    assert decoded(answers.outbox) == []
    backend.current.ended -= STATE_MARGIN              # as if the margin had passed without another state
    backend.tick()
    (result,) = decoded(answers.outbox)
    assert result.meta["status"] == "failed" and "did not report its state throughout" in result.meta["detail"]
    assert backend.current is None


def _cmd(ref):
    from dmp_learning.runtime import jtc
    return jtc.at_rest(ref.t, ref.q, ref.qd, ref.qdd, 0.2)
