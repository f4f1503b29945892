"""The safety gate for a real arm (dmp_learning.runtime.safety): per-joint velocity, acceleration, deceleration
and jerk limits from the URDF and a ros2_control joint_limits file, torques by inverse dynamics against the
effort limits, a workspace box; each check refuses a violating reference naming the joint, the time and the
value in one line, and passes a compliant one.

The WAM figures are those of config/wam7.urdf, from /work/shared/reference/wam7.md: velocity limits are
OpenRAVE's ``maxvel`` (rdiankov/openrave, src/robots/wam7.kinbody.xml; wam7.md 3b), effort limits the
continuous torques from Barrett's motor specifications times the WAM User's Manual (D1001) Table 8 ratios
(wam7.md 3c), the gravity torques and the tool-plate height those computed in wam7.md 8 from libbarrett's
wam7w.conf inertials and the manual's Table 5 DH parameters.
"""
import re

import numpy as np
import pinocchio as pin
import pytest

from dmp_learning.robot.model import inverse_dynamics, load_robot
from dmp_learning.runtime import safety
from dmp_learning.runtime.safety import Limits, Refused, Workspace, check, load_joint_limits, screen

WAM = [f"wam_j{i}" for i in range(1, 8)]
Q_C = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])                 # wam7.md 5: the working configuration
Q_HORIZONTAL = np.array([0.0, np.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])
V_MAX = {"wam_j2": 1.047, "wam_j4": 2.094}                          # wam7.md 3b, OpenRAVE maxvel
TAU_MAX_J2 = 84.2                                                   # wam7.md 3c, continuous
GRAVITY_J2_HORIZONTAL = -27.96                                      # wam7.md 8.6, q2 = pi/2, N m
GRAVITY_J2_QC = -18.36                                              # wam7.md 8.6, q_c
TOOLPLATE_Z_AT_ZERO = 1.256                                         # wam7.md 8.1: base plate to tool plate, m
DT = 0.002


@pytest.fixture(scope="module")
def wam():
    return load_robot("wam7")


def still(q0=Q_C, n=200):
    """A reference that holds ``q0``: t, q, qd, qdd (copies, to be edited by each test)."""
    t = np.arange(n) * DT
    return t, np.tile(q0, (n, 1)), np.zeros((n, 7)), np.zeros((n, 7))


def refusal(limits, t, q, qd, qdd):
    with pytest.raises(Refused) as info:
        check(t, q, qd, qdd, limits)
    message = str(info.value)
    assert "\n" not in message
    return message


def number_after(text, before):
    """The number printed right after ``before`` in ``text``."""
    match = re.search(re.escape(before) + r"\s*(-?[0-9.]+(?:e[-+]?\d+)?)", text)
    assert match, (before, text)
    return float(match.group(1))


def write_limits(tmp_path, text, name="limits.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------- each check

def test_velocity_of_one_joint_at_one_time(wam):
    limits = Limits.from_robot(wam)
    t, q, qd, qdd = still()
    bound = (1 - limits.margin) * V_MAX["wam_j4"]
    qd[120, 3] = bound * 0.99
    check(t, q, qd, qdd, limits)                                       # just inside: accepted
    qd[120, 3] = bound * 1.01
    message = refusal(limits, t, q, qd, qdd)
    assert message.startswith("velocity of wam_j4 is ")
    assert number_after(message, "velocity of wam_j4 is") == pytest.approx(bound * 1.01, rel=1e-3)
    assert number_after(message, "at t =") == pytest.approx(t[120], abs=1e-3)
    assert number_after(message, "beyond the limit") == pytest.approx(bound, rel=1e-3)


def test_acceleration_per_joint_from_a_joint_limits_file(wam, tmp_path):
    path = write_limits(tmp_path, "joint_limits:\n  wam_j2:\n    has_acceleration_limits: true\n"
                                  "    max_acceleration: 2.0\n")
    limits = Limits.from_robot(wam, joint_limits=path)
    t, q, qd, qdd = still()
    qdd[:, 0] = 5.0 * np.sin(np.pi * t / t[-1]) ** 2                  # wam_j1: under the 10 rad/s^2 default
    qdd[:, 1] = 1.8 * np.sin(np.pi * t / t[-1]) ** 2                  # wam_j2: under its own 2.0 (x 0.95)
    check(t, q, qd, qdd, limits)
    qdd[:, 1] *= 2.0 / 1.8                                             # its peak: 2.0 at the middle sample
    message = refusal(limits, t, q, qd, qdd)
    assert message.startswith("acceleration of wam_j2 is ")
    first = int(np.argmax(qdd[:, 1] > 1.9))                           # the first sample above 0.95 x 2.0
    assert number_after(message, "at t =") == pytest.approx(t[first], abs=1e-3)
    assert number_after(message, "is") == pytest.approx(qdd[first, 1], rel=1e-3)
    assert number_after(message, "beyond the limit") == pytest.approx(1.9, rel=1e-3)
    assert limits.sources["acceleration"][:2] == ["acceleration_limit", "joint_limits"]


def test_deceleration_is_checked_where_the_joint_slows_down(wam, tmp_path):
    path = write_limits(tmp_path, "joint_limits:\n  wam_j1:\n    has_deceleration_limits: true\n"
                                  "    max_deceleration: 1.0\n")
    limits = Limits.from_robot(wam, joint_limits=path)
    t, q, qd, qdd = still()
    qd[:, 0], qdd[:, 0] = -0.3, -1.5                                  # speeding up backwards: acceleration only
    qdd[[0, -1], 0] = 0.0                                              # (no step from or to rest)
    qdd[1, 0] = qdd[-2, 0] = -0.75
    check(t, q, qd, qdd, limits)
    qd[100:, 0] = 0.3                                                  # moving forwards: the same qdd slows it
    message = refusal(limits, t, q, qd, qdd)
    assert message.startswith("deceleration of wam_j1 is -1.5 rad/s^2 at t = 0.200 s")
    assert number_after(message, "beyond the limit") == pytest.approx(-0.95, rel=1e-3)


def test_jerk_between_samples_and_the_steps_from_and_to_rest(wam):
    limits = Limits.from_robot(wam)
    j_bound = (1 - limits.margin) * safety.JERK_LIMIT
    t, q, qd, qdd = still()
    ramp = np.minimum(np.arange(len(t)), len(t) - 1 - np.arange(len(t))) * DT * 0.9 * j_bound
    qdd[:, 2] = np.minimum(ramp, 5.0)                                  # from rest, 0.9 of the bound, back to rest
    check(t, q, qd, qdd, limits)

    step = qdd.copy()
    step[60:, 4] = 3.0                                                 # a step of 3 rad/s^2 in one sample
    message = refusal(limits, t, q, qd, step)
    assert message.startswith("jerk of wam_j5 is ")
    assert number_after(message, "is") == pytest.approx(3.0 / DT, rel=1e-3)
    assert number_after(message, "at t =") == pytest.approx(t[60], abs=1e-3)

    start = qdd.copy()
    start[:, 6] = 2.5                                                  # the reference starts accelerating at once
    message = refusal(limits, t, q, qd, start)
    assert message.startswith("jerk of wam_j7 is ") and number_after(message, "at t =") == 0.0
    assert number_after(message, "is") == pytest.approx(2.5 / DT, rel=1e-3)

    end = qdd.copy()
    end[:, 5] = -2.5 * np.clip((np.arange(len(t)) - 100) / 50, 0.0, 1.0)   # ends accelerating: a step to rest
    message = refusal(limits, t, q, qd, end)
    assert message.startswith("jerk of wam_j6 is ") and "at t = 0.400 s" in message   # one period after 0.398


def test_torque_by_inverse_dynamics_against_the_effort_limits(wam, tmp_path):
    """Holding the arm horizontal takes 27.96 N m at J2 (wam7.md 8.6): refused with an effort limit of 25 N m
    for it, accepted at q_c (18.36 N m); and the URDF's 84.2 N m bounds a fast J2 acceleration."""
    path = write_limits(tmp_path, "joint_limits:\n  wam_j2:\n    has_effort_limits: true\n    max_effort: 25.0\n")
    limits = Limits.from_robot(wam, joint_limits=path)
    check(*still(Q_C), limits)
    message = refusal(limits, *still(Q_HORIZONTAL))
    assert message.startswith("torque of wam_j2 is ") and "at t = 0.000 s" in message
    assert number_after(message, "is") == pytest.approx(GRAVITY_J2_HORIZONTAL, abs=0.01)
    assert number_after(message, "beyond the limit") == pytest.approx(-0.95 * 25.0, rel=1e-3)
    assert abs(GRAVITY_J2_QC) < 0.95 * 25.0

    fast = Limits.from_robot(wam, acceleration_limit=1e4, jerk_limit=1e7)
    t, q, qd, qdd = still(Q_HORIZONTAL)
    qdd[50:150, 1] = -40.0                    # gravity and M22 qdd2 together exceed 0.95 x 84.2 N m
    message = refusal(fast, t, q, qd, qdd)
    assert message.startswith("torque of wam_j2 is ") and number_after(message, "at t =") == pytest.approx(t[50])
    assert number_after(message, "beyond the limit") == pytest.approx(-0.95 * TAU_MAX_J2, rel=1e-3)
    qdd[50:150, 1] = -10.0
    check(t, q, qd, qdd, fast)


def test_workspace_box_of_a_frame(wam):
    t, q, qd, qdd = still(np.zeros(7))
    low = [-1.0, -1.0, 0.0]
    inside = Limits.from_robot(wam, workspace=Workspace.of("toolplate", low, [1.0, 1.0, 1.3]))
    check(t, q, qd, qdd, inside)
    low_roof = Limits.from_robot(wam, workspace=Workspace.of("toolplate", low, [1.0, 1.0, 1.2]))
    message = refusal(low_roof, t, q, qd, qdd)
    assert message.startswith("workspace: toolplate is at (") and "at t = 0.000 s" in message
    assert number_after(message, "its z =") == pytest.approx(TOOLPLATE_Z_AT_ZERO, abs=5e-4)
    assert "above the box's 1.2 m" in message
    # tipped forward from sample 100 on, the tool plate goes below a floor at 0.5 m (0.346 + 0.91 cos 1.5)
    q2 = q.copy()
    q2[100:, 1] = 1.5
    floor = Limits.from_robot(wam, workspace=Workspace.of("toolplate", [-2.0, -2.0, 0.5], [2.0, 2.0, 2.0]))
    check(t, q, qd, qdd, floor)
    message = refusal(floor, t, q2, qd, qdd)
    assert "at t = 0.200 s" in message and "its z =" in message and "below the box's 0.5 m" in message


@pytest.mark.parametrize("box, field", [
    (("toolplate", [0, 0], [1, 1, 1]), "workspace_min"),
    (("toolplate", [0, 0, 0], [1, 1, np.nan]), "workspace_max"),
    (("toolplate", [0, 0, 2], [1, 1, 1]), "below workspace_max"),
    (("", [0, 0, 0], [1, 1, 1]), "workspace_frame"),
])
def test_a_bad_workspace_box_is_one_line(box, field):
    with pytest.raises(ValueError, match=field) as info:
        Workspace.of(*box)
    assert "\n" not in str(info.value)


def test_an_unknown_workspace_frame_lists_the_frames(wam):
    with pytest.raises(ValueError, match="toolplate"):
        Limits.from_robot(wam, workspace=Workspace.of("no_such_frame", [0, 0, 0], [1, 1, 1]))


def test_a_batch_gets_each_references_own_verdict(wam):
    """screen() on K references gives what check() gives on each: a violating one does not touch the others."""
    limits = Limits.from_robot(wam, workspace=Workspace.of("toolplate", [-2, -2, -2], [2, 2, 1.2]))
    t, q, qd, qdd = still()
    Q, QD, QDD = (np.repeat(a[None], 5, axis=0) for a in (q, qd, qdd))
    QD[1, 30, 1] = 2.0                                      # velocity
    QDD[2, :, 3] = 20.0                                     # acceleration
    Q[3] = 0.0                                              # workspace (the tool plate at 1.256 m)
    QD[4, 7, 0] = np.nan
    verdicts = screen(t, Q, QD, QDD, limits)
    assert verdicts[0] is None
    for k, words in ((1, "velocity of wam_j2"), (2, "acceleration of wam_j4"), (3, "workspace: toolplate"),
                     (4, "NaN")):
        assert words in verdicts[k]
        with pytest.raises(Refused) as info:
            check(t, Q[k], QD[k], QDD[k], limits)
        assert str(info.value) == verdicts[k]


# ------------------------------------------------------------------------------- where the limits come from

def wam_urdf_with(tmp_path, old, new):
    text = load_robot("wam7").urdf_text
    assert text.count(old) == 1
    path = tmp_path / "wam_edited.urdf"
    path.write_text(text.replace(old, new))
    return path


J2_LIMIT = '<limit lower="-2.0" upper="2.0" velocity="1.047" effort="84.2"/>'


@pytest.mark.parametrize("urdf_limit, kind", [
    ('<limit lower="-2.0" upper="2.0" velocity="0" effort="84.2"/>', "velocity"),
    ('<limit lower="-2.0" upper="2.0" velocity="1.047" effort="0"/>', "effort"),
])
def test_a_urdf_limit_of_zero_is_refused_unless_one_is_set(tmp_path, urdf_limit, kind):
    robot = load_robot(wam_urdf_with(tmp_path, J2_LIMIT, urdf_limit))
    with pytest.raises(ValueError) as info:
        Limits.from_robot(robot)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"joint wam_j2 has no {kind} limit")
    assert "0 means not set" in message and f"joint_limits.wam_j2.has_{kind}_limits: true" in message
    path = write_limits(tmp_path, f"joint_limits:\n  wam_j2:\n    has_{kind}_limits: true\n    max_{kind}: 0.5\n")
    limits = Limits.from_robot(robot, joint_limits=path)
    assert limits.sources[kind][1] == "joint_limits"
    t, q, qd, qdd = still(Q_HORIZONTAL if kind == "effort" else Q_C)
    if kind == "velocity":
        qd[40, 1] = 0.6
    message = refusal(limits, t, q, qd, qdd)
    assert message.startswith(("velocity" if kind == "velocity" else "torque") + " of wam_j2 is ")
    assert number_after(message, "beyond the limit") == pytest.approx(0.95 * 0.5 * np.sign(
        qd[40, 1] if kind == "velocity" else GRAVITY_J2_HORIZONTAL), rel=1e-3)


@pytest.mark.parametrize("kind", ["acceleration", "jerk"])
def test_no_default_means_every_joint_needs_its_own(wam, tmp_path, kind):
    with pytest.raises(ValueError, match=f"joint wam_j1 has no {kind} limit: URDFs hold none and {kind}_limit is 0"):
        Limits.from_robot(wam, **{f"{kind}_limit": 0.0})
    entries = "".join(f"  {j}:\n    has_{kind}_limits: true\n    max_{kind}: {i + 1}.0\n" for i, j in enumerate(WAM))
    limits = Limits.from_robot(wam, joint_limits=write_limits(tmp_path, "joint_limits:\n" + entries),
                               **{f"{kind}_limit": 0.0})
    np.testing.assert_array_equal(limits.a_max if kind == "acceleration" else limits.j_max, np.arange(1.0, 8.0))


def test_the_tighter_of_the_urdf_and_the_file_is_used(wam, tmp_path):
    path = write_limits(tmp_path, "joint_limits:\n"
                                  "  wam_j2:\n    has_velocity_limits: true\n    max_velocity: 5.0\n"
                                  "  wam_j4:\n    has_velocity_limits: true\n    max_velocity: 1.0\n"
                                  "    has_position_limits: true\n    min_position: -5.0\n    max_position: 2.5\n"
                                  "  gripper_joint:\n    has_velocity_limits: true\n    max_velocity: 0.1\n")
    limits = Limits.from_robot(wam, joint_limits=path)
    assert limits.v_max[1] == V_MAX["wam_j2"] and limits.sources["velocity"][1] == "URDF"      # never loosened
    assert limits.v_max[3] == 1.0 and limits.sources["velocity"][3] == "joint_limits"
    assert (limits.q_lower[3], limits.q_upper[3]) == (-0.9, 2.5)                              # manual Table 6: -0.9
    assert "velocity from URDF (6), joint_limits (1)" in limits.describe()


def test_a_ros_parameters_file_with_joint_limits_is_read(wam, tmp_path):
    path = write_limits(tmp_path, "controller_manager:\n  ros__parameters:\n    update_rate: 100\n"
                                  "arm_limits:\n  ros__parameters:\n    joint_limits:\n      wam_j3:\n"
                                  "        has_jerk_limits: true\n        max_jerk: 50.0\n"
                                  "        angle_wraparound: false\n")
    assert load_joint_limits(path, WAM) == {"wam_j3": {"has_jerk_limits": True, "max_jerk": 50.0,
                                                        "angle_wraparound": False}}
    assert Limits.from_robot(wam, joint_limits=path).j_max[2] == 50.0


@pytest.mark.parametrize("text, words", [
    ("joint_limits:\n  wam_j1:\n    max_velocty: 1.0\n", ["joint_limits.wam_j1.max_velocty is not a joint_limits key"]),
    ("joint_limits:\n  wam_j1:\n    max_velocity: 1.0\n",
     ["wam_j1.max_velocity is given without has_velocity_limits: true", "ignores it"]),
    ("joint_limits:\n  wam_j1:\n    has_jerk_limits: true\n", ["wam_j1.has_jerk_limits is true but max_jerk"]),
    ("joint_limits:\n  wam_j1:\n    has_effort_limits: yes please\n", ["has_effort_limits must be true or false"]),
    ("joint_limits:\n  wam_j1:\n    has_velocity_limits: true\n    max_velocity: -1.0\n", ["max_velocity must be > 0"]),
    ("joint_limits:\n  wam_j1:\n    has_velocity_limits: true\n    max_velocity: fast\n",
     ["max_velocity must be a finite number"]),
    ("joint_limits:\n  wam_j1:\n    has_position_limits: true\n    min_position: 1.0\n    max_position: 0.0\n",
     ["min_position must be below max_position"]),
    ("joint_limits:\n  joint1:\n    has_velocity_limits: true\n    max_velocity: 1.0\n",
     ["names none of the robot's joints", "wam_j1", "joint1"]),
    ("a:\n  ros__parameters:\n    joint_limits: {wam_j1: {}}\nb:\n  ros__parameters:\n    joint_limits: {}\n",
     ["must hold one 'joint_limits:' mapping", "a.ros__parameters.joint_limits, b.ros__parameters.joint_limits"]),
    ("velocity: 1.0\n", ["must hold one 'joint_limits:' mapping", "found none"]),
    ("joint_limits: [1, 2\n", ["is not YAML"]),
])
def test_a_bad_joint_limits_file_is_one_line(tmp_path, text, words):
    path = write_limits(tmp_path, text)
    with pytest.raises(ValueError) as info:
        load_joint_limits(path, WAM)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and all(w in message for w in words), message


def test_a_missing_joint_limits_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="joint_limits file not found: .*nothing.yaml"):
        load_joint_limits(tmp_path / "nothing.yaml")


# ---------------------------------------------------------------------------------------- inverse dynamics

def test_vectorised_inverse_dynamics_is_pinocchios_rnea_sample_by_sample(wam):
    rng = np.random.default_rng(4)
    q, qd, qdd = (rng.uniform(-1.5, 1.5, (3, 40, 7)) for _ in range(3))
    data = wam.model.createData()
    expected = np.array([[pin.rnea(wam.model, data, a, b, c) for a, b, c in zip(*row)] for row in zip(q, qd, qdd)])
    np.testing.assert_allclose(inverse_dynamics(wam, q, qd, qdd), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(inverse_dynamics(wam, q[1], qd[1], qdd[1]), expected[1], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="qd must have shape"):
        inverse_dynamics(wam, q, qd[:, :3], qdd)


# --------------------------------------------------------------------------------- the generator node
