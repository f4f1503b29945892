"""Every topic name and QoS profile the nodes use, in one place, so a publisher and its subscribers cannot drift
apart.

Names are relative (resolved in the node's namespace, remappable with ``-r``) unless they start with ``/``.
Names under a controller or a sim are joined with :func:`under`.

QoS, by what the data is:

* The learner's protocol (:data:`REQUEST_QOS`, :data:`RESULT_QOS`): reliable and volatile (never replayed to a
  restarted node), and keep-all, so a burst of answers (every rollout of an update accepted and refused at once)
  is held until the reader has it, never overwritten.
* The workers' announcements (:data:`ANNOUNCE_QOS`): reliable and transient-local, so a learner started later
  hears the last one at once.
* The sim's batch topics (:data:`SIM_QOS`): reliable, volatile and keep-all (a batch's results arrive together,
  several MB each, and none may be overwritten before its reader has it).
* Joint states (:func:`joint_state_qos`): best-effort, which hears reliable and best-effort publishers alike.
* ``robot_description`` (:func:`description_qos`): reliable and transient-local, as robot_state_publisher
  publishes it.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# ---- the learner and its workers (std_msgs/Float64MultiArray in the layout of dmp_learning.runtime.wire)
ROLLOUT_REQUEST = "rollout/request"      # learner -> worker: DMP weights, or a cancel
ROLLOUT_RESULT = "rollout/result"        # worker -> learner: accepted, then the executed trajectory or why not
ROLLOUT_WORKERS = "rollout/workers"      # worker -> learner: announcements

# ---- a worker and the sim in batch mode (under the sim's namespace)
BATCH_REQUEST = "batch/request"
BATCH_RESULT = "batch/result"

# ---- a robot (a ros2_control joint_trajectory_controller, or the sim in realtime mode)
JOINT_STATES = "joint_states"
FOLLOW_JOINT_TRAJECTORY = "follow_joint_trajectory"      # under the controller's name
JOINT_TRAJECTORY = "joint_trajectory"                    # under the controller's name
CONTROLLER_STATE = "controller_state"                    # under the controller's name
LIST_CONTROLLERS = "list_controllers"                    # under the controller_manager's name
DEFAULT_CONTROLLER = "joint_trajectory_controller"
DEFAULT_CONTROLLER_MANAGER = "controller_manager"

# ---- the robot's description and the recorder's metadata
DESCRIPTION_TOPIC = "robot_description"
INFO_TOPIC = "/recording_info"           # written into the recorder's bag only

# ---- the player's own topics (private names)
PLAN = "~/plan"
PLAN_STATUS = "~/plan_status"
PLAN_REQUEST = "~/plan_request"

REQUEST_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
RESULT_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)
ANNOUNCE_QOS = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SIM_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL)

#: JointTrajectory to a controller, and the controller's controller_state as the sim publishes it (as
#: ros2_control's controllers use them: reliable, keep-last 10)
TRAJECTORY_QOS = QoSProfile(depth=10)
CONTROLLER_STATE_QOS = QoSProfile(depth=10)
#: the generator's subscription to controller_state: deeper, as a rollout is judged from the whole window
CONTROLLER_STATE_READER_QOS = QoSProfile(depth=100)
#: the sim's joint_states publisher (reliable; best-effort subscribers hear it too)
SIM_STATE_QOS = QoSProfile(depth=100)
#: replay's joint-state publisher: reliable and deep, a second of 1 kHz states
REPLAY_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: the player's plan requests
PLAN_REQUEST_DEPTH = 10

#: joint-state subscriptions keep this many messages (10 s at 1 kHz)
JOINT_STATE_DEPTH = 10000


def under(prefix, name):
    """``name`` in the namespace ``prefix`` (``'/w'`` and ``'batch/request'``: ``'/w/batch/request'``); ``name``
    itself when ``prefix`` is empty.  A trailing ``/`` of ``prefix`` is ignored."""
    prefix = prefix.rstrip("/")
    return f"{prefix}/{name}" if prefix else name


def joint_state_qos(depth=JOINT_STATE_DEPTH):
    """QoS that matches every joint-state publisher: best-effort (a reliable publisher serves a best-effort
    subscriber; the reverse is refused by DDS), volatile (which matches volatile and transient-local ones)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def description_qos():
    """robot_state_publisher's QoS for ``robot_description``: reliable and transient-local, depth 1, so a
    node that starts later still gets the description published once."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
