"""The generator node builds its safety gate from its parameters, changes it at run time, and refuses to start
with a gate it cannot build (the gate's checks: unit/test_safety_gate.py)."""
import numpy as np
import pytest

from dmp_learning.runtime import safety

WAM = [f"wam_j{i}" for i in range(1, 8)]
Q_C = np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.0, 0.0])                 # wam7.md 5: the working configuration
def write_limits(tmp_path, text, name="limits.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------- each check

# ------------------------------------------------------------------------------- where the limits come from

# ---------------------------------------------------------------------------------------- inverse dynamics

# --------------------------------------------------------------------------------- the generator node

def make_generator(tmp_path, *params):
    import rclpy
    from rosproc import pick_domain_id

    from dmp_learning.core.dmp import Dmp, minimum_jerk
    from dmp_learning.nodes.generator import Generator

    t = np.linspace(0.0, 2.0, 201)
    q, _, _ = minimum_jerk(Q_C, Q_C + 0.1, t)
    model = Dmp.fit(t, q, n_basis=10, joint_names=WAM).save(tmp_path / "wam.yaml")
    args = ["generator", "--ros-args", "-p", f"model:={model}", "-p", "robot:=wam7"]
    for p in params:
        args += ["-p", p]
    rclpy.init(args=args, domain_id=pick_domain_id())
    try:
        return Generator()
    except Exception:
        rclpy.try_shutdown()
        raise


def close(node):
    import rclpy
    node.destroy_node()
    rclpy.try_shutdown()


def test_generator_builds_its_gate_from_its_parameters_and_changes_it_at_run_time(tmp_path):
    from rclpy.parameter import Parameter

    path = write_limits(tmp_path, "joint_limits:\n  wam_j3:\n    has_acceleration_limits: true\n"
                                  "    max_acceleration: 3.0\n")
    node = make_generator(tmp_path, f"joint_limits_file:={path}", "jerk_limit:=400.0", "workspace_frame:=toolplate",
                          "workspace_min:=[-1.5, -1.5, 0.1]", "workspace_max:=[1.5, 1.5, 1.2]")
    try:
        limits = node.gen.limits
        assert limits.a_max[2] == 3.0 and limits.a_max[0] == safety.ACCELERATION_LIMIT
        assert np.all(limits.j_max == 400.0) and limits.workspace.frame == "toolplate"
        np.testing.assert_array_equal(limits.workspace.high, [1.5, 1.5, 1.2])
        assert node.set_parameters([Parameter("jerk_limit", value=300.0)])[0].successful
        assert np.all(node.gen.limits.j_max == 300.0) and node.gen.limits.a_max[2] == 3.0
        assert node.set_parameters([Parameter("margin", value=0.1)])[0].successful
        assert node.gen.limits.margin == 0.1 and node.gen.limits.workspace is not None
    finally:
        close(node)


@pytest.mark.parametrize("params, words", [
    (["acceleration_limit:=0.0"], ["safety gate: joint wam_j1 has no acceleration limit"]),
    (["workspace_frame:=toolplate", "workspace_min:=[0.0, 0.0]"], ["safety gate: workspace_min must be three"]),
    (["workspace_frame:=nowhere", "workspace_max:=[1.0, 1.0, 1.0]"], ["safety gate:", "'nowhere'", "toolplate"]),
    (["joint_limits_file:=/no/such/limits.yaml"], ["safety gate: joint_limits file not found"]),
])
def test_generator_refuses_to_start_with_a_gate_it_cannot_build(tmp_path, params, words):
    from dmp_learning.nodes.common import ParameterError

    with pytest.raises(ParameterError) as info:
        make_generator(tmp_path, *params)
    message = str(info.value)
    assert "\n" not in message and all(w in message for w in words), message
