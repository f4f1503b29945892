"""Joint order in the generator and learner nodes: a shuffled model gives the same references, is put in the
robot's order, a URDF's gripper is locked, another robot's model is refused (the models: unit/test_joint_order.py)."""
import numpy as np
import pytest

from dmp_learning.core.dmp import Dmp, minimum_jerk
from dmp_learning.robot.model import EXAMPLE_ROBOT_DATA, _example_robot_data_dir, load_robot
from dmp_learning.runtime import safety
from dmp_learning.runtime.reference import ReferenceGenerator
from samples import wam_model

WAM = [f"wam_j{i}" for i in range(1, 8)]
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
PERM = [3, 0, 6, 2, 5, 1, 4]


# ------------------------------------------------------------------------------------------- nodes, in-process

def make_node(cls, *params):
    import rclpy
    from rosproc import pick_domain_id
    args = [cls.NODE_NAME, "--ros-args"]
    for p in params:
        args += ["-p", p]
    rclpy.init(args=args, domain_id=pick_domain_id())
    try:
        return cls()
    except Exception:
        rclpy.try_shutdown()
        raise


def close(node):
    import rclpy
    if hasattr(node, "close"):
        node.close()
    node.destroy_node()
    rclpy.try_shutdown()


def test_generator_node_gives_the_same_references_for_a_shuffled_model(tmp_path):
    from dmp_learning.nodes.generator import Generator

    original = wam_model()
    gate = ReferenceGenerator(original, safety.Limits.from_robot(load_robot("wam7")))
    rng = np.random.default_rng(2)
    thetas = [original.theta + 0.5 * rng.normal(size=original.theta.shape) for _ in range(3)]
    expected = gate.references(thetas)
    shuffled = original.reordered([WAM[i] for i in PERM])
    path = shuffled.save(tmp_path / "shuffled.yaml")
    assert Dmp.load(path).joint_names != WAM
    node = make_node(Generator, f"model:={path}", "robot:=wam7")
    try:
        assert node.joints == WAM and node.gen.dmp.joint_names == WAM
        got = node.gen.references(thetas)                  # weights in the robot's order, as the learner sends
        for a, b in zip(got, expected):
            assert not isinstance(b, safety.Refused)
            for field in ("t", "q", "qd", "qdd"):
                np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-12)
        # the same references as the shuffled model's own, columns permuted back
        q_shuffled = shuffled.rollout(np.stack([th[PERM] for th in thetas]), from_rest=True)[0]
        np.testing.assert_allclose(np.stack([r.q for r in got]), q_shuffled[:, :, np.argsort(PERM)], atol=1e-12)
    finally:
        close(node)


def test_generator_node_locks_a_urdfs_gripper_to_match_the_model(tmp_path):
    from dmp_learning.nodes.generator import Generator

    panda = load_robot("panda")
    t = np.linspace(0.0, 2.0, 201)
    q, _, _ = minimum_jerk(panda.q_default, panda.q_default + 0.1, t)
    names = PANDA_ARM[::-1]
    path = Dmp.fit(t, q[:, ::-1], n_basis=10, joint_names=names).save(tmp_path / "panda.yaml")
    urdf = _example_robot_data_dir() / EXAMPLE_ROBOT_DATA["panda"][0]          # 9 joints with the fingers
    node = make_node(Generator, f"model:={path}", f"robot:={urdf}")
    try:
        assert node.joints == PANDA_ARM and node.robot.nq == 7 and set(node.robot.locked) == {
            "panda_finger_joint1", "panda_finger_joint2"}
        np.testing.assert_allclose(node.gen.dmp.y0, panda.q_default, atol=1e-9)
    finally:
        close(node)


def test_generator_node_refuses_a_model_of_another_robot_in_one_line(tmp_path):
    from dmp_learning.nodes.common import ParameterError
    from dmp_learning.nodes.generator import Generator

    path = wam_model().save(tmp_path / "wam.yaml")
    with pytest.raises(ParameterError) as info:
        make_node(Generator, f"model:={path}", "robot:=panda")
    message = str(info.value)
    assert "\n" not in message and "wam_j1" in message and "panda_joint1" in message
    assert "are not panda's" in message and "made for another robot" in message


def test_learner_node_puts_a_shuffled_model_in_the_robots_order(tmp_path):
    from dmp_learning.nodes.learner import LearnerNode

    original = wam_model()
    path = original.reordered([WAM[i] for i in PERM]).save(tmp_path / "shuffled.yaml")
    node = make_node(LearnerNode, f"model:={path}", "robot:=wam7", f"output:={tmp_path / 'run'}",
                     "coordination:=model", "task:=viapoint")     # a reach, not a circle
    try:
        assert node.dmp.joint_names == WAM
        np.testing.assert_allclose(node.dmp.theta, original.theta, atol=1e-12)
        np.testing.assert_allclose(node.run.learner.policy.k_co, np.array(original.metadata["k_co"]), atol=1e-12)
        assert node.config["joint_names"] == WAM
    finally:
        close(node)


# ------------------------------------------------------------------------------------------- fit --robot
