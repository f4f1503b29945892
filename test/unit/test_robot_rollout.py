"""A rollout on a robot (a joint_trajectory_controller): the generator rebuilds what the arm did from the
joint states, which travel on another DDS reader than the controller's answer.  The node is built in-process
and its timer callback called directly, so what is checked does not depend on timing."""
import numpy as np
import pytest

try:                                    # the topic interface confirms execution from the controller's state type
    from control_msgs.msg import JointTrajectoryControllerState  # noqa: F401
except ImportError:
    pytestmark = pytest.mark.skip(reason="the topic interface needs control_msgs' JointTrajectoryControllerState, "
                                         "which the venv's three-type control_msgs lacks (the full one is in the "
                                         "ros2_control tree's environment)")


def finished_rollout(ros, model):
    """A topic-interface generator whose current rollout ended (its trajectory and settle time are over)."""
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.nodes.generator import Generator, RobotRollout

    gen = ros(Generator, f"model:={model}", "interface:=topic", "settle_time:=0.0", "robot:=wam7")
    dmp = Dmp.load(model).reordered(gen.joints)
    ref = gen.gen.reference(dmp.theta)
    end = float(ref.t[-1])
    now = gen.now()
    gen.current = RobotRollout("r1", ref, phase="rollout", t0=now - end - 0.5, duration=end, deadline=now + 60)
    return gen, ref


def states(gen, ref, t_from, t_to):
    """Joint states along the reference, stamped on the node's clock, for reference times in [t_from, t_to]."""
    t0 = gen.current.t0
    for t, q in zip(ref.t, ref.q):
        if t_from <= t <= t_to:
            gen.states.add(t0 + t, gen.joints, q)


def answers(gen):
    from dmp_learning.runtime import wire
    return [wire.decode(m) for m in gen.outbox]


def test_a_finished_rollout_waits_for_the_joint_states_up_to_its_end(ros, short_model):
    gen, ref = finished_rollout(ros, short_model)
    end = float(ref.t[-1])
    states(gen, ref, 0.0, end - 0.3)                   # the last 0.3 s of states are still on their way
    gen.on_robot_tick()
    assert answers(gen) == [] and gen.current is not None
    states(gen, ref, end - 0.3 + 1e-9, end)
    gen.on_robot_tick()
    (result,) = answers(gen)
    assert result.id == "r1" and result.meta["status"] == "ok", result.meta
    assert gen.current is None
    # the states were the reference itself (stamped at ~1e9 s on the node clock: float rounding of 1e-7 s)
    assert np.allclose(result.group("q"), ref.q, atol=1e-6)


def test_states_that_never_reach_the_end_fail_the_rollout_with_the_reason(ros, short_model):
    from dmp_learning.nodes.generator import STATE_MARGIN

    gen, ref = finished_rollout(ros, short_model)
    states(gen, ref, 0.0, float(ref.t[-1]) - 0.3)
    gen.on_robot_tick()
    assert answers(gen) == []
    gen.current.ended -= STATE_MARGIN                  # as if the margin had passed without another state
    gen.on_robot_tick()
    (result,) = answers(gen)
    assert result.meta["status"] == "failed" and "did not report its state throughout" in result.meta["detail"]
    assert gen.current is None
