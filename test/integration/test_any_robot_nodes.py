"""Any robot, through the sim node: the default posture it starts at, a URDF's gripper locked by its joints
parameter, teaching another arm and refusing coaching in one line (the models themselves: unit/test_any_robot.py)."""
import numpy as np
import pytest

from dmp_learning.robot.model import (
    load_robot,
)
from dmp_learning.robot.teach import circle_demonstration
from samples import panda_urdf

PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
#: the SRDF group state "default" of example-robot-data's panda.srdf
PANDA_SRDF_DEFAULT = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
# ------------------------------------------------------------------------------------------- default posture

# ------------------------------------------------------------------------------------------- joints by name

# ------------------------------------------------------------------------------------------- the taught circle

# ------------------------------------------------------------------------------------------- tool_ik

# ------------------------------------------------------------------------------------------- the sim node

def make_sim(tmp_path, *params):
    """The sim node built in-process with these ``-p`` parameters (the test owns rclpy's default context)."""
    import rclpy
    from rosproc import pick_domain_id

    from dmp_learning.nodes.sim import Sim
    args = ["sim", "--ros-args"]
    for p in params:
        args += ["-p", p]
    rclpy.init(args=args, domain_id=pick_domain_id())
    try:
        return Sim()
    except Exception:
        rclpy.try_shutdown()
        raise


def close(node):
    import rclpy
    node.destroy_node()
    rclpy.try_shutdown()


def test_sim_starts_every_robot_at_its_default_posture(tmp_path):
    for robot in ("panda", "ur5"):
        node = make_sim(tmp_path, f"robot:={robot}")
        try:
            np.testing.assert_array_equal(node.q, load_robot(robot).q_default)
        finally:
            close(node)


def test_sim_joints_parameter_locks_a_urdfs_gripper(tmp_path):
    names = ",".join(f'"{j}"' for j in PANDA_ARM[::-1])
    node = make_sim(tmp_path, f"robot:={panda_urdf()}", f"joints:=[{names}]")
    try:
        assert node.joints == PANDA_ARM
        np.testing.assert_array_equal(node.q, PANDA_SRDF_DEFAULT)
    finally:
        close(node)


def test_sim_teaches_the_panda_and_refuses_coaching_in_one_line(tmp_path):
    from dmp_learning.nodes.common import ParameterError
    node = make_sim(tmp_path, "robot:=panda", "mode:=teach", "teach_duration:=4.0", "publish_rate:=100.0")
    try:
        demo = node.teacher.demo
        q, effort = demo.q, demo.effort
        expected = circle_demonstration(load_robot("panda"), duration=4.0, rate=100.0, seed=0)[1]
        assert np.array_equal(q, expected) and effort.shape == q.shape
        assert "radius 0.1 m" in demo.note
    finally:
        close(node)
    with pytest.raises(ParameterError, match="WAM only") as info:
        make_sim(tmp_path, "robot:=panda", "mode:=teach", "teach:=coaching")
    assert "\n" not in str(info.value)
