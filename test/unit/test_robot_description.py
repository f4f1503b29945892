"""The robot's own description: URDF text (what robot_state_publisher publishes on robot_description), a
.xacro file expanded by xacro, and nodes that, started without robot:=, take the URDF from the
robot_description topic, so an arm whose joints are named differently from example-robot-data's works."""

import numpy as np
import pytest

from dmp_learning.robot.model import (WAM7_ARMATURE, frame_position, inverse_dynamics, load_robot)
from samples import renamed_wam_text

RENAMED = [f"arm_j{i}" for i in range(1, 8)]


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
