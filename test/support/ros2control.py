"""The real ros2_control stack for tests: ``ros2_control_node`` with mock hardware for the WAM's seven joints,
``joint_state_broadcaster`` and a ``joint_trajectory_controller/JointTrajectoryController`` named
``arm_controller``, as a Jazzy user tests without hardware.

The prebuilt tree (ros2_control 4.25, ros2_controllers 4.20) comes from ../shared/ros2-control, which
``make venv`` installs into ``.venv/opt/ros2_control_jazzy``; its ``env.sh`` gives the library and Python
paths.  Jazzy's controller_manager takes the robot description only from the ``/robot_description`` topic and
there is no robot_state_publisher in the tree, so :class:`MockArm` publishes the URDF itself (depth 1,
transient local, as robot_state_publisher does).  Every process runs in the test's own DDS domain (the
``env`` it is given) and is stopped by process group.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from rosproc import run_command, wait_for

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "ros2-control"
PREFIX = Path(sys.prefix) / "opt" / "ros2_control_jazzy"
ENV_SH = PREFIX / "env.sh"
WHY_NO_CONTROL = (f"ros2_control (controller_manager, joint_trajectory_controller) is not installed: on a clone "
                  f"without {SHARED} these tests cannot run; in CI `make venv` installs it from there "
                  f"({SHARED}/install.sh)")
WAM_JOINTS = [f"wam_j{i}" for i in range(1, 8)]


def installed():
    return ENV_SH.is_file() and (PREFIX / "lib" / "controller_manager" / "ros2_control_node").is_file()


def control_env(env):
    """``env`` with the tree's ``env.sh`` applied (library paths, the full control_msgs and controller_manager_msgs
    on PYTHONPATH, ``ros2 control`` and the spawner)."""
    out = subprocess.run(["sh", "-c", f". '{ENV_SH}' && env -0"], env=env, capture_output=True, check=True,
                         timeout=60).stdout
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


def mock_description(urdf_text, joints, initial):
    """The URDF with a ``<ros2_control>`` system of ``mock_components/GenericSystem``: a position command and
    position + velocity states per joint, starting at ``initial``."""
    lines = ['  <ros2_control name="MockArm" type="system">',
             '    <hardware><plugin>mock_components/GenericSystem</plugin>'
             '<param name="calculate_dynamics">true</param></hardware>']
    for name, q0 in zip(joints, initial):
        lines += [f'    <joint name="{name}">', '      <command_interface name="position"/>',
                  f'      <state_interface name="position"><param name="initial_value">{float(q0)!r}</param>'
                  '</state_interface>', '      <state_interface name="velocity"/>', '    </joint>']
    lines.append("  </ros2_control>")
    return urdf_text.replace("</robot>", "\n".join(lines) + "\n</robot>")


def controllers_yaml(joints, controller="arm_controller", rate=100, extra=None):
    """The controller_manager's parameters: the broadcaster and a JointTrajectoryController on ``joints`` with
    the controller's defaults (``extra``: more of its parameters, as YAML lines)."""
    text = [
        "controller_manager:", "  ros__parameters:", f"    update_rate: {int(rate)}",
        "    joint_state_broadcaster:", "      type: joint_state_broadcaster/JointStateBroadcaster",
        f"    {controller}:", "      type: joint_trajectory_controller/JointTrajectoryController",
        f"{controller}:", "  ros__parameters:", f"    joints: [{', '.join(joints)}]",
        "    command_interfaces: [position]", "    state_interfaces: [position, velocity]",
    ]
    text += [f"    {line}" for line in (extra or [])]
    return "\n".join(text) + "\n"


class ManagerClient:
    """``run()`` a command in the arm's environment; ``switch()`` and ``states()`` through the controller_manager's
    services (cm_client.py, run in the tree's environment, which has controller_manager_msgs)."""

    _client = None
    _cli_used = False

    def run(self, args, timeout=60):
        """A command in the tree's environment, to completion (:func:`rosproc.run_command`)."""
        self._cli_used = self._cli_used or args[0] == "ros2"
        return run_command(args, self.env, self.cwd, timeout)

    def _stop_cli_daemon(self):
        """``ros2 daemon stop`` where a ``ros2`` command ran here: the CLI starts a daemon for the arm's domain,
        which detaches from the command's process group and would outlive the test."""
        if self._cli_used:
            run_command(["ros2", "daemon", "stop"], self.env, self.cwd, 60)
            self._cli_used = False

    def _start_client(self, manager="/controller_manager"):
        self._client = subprocess.Popen([sys.executable, str(Path(__file__).with_name("cm_client.py")), manager],
                                        env=self.env, cwd=self.cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, text=True, start_new_session=True)
        assert self._ask(None)["ok"], "the controller_manager client did not start"

    def _ask(self, request):
        """One request to the controller_manager client (cm_client.py), its JSON answer (None: the first line)."""
        import json
        if request is not None:
            self._client.stdin.write(json.dumps(request) + "\n")
            self._client.stdin.flush()
        line = self._client.stdout.readline()
        assert line, f"the controller_manager client exited ({self._client.poll()})"
        return json.loads(line)

    def switch(self, activate=(), deactivate=()):
        """The controller_manager's switch_controller (strict), as ``ros2 control switch_controllers`` calls it."""
        answer = self._ask({"call": "switch", "activate": list(activate), "deactivate": list(deactivate)})
        assert answer["ok"], f"switch_controller {activate=} {deactivate=} failed:\n{self.log()[-2000:]}"

    def states(self):
        """``{controller: state}`` from the controller_manager's list_controllers."""
        return self._ask({"call": "list"})["states"]

    def _stop_client(self):
        if self._client is not None and self._client.poll() is None:
            self._client.stdin.close()
            try:
                self._client.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self._client.pid, signal.SIGKILL)
                self._client.wait()


class MockArm(ManagerClient):
    """``ros2_control_node`` with the WAM on mock hardware, its description published, the broadcaster and the
    trajectory controller spawned and active.  ``stop()`` ends everything it started."""

    def __init__(self, env, cwd, controller="arm_controller", joints=None, initial=None, rate=100, extra=None):
        from dmp_learning.core.resources import config_file
        from dmp_learning.robot.model import WAM7_Q_WORK

        self.cwd = Path(cwd)
        self.env = control_env(env)
        self.controller = controller
        self.joints = list(joints or WAM_JOINTS)
        self.initial = list(WAM7_Q_WORK if initial is None else initial)
        self.urdf = mock_description(config_file("wam7.urdf").read_text(), self.joints, self.initial)
        params = self.cwd / "controllers.yaml"
        params.write_text(controllers_yaml(self.joints, controller, rate, extra))
        self._log = open(self.cwd / "ros2_control_node.log", "w")
        # its update thread keeps its default priority: SCHED_FIFO 50 where the tests run as root (as on a robot),
        # so the controller keeps its rate on a loaded machine; elsewhere it warns and runs at normal priority
        self.node = subprocess.Popen([str(PREFIX / "lib" / "controller_manager" / "ros2_control_node"), "--ros-args",
                                      "--params-file", str(params)],
                                     env=self.env, cwd=self.cwd, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self._ctx = None
        try:
            self._publish_description()
            self.spawn("joint_state_broadcaster", controller)
            self._start_client()
        except BaseException:
            self.stop()
            raise

    # ------------------------------------------------------------------------------------------------ set-up
    def _publish_description(self):
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import String

        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, domain_id=int(self.env["ROS_DOMAIN_ID"]))
        self._rsp = rclpy.create_node("robot_description_publisher", context=self._ctx)
        pub = self._rsp.create_publisher(String, "/robot_description",
                                         QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub.publish(String(data=self.urdf))

    def spawn(self, *names, inactive=False):
        """Load, configure and (unless ``inactive``) activate controllers with the controller_manager's spawner."""
        proc = self.run([sys.executable, str(PREFIX / "lib" / "controller_manager" / "spawner"), *names,
                         "-c", "/controller_manager", "--controller-manager-timeout", "60",
                         *(["--inactive"] if inactive else [])], timeout=120)
        assert proc.returncode == 0, f"spawner {names} failed:\n{proc.stdout}\n{self.log()}"

    # ------------------------------------------------------------------------------------------------ control
    def log(self):
        if not self._log.closed:
            self._log.flush()
        return (self.cwd / "ros2_control_node.log").read_text()

    def running(self):
        return self.node.poll() is None

    def stop(self):
        """SIGINT to the node's process group (SIGKILL after 15 s); the description publisher is shut down."""
        if self.node.poll() is None:
            try:
                os.killpg(self.node.pid, signal.SIGINT)
                self.node.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(self.node.pid, signal.SIGKILL)
                self.node.wait()
            except ProcessLookupError:
                self.node.wait()
        self._stop_client()
        self._stop_cli_daemon()
        if self._ctx is not None:
            import rclpy
            self._rsp.destroy_node()
            rclpy.try_shutdown(context=self._ctx)
            self._ctx = None
        self._log.close()
        return self.node.returncode


class SimArm(ManagerClient):
    """The package's ``sim`` in realtime mode as the same arm: the controller ``arm_controller``, /joint_states at
    the broadcaster's 100 Hz, the controller_manager's list and switch services (it offers them where
    controller_manager_msgs is installed: the tree's environment)."""

    def __init__(self, env, cwd, controller="arm_controller", *params):
        from rosproc import Proc

        self.cwd = Path(cwd)
        self.env = control_env(env)
        self.controller = controller
        self.joints = list(WAM_JOINTS)
        self.proc = Proc("sim", ["sim", "--ros-args", "-p", "mode:=realtime", "-p", f"controller_name:={controller}",
                                 "-p", "publish_rate:=100.0", *params], self.env, self.cwd)
        try:
            self._start_client()
            assert wait_for(lambda: self.states().get(controller) == "active", 60, step=0.2), self.log()
        except BaseException:
            self.stop()
            raise

    def log(self):
        return self.proc.log()

    def running(self):
        return self.proc.running()

    def stop(self):
        self._stop_client()
        self._stop_cli_daemon()
        return self.proc.stop()

