"""Any robot: default postures, joints locked by name, the taught circle on any arm of
6+ DoF (dmp_learning.robot.model / .teach), and the sim node using them."""
import numpy as np
import pytest

from dmp_learning.core.geometry import fit_circle, tracking_error
from dmp_learning.robot.model import (
    WAM7_Q_WORK,
    available_robots,
    forward_kinematics,
    frame_position,
    load_robot,
)
from dmp_learning.robot.teach import circle_demonstration, circle_reference, coaching_demonstration, tool_ik
from samples import panda_urdf

PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
#: the SRDF group state "default" of example-robot-data's panda.srdf
PANDA_SRDF_DEFAULT = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
SHORT = dict(duration=4.0, rate=50.0, hold=0.5, ramp=1.0)     # a quick demonstration: 301 samples


# ------------------------------------------------------------------------------------------- default posture

def test_default_posture_of_each_robot(panda, ur5):
    assert np.array_equal(load_robot("wam7").q_default, WAM7_Q_WORK)
    np.testing.assert_array_equal(panda.q_default, PANDA_SRDF_DEFAULT)
    assert "SRDF" in panda.q_default_source and "default" in panda.q_default_source
    # ur5.srdf has no group state and its limits are symmetric: the middle of the ranges is 0
    assert np.array_equal(ur5.q_default, np.zeros(6)) and "middle" in ur5.q_default_source


def test_every_default_posture_is_inside_the_limits():
    for name in available_robots():
        robot = load_robot(name)
        assert robot.q_default.shape == (robot.nq,)
        assert np.all(robot.q_default >= robot.q_lower) and np.all(robot.q_default <= robot.q_upper), name
    # all zeros is not a safe default posture: it is outside the panda's joint 4 range
    panda = load_robot("panda")
    assert not panda.q_lower[3] <= 0.0 <= panda.q_upper[3]


ARM_URDF = """<robot name="arm">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="finger"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="3.0" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="0.5" upper="1.5" effort="10" velocity="1"/></joint>
  <joint name="grip" type="prismatic"><parent link="l2"/><child link="finger"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="0.01" upper="0.04" effort="10" velocity="0.1"/></joint>
</robot>
"""


def srdf(values):
    joints = "".join(f'<joint name="{k}" value="{v}"/>' for k, v in values.items())
    return f'<robot name="arm"><group name="all"/><group_state name="home" group="all">{joints}</group_state></robot>'


def test_srdf_next_to_a_urdf_is_used_when_inside_the_limits(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM_URDF)
    robot = load_robot(path)                               # no SRDF: the middle of each range
    np.testing.assert_allclose(robot.q_default, [1.0, 1.0, 0.025])
    (tmp_path / "arm.srdf").write_text(srdf({"j1": 0.2, "j2": 0.7, "grip": 0.02}))
    robot = load_robot(path)
    np.testing.assert_allclose(robot.q_default, [0.2, 0.7, 0.02])
    assert "'home'" in robot.q_default_source
    (tmp_path / "arm.srdf").write_text(srdf({"j1": 0.2, "j2": 0.0, "grip": 0.02}))     # j2 below 0.5
    robot = load_robot(path)
    np.testing.assert_allclose(robot.q_default, [1.0, 1.0, 0.025])
    assert "outside the limits" in robot.q_default_source


# ------------------------------------------------------------------------------------------- joints by name

def test_urdf_with_gripper_becomes_the_arm_with_joints_listed(panda):
    full = load_robot(panda_urdf())
    assert full.nq == 9 and full.joint_names[7:] == ["panda_finger_joint1", "panda_finger_joint2"]
    shuffled = PANDA_ARM[::-1]
    arm = load_robot(panda_urdf(), joints=shuffled)
    assert arm.nq == arm.nv == 7 and arm.joint_names == PANDA_ARM           # the URDF's order, not the list's
    assert arm.locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    assert arm.ee_frame == "panda_hand_tcp"               # the last body on the last kept joint (not a finger)
    np.testing.assert_array_equal(arm.q_default, PANDA_SRDF_DEFAULT)       # panda.srdf found in ../srdf/
    q = np.random.default_rng(0).uniform(arm.q_lower, arm.q_upper, (20, 7))
    np.testing.assert_allclose(frame_position(arm, q, "panda_hand"), forward_kinematics(panda, q), atol=1e-12)
    assert arm.tau_max.shape == arm.v_max.shape == (7,)


def test_locked_joints_are_held_inside_their_limits(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(ARM_URDF)
    robot = load_robot(path, joints=["j2", "j1"])
    assert robot.joint_names == ["j1", "j2"] and robot.locked == {"grip": 0.01}   # neutral 0 clipped to 0.01
    assert robot.ee_frame == "l2"


@pytest.mark.parametrize("joints, words", [
    (["panda_joint1", "gripper"], ["gripper", "are not joints of robot 'panda'", "panda_finger_joint2"]),
    ([], ["at least one joint"]),
    ("panda_joint1", ["list of joint names"]),
    (["panda_joint1", "panda_joint1"], ["panda_joint1 listed twice"]),
])
def test_bad_joints_give_one_line_listing_the_robots_joints(joints, words):
    with pytest.raises(ValueError) as info:
        load_robot("panda", joints=joints)
    message = str(info.value)
    assert "\n" not in message and all(w in message for w in words), message


# ------------------------------------------------------------------------------------------- the taught circle

@pytest.fixture(scope="module")
def panda_demo(panda):
    t, q, circle = circle_demonstration(panda, return_circle=True)
    _, q_clean = circle_demonstration(panda, noise_std=0.0)
    return t, q, q_clean, circle


@pytest.fixture(scope="module")
def ur5_demo(ur5):
    t, q, circle = circle_demonstration(ur5, noise_std=0.0, return_circle=True)
    return t, q, circle


def check_circle_demo(robot, t, q_clean, circle, hold=1.0, rate=500.0):
    assert q_clean.shape == (t.size, robot.nq) and np.all(np.isfinite(q_clean))
    assert np.all(q_clean >= robot.q_lower) and np.all(q_clean <= robot.q_upper)
    # centred at the tool of the default posture, vertical, facing out from the base
    tool = forward_kinematics(robot, robot.q_default)
    np.testing.assert_allclose(circle.centre, tool)
    out = np.array([tool[0], tool[1], 0.0]) / np.hypot(tool[0], tool[1])
    np.testing.assert_allclose(circle.normal, out, atol=1e-12)
    np.testing.assert_allclose(circle.v, [0, 0, 1])
    # the tool draws a rough circle of about that radius, one loop
    x = forward_kinematics(robot, q_clean)
    fitted = fit_circle(x)
    assert abs(fitted.radius - circle.radius) < 0.015 * circle.radius / 0.1
    assert np.linalg.norm(fitted.centre - circle.centre) < 0.015 and abs(fitted.normal @ circle.normal) > 0.99
    err = tracking_error(fitted, x)
    assert 0.001 * circle.radius / 0.1 < err.rms < 0.008 * circle.radius / 0.1
    angles = np.unwrap(fitted.angle_of(x))
    assert abs(abs(angles[-1] - angles[0]) - 2 * np.pi) < 0.2
    # still during the holds, smooth in between (no IK jumps: a joint moves less than 5 mrad per sample)
    k = int(hold * rate)
    step = np.abs(np.diff(q_clean, axis=0)).max(axis=1)
    assert step[:k].max() < 1e-8 and step[-k:].max() < 1e-8 and step[k:k + 5].max() < 1e-7
    assert 1e-5 < step[k:-k].max() < 5e-3
    accel = np.diff(q_clean, 2, axis=0) * rate**2
    assert np.abs(accel).max() < 5.0                       # rad/s^2: a smooth hand, not a solver's chatter


def test_panda_is_taught_a_circle_of_its_tool(panda, panda_demo):
    t, q, q_clean, circle = panda_demo
    assert circle.radius == 0.10
    check_circle_demo(panda, t, q_clean, circle)
    noise = q - q_clean
    assert 1.5e-4 < noise.std() < 2.5e-4
    # the teacher starts from around the default posture and the wrist drifts (the null-space posture's grip)
    assert np.abs(q_clean[0] - panda.q_default).max() < 0.5
    assert np.all(np.ptp(q_clean[:, 4:], axis=0) > 0.02)


def test_ur5_is_taught_a_circle_of_its_tool(ur5, ur5_demo):
    t, q, circle = ur5_demo
    assert circle.radius == 0.10
    check_circle_demo(ur5, t, q, circle)


def test_same_seed_same_demonstration_other_seed_another(panda, panda_demo):
    _, q, _, _ = panda_demo
    assert np.array_equal(circle_demonstration(panda)[1], q)
    assert np.abs(circle_demonstration(panda, seed=4)[1] - q).max() > 1e-2


def test_nine_joint_urdf_taught_with_its_arm_joints_or_all_of_them():
    arm = load_robot(panda_urdf(), joints=PANDA_ARM)
    t, q, circle = circle_demonstration(arm, noise_std=0.0, return_circle=True)
    check_circle_demo(arm, t, q, circle)
    full = load_robot(panda_urdf())                           # the fingers are DoFs too; one rests at a limit
    t, q, circle = circle_demonstration(full, noise_std=0.0, return_circle=True, **SHORT)
    assert q.shape == (t.size, 9) and np.all(q >= full.q_lower) and np.all(q <= full.q_upper)
    assert np.abs(forward_kinematics(full, q[[0, -1]]) - circle.point(0.0)).max() < 0.02


def test_radius_shrinks_until_the_circle_fits(ur5):
    # the UR5's default posture stretches it out horizontally: 0.4 and 0.3 m circles about its tool go out of
    # reach below it, 0.2 m (half the request) does not
    t, q, circle = circle_demonstration(ur5, radius=0.4, noise_std=0.0, return_circle=True, **SHORT)
    assert circle.radius == pytest.approx(0.2)
    assert np.all(q >= ur5.q_lower) and np.all(q <= ur5.q_upper)
    fitted = fit_circle(forward_kinematics(ur5, q))
    assert abs(fitted.radius - circle.radius) < 0.15 * circle.radius


def test_a_circle_out_of_reach_is_one_line():
    with pytest.raises(ValueError) as info:
        circle_demonstration(load_robot("ur5"), radius=8.0, **SHORT)
    message = str(info.value)
    assert "\n" not in message and "no circle of radius 8 m down to 2 m fits robot 'ur5'" in message
    assert "did not converge" in message


def test_too_few_joints_and_coaching_are_one_line(panda):
    five = load_robot("ur5", joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                                     "wrist_2_joint"])
    with pytest.raises(ValueError, match=r"at least 6 DoF; robot 'ur5' has 5") as info:
        circle_demonstration(five, **SHORT)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="WAM only") as info:
        coaching_demonstration(panda, **SHORT)
    assert "\n" not in str(info.value)


def test_wam_keeps_its_own_circle():
    wam = load_robot("wam7")
    ref = circle_reference(wam)
    np.testing.assert_allclose(ref.centre, forward_kinematics(wam, WAM7_Q_WORK))
    t, q, circle = circle_demonstration(wam, return_circle=True, **SHORT)
    assert np.array_equal(q, circle_demonstration(wam, **SHORT)[1]) and circle.radius == 0.10
    # the WAM's construction prescribes J3 (zero) and solves q1, q2, q4 only: the generic IK would move J3
    _, q_clean = circle_demonstration(wam, noise_std=0.0, **SHORT)
    assert np.all(q_clean[:, 2] == 0.0)


# ------------------------------------------------------------------------------------------- tool_ik

def test_tool_ik_returns_the_rest_posture_when_it_reaches_the_target(panda):
    """With q_rest on the solution manifold the null-space pull makes q_rest itself the answer (a plain
    minimum-norm step from q_default would end elsewhere on the 4-dimensional self-motion manifold)."""
    s = np.linspace(0.0, 1.0, 400)[:, None]
    q_path = panda.q_default + 0.3 * np.sin(2 * np.pi * s) * np.array([1, -1, 1, 0.5, 1, -0.5, 1])
    targets = forward_kinematics(panda, q_path)
    q = tool_ik(panda, targets, q_path, q_start=panda.q_default)
    np.testing.assert_allclose(q, q_path, atol=1e-6)
    np.testing.assert_allclose(forward_kinematics(panda, q), targets, atol=1e-9)


def test_tool_ik_reports_unreachable_targets_in_one_line(panda):
    targets = np.array([[0.3, 0.0, 0.5], [3.0, 0.0, 0.5]])
    with pytest.raises(ValueError) as info:
        tool_ik(panda, targets, panda.q_default, max_iter=20)
    message = str(info.value)
    assert "\n" not in message and "1 of 2 samples" in message and "sample 1 of 2" in message


# ------------------------------------------------------------------------------------------- the sim node

def test_a_wam_with_locked_joints_keeps_each_joints_own_rotor_inertia():
    """The published reflected inertias go to the joints by name: with J3, J5 and J7 locked, J4 keeps J4's
    value (not J3's, which it would get by position)."""
    from dmp_learning.robot.model import WAM7_ARMATURE

    full = load_robot("wam7")
    assert np.array_equal(full.model.armature, WAM7_ARMATURE)
    part = load_robot("wam7", joints=["wam_j1", "wam_j2", "wam_j4", "wam_j6"])
    assert part.joint_names == ["wam_j1", "wam_j2", "wam_j4", "wam_j6"]
    assert np.array_equal(part.model.armature, WAM7_ARMATURE[[0, 1, 3, 5]])
