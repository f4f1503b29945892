"""A model played on the real joint_trajectory_controller (mock hardware, the WAM's joints): the ``player``
node driven with the plain ``ros2`` CLI commands the docs show, and ``dmp-learning play`` without --dry-run.

Where the arm went is read from ``/joint_states`` by the test itself, never from the player's word.
"""
import re
import sys

import numpy as np
import pytest

from rosproc import Proc, client_node, taught_model, wait_for

CONTROLLER = "/arm_controller"


@pytest.fixture(scope="module")
def brief_model(tmp_path_factory):
    """A 1.5 s taught loop of the WAM (starting at its working posture, where the mock arm starts)."""
    return taught_model(tmp_path_factory.mktemp("model") / "brief.yaml", duration=1.5, n_basis=10, seed=4,
                        hold=0.2, ramp=0.5)


def joint_states(env, n=5):
    """The newest positions on /joint_states (by the WAM's joint names), heard by the test."""
    from sensor_msgs.msg import JointState
    got = []
    with client_node(env, "watch") as (node, spin):
        node.create_subscription(JointState, "/joint_states", lambda m: got.append(dict(zip(m.name, m.position))),
                                 10)
        assert wait_for(lambda: len(got) >= n, 30, spin), "no /joint_states"
    return got[-1]


def player(arm, model, cwd, *args):
    return Proc("player", [sys.executable, "-m", "dmp_learning.nodes.player", "--ros-args", "-p", f"model:={model}",
                           "-p", f"controller:={CONTROLLER}", "-p", "approach_time:=1.0", *args], arm.env, cwd)


REQUEST = "{joint_names: [wam_j1, wam_j4], points: [{positions: [%s, %s], time_from_start: {sec: 5}}]}"


def test_the_player_plans_and_executes_with_the_ros2_cli(mock_arm, brief_model, tmp_path):
    goal = {"wam_j1": 0.25, "wam_j4": 1.9}
    proc = player(mock_arm, brief_model, tmp_path)
    try:
        assert wait_for(lambda: "player for" in proc.log(), 60), proc.log()
        # plan only: a topic message in, the gated plan and its status out (transient-local: echo after pub).
        # -w waits for the player's subscription as the publisher sees it; --keep-alive keeps the publisher up
        # until the player has matched it too, so the reliable sample is resent rather than lost at exit.
        pub = mock_arm.run(["ros2", "topic", "pub", "--once", "-w", "1", "--keep-alive", "3", "/player/plan_request",
                            "trajectory_msgs/msg/JointTrajectory", REQUEST % (goal["wam_j1"], goal["wam_j4"])])
        assert pub.returncode == 0, pub.stdout
        status = mock_arm.run(["ros2", "topic", "echo", "--once", "/player/plan_status", "std_msgs/msg/String",
                               "--qos-durability", "transient_local", "--qos-reliability", "reliable"])
        assert "planned: 5.000 s" in status.stdout, status.stdout + proc.log()
        before = joint_states(mock_arm.env)
        # execute: the action's result is the controller's
        run = mock_arm.run(["ros2", "action", "send_goal", "/player/execute",
                            "control_msgs/action/FollowJointTrajectory",
                            "{trajectory: " + REQUEST % (goal["wam_j1"], goal["wam_j4"]) + "}"], timeout=120)
        assert "SUCCEEDED" in run.stdout and "error_code: 0" in run.stdout, run.stdout + proc.log()
        after = joint_states(mock_arm.env)
        for name, value in goal.items():
            assert abs(after[name] - value) <= 0.05, (name, after[name], value)    # the goal tolerance
        assert abs(before["wam_j1"] - goal["wam_j1"]) > 0.05                       # it did move
        assert "Goal reached, success!" in mock_arm.log()
        # a goal outside the limits is refused with the gate's reason and moves nothing
        bad = mock_arm.run(["ros2", "action", "send_goal", "/player/execute",
                            "control_msgs/action/FollowJointTrajectory",
                            "{trajectory: " + REQUEST % (9.0, goal["wam_j4"]) + "}"], timeout=120)
        assert "ABORTED" in bad.stdout and "refused" in bad.stdout, bad.stdout
        still = joint_states(mock_arm.env)
        assert abs(still["wam_j1"] - after["wam_j1"]) < 1e-3
        assert mock_arm.log().count("Received new action goal") == 1
    finally:
        proc.stop()


@pytest.fixture(params=["jtc", "sim"])
def arm(request, ros2_control, env, tmp_path):
    """The real controller on mock hardware, or the package's sim in realtime mode: the same interface."""
    from ros2control import MockArm, SimArm

    arm = (MockArm if request.param == "jtc" else SimArm)(env, tmp_path)
    yield arm
    arm.stop()


def test_dmp_learning_play_executes_and_records(arm, brief_model, tmp_path):
    from dmp_learning.bags.reader import Bag, joint_states as bag_joint_states

    out = tmp_path / "executed"
    run = arm.run([sys.executable, "-m", "dmp_learning.tools.cli", "play", str(brief_model), "--goal",
                        "wam_j2=0.7", "--tau", "5", "--controller", CONTROLLER, "--record", str(out)], timeout=180)
    assert run.returncode == 0 and "SUCCEEDED" in run.stdout, run.stdout
    t, names, q, _, _ = bag_joint_states(Bag(out), "/joint_states", ["wam_j2"])
    assert t.size > 50 and np.all(np.diff(t) > 0)
    assert abs(q[-1, 0] - 0.7) <= 0.05, q[-1]
    # a refused request moves nothing and says why in one line
    before = joint_states(arm.env)
    bad = arm.run([sys.executable, "-m", "dmp_learning.tools.cli", "play", str(brief_model), "--goal",
                   "wam_j9=0.7", "--controller", CONTROLLER], timeout=120)
    assert bad.returncode == 2 and re.search(r"unknown joint 'wam_j9'", bad.stdout), bad.stdout
    after = joint_states(arm.env)
    assert max(abs(after[j] - before[j]) for j in before) < 1e-3
