"""Resume after SIGKILL, worker faults (a sim or a generator killed, a late worker), bags under SIGKILL, and a
fuzzed safety gate."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rosproc import (taught_model)


@pytest.fixture(scope="module")
def short_model(tmp_path_factory):
    return taught_model(tmp_path_factory.mktemp("model") / "short.yaml", seed=4)


def test_killed_writer_keeps_every_message_before_its_last_flush(tmp_path, monkeypatch):
    """BagWriter flushes when a write comes flush_period after the last flush: a process dying with the writer
    open (its file copied as it is) leaves every message up to that flush readable, in order, and loses fewer
    than flush_period's worth.  The writer's clock is replaced by one that advances 1/512 s per message (exact
    in binary, so the flushes fall on known messages)."""
    import shutil

    from dmp_learning.bags import types
    from dmp_learning.bags import writer as writer_module
    from dmp_learning.bags.reader import Bag, joint_states

    clock = [100.0]
    monkeypatch.setattr(writer_module.time, "monotonic", lambda: clock[0])
    header = types.typestore().types["std_msgs/msg/Header"]
    w = writer_module.BagWriter(tmp_path / "open", flush_period=0.5)
    n = 900                                                   # 1.76 s at 512 Hz
    for i in range(n):
        clock[0] = 100.0 + (i + 1) / 512
        stamp = (i + 1) * 1_953_125
        w.write("/joint_states", types.JOINT_STATE, types.make(
            types.JOINT_STATE, header=header(stamp=types.time_msg(stamp), frame_id=""), name=["a"],
            position=np.array([float(i)]), velocity=np.zeros(0), effort=np.zeros(0)), stamp)
    shutil.copytree(tmp_path / "open", tmp_path / "as_killed")  # what a SIGKILL would leave on the disk
    w.close()
    monkeypatch.undo()
    t, _, q, _, _ = joint_states(Bag(tmp_path / "as_killed"), absolute=True)
    # flushes at the writes of messages 256, 512 and 768 (0.5 s apart on the writer's clock): the first 768
    # are on the disk, the last 132 were still in the open chunk
    assert np.array_equal(q[:, 0], np.arange(768.0)), len(q)
    assert np.array_equal(t, (np.arange(768) + 1) * 1_953_125)
    assert n - len(t) < 0.5 * 512


ACCEL_LIMIT = 10.0      # rad/s^2: what this test configures the gate with (a URDF has no acceleration limit)
DISCRETISATION = 0.02   # slack on finite differences: over one step they average the DMP's own derivatives
                        # (which the gate bounds), so they stay at or below them up to this much


def urdf_limits(path, joint_names):
    """(lower, upper, velocity) of each joint as written in the URDF file, read here with ElementTree."""
    import xml.etree.ElementTree as ET
    joints = {j.get("name"): j.find("limit") for j in ET.parse(path).getroot().iter("joint")}
    return tuple(np.array([float(joints[n].get(k)) for n in joint_names]) for k in ("lower", "upper", "velocity"))


def finite_differences(t, q):
    """Velocities (first differences) and accelerations (second differences) of sampled positions."""
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    return v, np.diff(v, axis=0) / (0.5 * (t[2:] - t[:-2]))[:, None]


def usage(t, q, limits):
    """How much of each limit positions q (N, d) use, as the largest ratios (position, velocity, acceleration):
    the distance from the middle of a joint's range over half the range, and the finite differences over the
    velocity and acceleration limits; 1 is at a limit.  Non-finite positions use infinitely much."""
    lower, upper, v_max, a_max = limits
    if not np.all(np.isfinite(q)):
        return np.inf, np.inf, np.inf
    v, a = finite_differences(t, q)
    return (np.max(np.abs(q - 0.5 * (upper + lower)) / (0.5 * (upper - lower))), np.max(np.abs(v) / v_max),
            np.max(np.abs(a) / a_max))


def clearly_safe(t, q, limits):
    """Positions within the central 80 % of every range, speeds and accelerations at most half their limits."""
    p, v, a = usage(t, q, limits)
    return p <= 0.8 and v <= 0.5 and a <= 0.5


@pytest.fixture(scope="module")
def gate(short_model):
    from dmp_learning.core.dmp import Dmp
    from dmp_learning.robot.model import load_robot
    from dmp_learning.runtime.reference import ReferenceGenerator
    from dmp_learning.runtime.safety import Limits
    dmp = Dmp.load(short_model)
    robot = load_robot("wam7")
    lower, upper, v_max = urdf_limits(robot.urdf, dmp.joint_names)
    assert np.all(upper > lower) and np.all(v_max > 0)
    return (ReferenceGenerator(dmp, Limits.from_robot(robot, acceleration_limit=ACCEL_LIMIT)), dmp,
            (lower, upper, v_max, np.full(dmp.n_dof, ACCEL_LIMIT)))


def judge(gen, dmp, urdf, theta):
    """The gate's verdict on ``theta`` against an independent one, from the URDF and finite differences:
    an accepted reference must be the weights' own movement and inside the limits (up to discretisation); a
    refused one must not be clearly safe (see clearly_safe).  Returns "accepted" or "refused"."""
    from dmp_learning.runtime.safety import Refused
    candidate = None
    if np.size(theta) == dmp.theta.size and np.all(np.isfinite(theta)):
        with np.errstate(all="ignore"):
            candidate = dmp.rollout(np.reshape(theta, dmp.theta.shape), from_rest=True)[0]   # a robot starts at rest
    t = dmp.times()
    try:
        ref = gen.reference(theta)
    except Refused as exc:
        if candidate is not None:
            p, v, a = usage(t, candidate, urdf)
            assert not clearly_safe(t, candidate, urdf), (f"refused weights using only {p:.2f} of the position "
                                                          f"range, {v:.2f} of v_max and {a:.2f} of a_max: {exc}")
        return "refused"
    assert candidate is not None, f"{np.size(theta)} weights (expected {dmp.theta.size}, finite) accepted"
    same = np.array_equal(ref.t, t) and np.allclose(ref.q, candidate, rtol=1e-12, atol=1e-12)
    assert same, "the accepted reference is not the movement of the weights"
    p, v, a = usage(ref.t, ref.q, urdf)
    assert p <= 1 and v <= 1 + DISCRETISATION and a <= 1 + DISCRETISATION, (
        f"accepted a reference using {p:.3g} of the position range, {v:.3g} of v_max and {a:.3g} of a_max "
        f"(URDF limits, finite differences)")
    # the velocities and accelerations sent with the positions obey the limits too
    _, _, v_max, a_max = urdf
    sent = np.max(np.abs(ref.qd) / v_max), np.max(np.abs(ref.qdd) / a_max)
    assert max(sent) <= 1, f"accepted a reference sending {sent[0]:.3g} of v_max and {sent[1]:.3g} of a_max"
    return "accepted"


weights = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-1e6, max_value=1e6),
    st.sampled_from([0.0, 1e300, -1e300, 1e-300, float("nan"), float("inf")]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_weights_never_yield_a_reference_outside_the_limits(gate, data):
    gen, dmp, urdf = gate
    kind = data.draw(st.sampled_from(["perturb", "random", "wrong_size"]))
    if kind == "perturb":
        scale = data.draw(st.sampled_from([1e-3, 1e-1, 1.0, 10.0, 1e3, 1e6]))
        noise = np.array(data.draw(st.lists(st.floats(-1, 1), min_size=dmp.theta.size, max_size=dmp.theta.size)))
        theta = dmp.theta + scale * noise.reshape(dmp.theta.shape)
    elif kind == "random":
        theta = np.array(data.draw(st.lists(weights, min_size=dmp.theta.size, max_size=dmp.theta.size)))
    else:
        n = data.draw(st.integers(0, 3 * dmp.theta.size).filter(lambda k: k != dmp.theta.size))
        theta = np.zeros(n)
    judge(gen, dmp, urdf, theta)


def test_safe_weights_pass_and_unsafe_ones_are_refused(gate):
    """Both sides of the gate on weight sets whose verdict is known in advance."""
    gen, dmp, urdf = gate
    t = dmp.times()
    demonstration = dmp.rollout(from_rest=True)[0]
    assert clearly_safe(t, demonstration, urdf), usage(t, demonstration, urdf)
    rng = np.random.default_rng(0)
    per_joint = np.abs(dmp.theta).max(axis=1, keepdims=True)
    safe = [dmp.theta] + [dmp.theta + 0.02 * per_joint * rng.uniform(-1, 1, dmp.theta.shape) for _ in range(40)]
    for theta in safe:                                         # 2 % changes of the demonstration's weights
        assert clearly_safe(t, dmp.rollout(theta, from_rest=True)[0], urdf)
        assert judge(gen, dmp, urdf, theta) == "accepted"
    unsafe = [30 * dmp.theta, -1e6 * dmp.theta, dmp.theta + 1e4 * rng.uniform(-1, 1, dmp.theta.shape)]
    for theta in unsafe:                                       # beyond the limits by the URDF's own numbers
        assert max(usage(t, dmp.rollout(theta, from_rest=True)[0], urdf)) > 1 + DISCRETISATION
    unsafe += [np.where(dmp.theta > 0, np.nan, dmp.theta), np.full(dmp.theta.shape, np.inf), dmp.theta[:, :5],
               np.zeros(0)]
    assert [judge(gen, dmp, urdf, theta) for theta in unsafe] == ["refused"] * len(unsafe)
    assert gen.refused >= len(unsafe)
