"""The robot's own description: URDF text (what robot_state_publisher publishes on robot_description), a
.xacro file expanded by xacro, and nodes that, started without robot:=, take the URDF from the
robot_description topic, so an arm whose joints are named differently from example-robot-data's works."""
import dataclasses

import numpy as np
import pytest

from dmp_learning.robot.model import (WAM7_ARMATURE, frame_position, inverse_dynamics, load_robot)
from rosproc import Proc, batch_worker, client_node, pick_domain_id, ros_env, wait_for

RENAMED = [f"arm_j{i}" for i in range(1, 8)]


def renamed_wam_text(prefix="arm_"):
    """The bundled WAM's URDF with its joints named <prefix>j1..j7 and the robot named my_arm."""
    text = load_robot("wam7").urdf_text.replace("wam_j", f"{prefix}j").replace('<robot name="wam7">',
                                                                              '<robot name="my_arm">')
    assert text.count(f'"{prefix}j1"') == 1
    return text


def xacro_of_renamed_wam():
    """The same description as xacro: the prefix an xacro argument, J1's velocity limit a property."""
    pytest.importorskip("xacro", reason="xacro is not installed (make venv installs it: setup.py extra 'robot')")
    text = renamed_wam_text("${prefix}")
    text = text.replace('<robot name="my_arm">',
                        '<robot name="my_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                        '  <xacro:arg name="prefix" default="arm_"/>\n'
                        '  <xacro:property name="prefix" value="$(arg prefix)"/>\n'
                        '  <xacro:property name="j1_speed" value="${3.142 / 2}"/>')
    text = text.replace('velocity="1.571"', 'velocity="${j1_speed}"')
    assert text.count("${j1_speed}") == 1
    return text


def assert_same_model(a, b):
    assert a.joint_names == b.joint_names and a.nq == b.nq
    for field in ("q_lower", "q_upper", "v_max", "tau_max"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-12)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, (20, a.nv)) for _ in range(3))
    for frame in ("wrist_centre", "toolplate"):
        np.testing.assert_allclose(frame_position(a, q, frame), frame_position(b, q, frame), atol=1e-12)
    np.testing.assert_allclose(inverse_dynamics(a, q, qd, qdd), inverse_dynamics(b, q, qd, qdd), atol=1e-9)


# ------------------------------------------------------------------------------------------- ROS-free

def test_urdf_text_builds_the_model_of_its_file(tmp_path):
    path = tmp_path / "my_arm.urdf"
    path.write_text(renamed_wam_text())
    from_text, from_file = load_robot(path.read_text()), load_robot(path)
    assert from_text.joint_names == RENAMED and from_text.name == "my_arm" and from_text.urdf is None
    assert_same_model(from_text, from_file)
    assert from_text.urdf_text == path.read_text()
    with pytest.raises(ValueError) as info:
        load_robot(path.read_text().replace("</robot>", ""))
    assert "could not parse the URDF text" in str(info.value) and "\n" not in str(info.value)


def test_a_bundled_robots_own_text_is_that_robot():
    """The sim publishes the bundled URDF: a node reading it gets the WAM's rotor inertias, the panda's
    locked fingers and end-effector frame, as from the name."""
    wam = load_robot(load_robot("wam7").urdf_text)
    assert wam.name == "wam7" and np.array_equal(wam.model.armature, WAM7_ARMATURE)
    panda = load_robot(load_robot("panda").urdf_text)
    assert panda.name == "panda" and panda.nv == 7 and panda.ee_frame == "panda_hand"
    assert np.array_equal(panda.q_default, load_robot("panda").q_default)


def test_a_xacro_file_expands_to_the_same_model(tmp_path):
    source = tmp_path / "my_arm.urdf.xacro"
    source.write_text(xacro_of_renamed_wam())
    expanded = load_robot(source)
    assert expanded.name == "my_arm" and expanded.urdf == source
    assert_same_model(expanded, load_robot(renamed_wam_text()))
    assert expanded.v_max[0] == pytest.approx(1.571)                  # ${3.142 / 2}
    left = load_robot(f"{source} prefix:=left_")                        # xacro arguments, as on its command line
    assert_same_model(left, load_robot(renamed_wam_text("left_")))


@pytest.mark.parametrize("edit, words", [
    (lambda text: text.replace("${j1_speed}", "${no_such_property}"), ["xacro could not expand", "no_such_property"]),
    (lambda text: text.replace("</robot>", ""), ["xacro could not expand"]),
])
def test_a_xacro_file_xacro_rejects_is_one_line(tmp_path, edit, words):
    source = tmp_path / "bad.urdf.xacro"
    source.write_text(edit(xacro_of_renamed_wam()))
    with pytest.raises(ValueError) as info:
        load_robot(source)
    message = str(info.value)
    assert "\n" not in message and str(source) in message and all(w in message for w in words), message


def test_xacro_arguments_must_be_name_value(tmp_path):
    source = tmp_path / "arm.urdf.xacro"
    source.write_text(xacro_of_renamed_wam())
    with pytest.raises(ValueError, match="xacro arguments after .*arm.urdf.xacro must be name:=value, got 'left_'"):
        load_robot(f"{source} left_")
    with pytest.raises(ValueError, match="xacro file not found"):
        load_robot(str(tmp_path / "none.urdf.xacro"))


# ---------------------------------------------------------------------------------------------- nodes

def publish_description(node, text, durability="transient_local"):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    qos = QoSProfile(depth=1, durability=getattr(DurabilityPolicy, durability.upper()))
    pub = node.create_publisher(String, "/robot_description", qos)
    pub.publish(String(data=text))
    return pub


def test_nodes_without_robot_learn_on_the_arm_of_robot_description(tmp_path, short_model):
    """A test publisher stands for robot_state_publisher with an arm whose joints are arm_j1..arm_j7: the
    learner takes it from /robot_description, the generator from its batch sim's robot_description (the sim
    publishes the URDF file it was given), and one update runs with the arm's own joint names."""
    from dmp_learning.core.dmp import Dmp

    env = ros_env(tmp_path, pick_domain_id())
    urdf = tmp_path / "my_arm.urdf"
    urdf.write_text(renamed_wam_text())
    model = tmp_path / "my_arm_model.yaml"
    dmp = Dmp.load(short_model)
    dataclasses.replace(dmp, joint_names=RENAMED).save(model)
    out = tmp_path / "run"
    with client_node(env, "robot_state_publisher") as (node, spin):
        publish_description(node, urdf.read_text())
        worker = batch_worker(1, model, env, tmp_path, sim_args=["-p", f"robot:={urdf}"])
        learner = Proc("learner", ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={out}",
                                   "-p", "n_updates:=1", "-p", "n_rollouts:=3", "-p", "coordination:=none"],
                       env, tmp_path)
        try:
            assert wait_for(lambda: learner.wait(timeout=0.1) is not None, 150, spin), learner.log()
        finally:
            codes = [learner.stop()] + [p.stop() for p in worker]
    assert codes == [0, 0, 0], learner.log() + worker[1].log()
    assert "robot: my_arm (URDF from /robot_description)" in learner.log()
    assert "for my_arm (URDF from /sim1/robot_description)" in worker[1].log()
    assert (out / "robot_description.urdf").read_text() == urdf.read_text()
    from dmp_learning.bags.reader import Bag
    from dmp_learning.bags.runs import load_run
    config = load_run(out).config
    assert config["robot"] == str(out / "robot_description.urdf") and config["joint_names"] == RENAMED
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 3 + 1 + 1 and all(r.status == "ok" for r in rolls)


def test_a_node_without_robot_or_description_stops_with_the_reason(tmp_path, short_model):
    """No description within description_timeout: exit 2 and one line saying what to start or set; a
    volatile publisher on the topic (robot_state_publisher's is transient-local) is named as unheard."""
    env = ros_env(tmp_path, pick_domain_id())
    with client_node(env, "volatile_publisher") as (node, spin):
        publish_description(node, renamed_wam_text(), durability="volatile")
        gen = Proc("generator", ["generator", "--ros-args", "-p", f"model:={short_model}", "-p", "interface:=topic",
                                 "-p", "description_timeout:=3.0"], env, tmp_path)
        try:
            assert wait_for(lambda: gen.wait(timeout=0.1) is not None, 60, spin), gen.log()
        finally:
            code = gen.stop()
    log = gen.log()
    assert code == 2, log
    line = next(line for line in log.splitlines() if "invalid parameter" in line)
    assert "robot: none given, and no robot description on /robot_description within 3 s" in line
    assert "volatile_publisher" in line and "cannot be heard" in line
    assert "start robot_state_publisher" in line and "give robot:=" in line
