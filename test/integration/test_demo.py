"""``dmp-learning demo``: the whole job (teach, record, fit, learn) as separate processes, here on the panda
with the via-point task and only two updates."""
import subprocess

from rosproc import BIN, pick_domain_id, ros_env


def test_demo_on_another_robot_with_the_viapoint_task(tmp_path):
    env = ros_env(tmp_path, pick_domain_id())
    out = tmp_path / "demo"
    proc = subprocess.run([str(BIN / "dmp-learning"), "demo", "--robot", "panda", "--task", "viapoint",
                           "--updates", "2", "--out", str(out)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("demonstration", "demonstration.yaml", "task.yaml", "rollouts", "learned.yaml", "summary.md",
                 "learning_curve.png"):
        assert (out / name).exists(), name
    import yaml
    task = yaml.safe_load((out / "task.yaml").read_text())
    assert len(task["points"]) == 1 and len(task["times"]) == 1 and len(task["goal"]) == 3
    summary = (out / "summary.md").read_text()
    assert "via 1" in summary and "mm" in summary and "panda" in summary, summary
    assert "- the task as built: viapoint: via 1 (" in summary, summary       # what the task chose is kept
    assert "processes stopped cleanly" in proc.stdout, proc.stdout
    from dmp_learning.bags.reader import Bag
    rolls = [m for *_, m in Bag(out / "rollouts").messages(["/rollouts"])]
    assert len(rolls) == 2 * 11 + 1 and all(r.status == "ok" for r in rolls), [r.detail for r in rolls][:3]
    assert list(rolls[0].error_names) == ["via 1", "goal"]


def test_demo_refuses_a_robot_it_cannot_load_in_one_line(tmp_path):
    proc = subprocess.run([str(BIN / "dmp-learning"), "demo", "--robot", "no_such_robot", "--out",
                           str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no_such_robot" in proc.stderr, proc.stderr


ARM_URDF = """<robot name="arm3">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>
"""


def test_demo_on_an_arm_it_cannot_teach_says_why_at_once(tmp_path):
    """A 3-joint arm: the teaching sim refuses in one line, and the demo stops with that reason (exit 1) instead
    of waiting for the recorder's timeout."""
    urdf = tmp_path / "arm3.urdf"
    urdf.write_text(ARM_URDF)
    env = ros_env(tmp_path, pick_domain_id())
    proc = subprocess.run([str(BIN / "dmp-learning"), "demo", "--robot", str(urdf), "--out", str(tmp_path / "d")],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "demo failed: the teaching sim failed:" in proc.stderr and "at least 6 DoF" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
