"""Nodes started without robot:= take the URDF from the robot_description topic, or stop with the reason
(the URDF and xacro handling itself: unit/test_robot_description.py)."""
import dataclasses


from rosproc import Proc, batch_worker, client_node, pick_domain_id, ros_env, wait_for
from samples import renamed_wam_text

RENAMED = [f"arm_j{i}" for i in range(1, 8)]


# ------------------------------------------------------------------------------------------- ROS-free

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
