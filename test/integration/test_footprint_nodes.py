"""The learner node checks ``rollout_record`` at start and when set at run time; a bad value stops its process
with one line (what each choice records and reads back: unit/test_footprint.py)."""
import pytest

from rosproc import Proc, pick_domain_id, ros_env, taught_model

def test_learner_checks_rollout_record_at_start_and_at_run_time(tmp_path):
    import rclpy
    from rclpy.parameter import Parameter

    from dmp_learning.nodes.common import ParameterError
    from dmp_learning.nodes.learner import LearnerNode

    model = taught_model(tmp_path / "m.yaml")
    common = ["-p", f"model:={model}", "-p", "no_worker_timeout:=1.0", "-p", "robot:=wam7"]
    rclpy.init(args=["learner", "--ros-args", *common, "-p", f"output:={tmp_path / 'bad'}",
                     "-p", "rollout_record:=everything"], domain_id=pick_domain_id())
    try:
        with pytest.raises(ParameterError) as err:
            LearnerNode()
        assert str(err.value) == "rollout_record must be one of 'full', 'positions', 'noise_free'; got 'everything'"
    finally:
        rclpy.try_shutdown()
    rclpy.init(args=["learner", "--ros-args", *common, "-p", f"output:={tmp_path / 'out'}"],
               domain_id=pick_domain_id())
    try:
        node = LearnerNode()
        try:
            assert node.rollout_record == "full" and node.config["rollout_record"] == "full"
            bad, = node.set_parameters([Parameter("rollout_record", value="velocities")])
            assert not bad.successful
            assert bad.reason == "rollout_record must be one of 'full', 'positions', 'noise_free'; got 'velocities'"
            assert node.rollout_record == "full" and node.get_parameter("rollout_record").value == "full"
            ok, = node.set_parameters([Parameter("rollout_record", value="noise_free")])
            assert ok.successful and node.rollout_record == "noise_free"
        finally:
            node.close()
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_learner_process_with_a_bad_rollout_record_exits_2_in_one_line(tmp_path):
    env = ros_env(tmp_path, pick_domain_id())
    model = taught_model(tmp_path / "m.yaml")
    proc = Proc("learner", ["learner", "--ros-args", "-p", f"model:={model}", "-p", f"output:={tmp_path / 'out'}",
                            "-p", "rollout_record:=all"], env, tmp_path)
    code = proc.wait(timeout=60)
    proc.stop()
    lines = [line for line in proc.log().splitlines() if "invalid parameter" in line]
    assert code == 2 and lines == ["[LearnerNode] invalid parameter: rollout_record must be one of 'full', "
                                   "'positions', 'noise_free'; got 'all'"], proc.log()
