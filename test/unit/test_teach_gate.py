"""The taught loop of every arm lies inside the safety gate, so the model fitted to it is not refused.

For each arm of example-robot-data with at least 6 DoF (every URDF in the wheel whose movable joints form one
chain, the names ``load_robot`` knows, and the panda URDF with its fingers as DoFs) and the WAM: the teach step
(:func:`~dmp_learning.robot.teach.circle_demonstration`: the via-point demo's loop, the shorter of the demo's two,
at a low rate and with short holds), the fit the demo makes (:func:`~dmp_learning.core.demonstration.fit_recording`,
30 kernels) and the gate through the generator's own path (:class:`~dmp_learning.runtime.reference.ReferenceGenerator`
with the default :class:`~dmp_learning.runtime.safety.Limits`).  The rate changes neither the path nor its speed.
"""
import warnings

import numpy as np
import pinocchio as pin
import pytest

from dmp_learning.core.demonstration import fit_recording
from dmp_learning.robot.model import EXAMPLE_ROBOT_DATA, _example_robot_data_dir, forward_kinematics, load_robot
from dmp_learning.robot.teach import circle_demonstration, teach_postures
from dmp_learning.runtime.reference import ReferenceGenerator
from dmp_learning.runtime.safety import Limits, Refused
from dmp_learning.tools.demo import TEACH_DURATION

SHORT = dict(duration=TEACH_DURATION["viapoint"], rate=50.0, hold=0.5)    # 10 s: 551 samples

#: URDFs of example-robot-data whose movable joints form one chain of at least 6 DoF (kept in step with the
#: wheel by ``test_the_list_of_arms_is_the_wheels``).
CHAIN_ARMS = (
    "so_arm_description/urdf/so100.urdf",
    "so_arm_description/urdf/so101.urdf",
    "talos_data/robots/talos_left_arm.urdf",
    "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "ur_description/urdf/ur10_robot.urdf",
    "ur_description/urdf/ur3_gripper.urdf",
    "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur_description/urdf/ur3_robot.urdf",
    "ur_description/urdf/ur5_gripper.urdf",
    "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur_description/urdf/ur5_robot.urdf",
    "xarm_description/urdf/xarm7.urdf",
    "z1_description/urdf/z1.urdf",
    "kinova_description/robots/kinova.urdf",
)
#: Arms the circle cannot be taught on, and the words of their one-line error.  The kinova's continuous joints
#: hold (cos, sin) pairs, which neither the IK nor the simulator handles; the TALOS left arm (no SRDF) has its tool,
#: at the middle of its joint ranges, at the edge of its workspace: no point beside it on one side is reachable.
UNTAUGHT = {
    "kinova_description/robots/kinova.urdf": "nq = 9, nv = 6 (continuous joints)",
    "talos_data/robots/talos_left_arm.urdf": "no circle of radius 0.1 m down to 0.025 m fits robot 'talos_left_arm'",
}
ARMS = ["wam7", *EXAMPLE_ROBOT_DATA, "panda_description/urdf/panda.urdf",
        *(a for a in CHAIN_ARMS if a not in UNTAUGHT)]


def robot_of(arm):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")            # some URDFs of the wheel make pinocchio warn about inertias
        return load_robot(_example_robot_data_dir() / arm if arm.endswith(".urdf") else arm)


def test_the_list_of_arms_is_the_wheels():
    root = _example_robot_data_dir()
    chains = []
    for path in sorted(root.glob("*/*/*.urdf")):
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError):         # a few files of the wheel are xacro templates
            continue
        if model.nv >= 6 and all(model.parents[j] == j - 1 for j in range(1, model.njoints)):
            chains.append(str(path.relative_to(root)))
    assert sorted(chains) == sorted(CHAIN_ARMS)


@pytest.mark.parametrize("arm", ARMS)
def test_the_taught_loop_and_its_model_pass_the_gate(arm):
    robot = robot_of(arm)
    limits = Limits.from_robot(robot)
    low, high = limits.position_bounds
    t, q, circle = circle_demonstration(robot, return_circle=True, **SHORT)
    assert circle.radius >= 0.025
    # the start and every sample of the loop inside the gate's position bounds, margin included
    assert np.all(q[0] > low) and np.all(q[0] < high), (q[0] - low, high - q[0])
    assert np.all(q > low) and np.all(q < high)
    # the tool still draws the loop: it starts on the circle and goes once around it
    assert np.linalg.norm(forward_kinematics(robot, q[0]) - circle.point(0.0)) < 0.3 * circle.radius
    assert np.ptp(forward_kinematics(robot, q), axis=0).max() > circle.radius
    # the fitted model, unexplored (the noise-free rollout), passes the gate: no refusal, not at t = 0 nor later
    dmp = fit_recording(t, q, n_basis=30, joint_names=robot.joint_names).dmp
    gen = ReferenceGenerator(dmp, limits)
    ref = gen.references([dmp.theta])[0]
    assert not isinstance(ref, Refused), str(ref)
    assert gen.refused == 0
    np.testing.assert_allclose(ref.q[0], dmp.y0)


@pytest.mark.parametrize("arm", sorted(UNTAUGHT))
def test_an_arm_the_circle_cannot_be_taught_on_is_one_line(arm):
    with pytest.raises(ValueError) as info:
        circle_demonstration(robot_of(arm), **SHORT)
    assert "\n" not in str(info.value) and UNTAUGHT[arm] in str(info.value)


def test_a_home_posture_on_a_joint_limit_is_moved_inside_the_gate():
    """The z1's SRDF "home" has joint2 at its lower limit 0 and joint3 and the gripper at their upper limit 0: the
    gate, with its margin of 5 % of each range, refuses every reference that starts there."""
    z1 = robot_of("z1_description/urdf/z1.urdf")
    assert "'home'" in z1.q_default_source and list(z1.postures) == ["home", "arm_up"]
    np.testing.assert_array_equal(z1.q_default, np.zeros(7))
    assert z1.q_lower[1] == 0.0 and z1.q_upper[2] == 0.0 and z1.q_upper[6] == 0.0
    low, high = Limits.from_robot(z1).position_bounds
    postures = teach_postures(z1)
    assert [source.split(" (")[0].split(",")[0] for _, source in postures] == [
        "SRDF group state 'home'", "SRDF group state 'arm_up'", "middle of the joint ranges"]
    for q, source in postures:
        assert np.all(q > low) and np.all(q < high), source
    home = postures[0][0]
    moved = np.flatnonzero(home != z1.q_default)
    assert moved.tolist() == [1, 2, 6] and "moved inside the safety gate" in postures[0][1]
    assert np.all(np.abs(home - z1.q_default) < 0.1 * (z1.q_upper - z1.q_lower))    # just inside, not elsewhere
