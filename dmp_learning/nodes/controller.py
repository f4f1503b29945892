"""What a node needs to drive a ros2_control joint_trajectory_controller: the messages it sends, built from a
trajectory, and the controller_manager's ``list_controllers`` client (used by the generator's robot backends,
:mod:`dmp_learning.runtime.backends.robot`)."""
from __future__ import annotations

from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .common import ParameterError, duration_msg, set_tolerances, stamp_msg
from .topics import LIST_CONTROLLERS


class TrajectoryMessages:
    """The messages of ``node`` for the joints ``joints``; ``goal_type`` is FollowJointTrajectory's ``Goal`` (action
    only), ``tolerances()`` the goal's ``(path, goal, goal_time)`` tolerances as they are now (0: the controller's
    own)."""

    def __init__(self, node, joints, goal_type=None, tolerances=None):
        self.node, self.joints, self.goal_type, self.tolerances = node, list(joints), goal_type, tolerances

    def trajectory(self, traj, start):
        """``traj`` (``t, q, qd, qdd``) as a JointTrajectory stamped ``start`` on the node's clock (0: unstamped,
        the controller plays it at once)."""
        msg = JointTrajectory()
        msg.header.stamp = stamp_msg(self.node, start) if start > 0 else msg.header.stamp
        msg.joint_names = self.joints
        msg.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=qd.tolist(), accelerations=qdd.tolist(),
                                           time_from_start=duration_msg(t - traj.t[0]))
                      for t, q, qd, qdd in zip(traj.t, traj.q, traj.qd, traj.qdd)]
        return msg

    def hold(self, q):
        """One point at ``q``, now: the controller holds the arm there."""
        return JointTrajectory(joint_names=self.joints, points=[JointTrajectoryPoint(
            positions=q.tolist(), time_from_start=duration_msg(0.0))])

    def goal(self, trajectory):
        """A FollowJointTrajectory goal of the JointTrajectory ``trajectory`` with the tolerances set."""
        return set_tolerances(self.goal_type(trajectory=trajectory), self.joints, *self.tolerances())

    @staticmethod
    def goal_uuid(goal_id):
        from unique_identifier_msgs.msg import UUID
        return UUID(uuid=list(goal_id))


def list_controllers(node, manager, controller):
    """The robot backend's arguments for the controller_manager ``manager``: its ``list_controllers`` client, or
    why whether ``controller`` is active is not checked (``manager`` '' or controller_manager_msgs missing)."""
    manager = manager.rstrip("/")
    if not manager:
        return {"cm_note": "controller_manager '': the controller's state is not checked"}
    try:
        from controller_manager_msgs.srv import ListControllers
    except ImportError:
        return {"manager": manager, "cm_note": f"controller_manager_msgs is not installed: whether {controller} is "
                                               f"active is not checked (goals it rejects fail their rollouts)"}
    return {"manager": manager, "cm_client": node.create_client(ListControllers, f"{manager}/{LIST_CONTROLLERS}"),
            "cm_request": ListControllers.Request}


def action_type():
    """control_msgs' FollowJointTrajectory; ParameterError saying what to install where it is missing."""
    try:
        from control_msgs.action import FollowJointTrajectory
    except ImportError as exc:
        raise ParameterError("interface: action needs control_msgs (apt: ros-jazzy-control-msgs); "
                             "use interface:=topic without it") from exc
    return FollowJointTrajectory


def controller_state_type():
    """control_msgs' JointTrajectoryControllerState; ParameterError where this machine's control_msgs lacks it."""
    try:
        from control_msgs.msg import JointTrajectoryControllerState
    except ImportError as exc:
        raise ParameterError("interface: topic confirms execution from the controller's controller_state "
                             "(control_msgs/msg/JointTrajectoryControllerState), which this machine's "
                             "control_msgs lacks: install the full control_msgs, or use interface:=action") from exc
    return JointTrajectoryControllerState
