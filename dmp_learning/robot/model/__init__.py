"""Robot models for the simulator: Pinocchio models built from URDF files, with limits and a wrist frame.

Robots
    ``"wam7"``
        The 7-DOF Barrett WAM of ``config/wam7.urdf`` (written from the published figures: DH chain, manual
        position limits, OpenRAVE velocity limits, continuous effort limits, libbarrett 2008 inertials).  The
        end-effector frame is ``wrist_centre``; the tool plate is the frame ``toolplate`` (d7 = 0.06 m).  With
        ``armature=True`` the reflected rotor inertias (rotor inertia x ratio^2, Barrett motor table) are set as
        ``model.armature``; Pinocchio's ``rnea``, ``crba`` and ``aba`` then all include them.
    example-robot-data names (see :data:`EXAMPLE_ROBOT_DATA`)
        ``"panda"`` (fingers locked at 0 with ``pinocchio.buildReducedModel``, so ``nv = 7``; end-effector
        ``panda_hand``), ``"ur3"``, ``"ur5"``, ``"ur10"`` (``tool0``) and ``"xarm7"`` (``link_eef``).  The URDFs
        come from the ``example-robot-data`` wheel, found under ``<site-packages>/cmeel.prefix/share``.
    a path to a ``.urdf`` file
        Any fixed-base URDF; the end-effector frame defaults to the last body frame on the last (kept) joint.
    a path to a ``.xacro`` file, optionally followed by xacro arguments (``"arm.urdf.xacro prefix:=left_"``)
        Expanded with the ``xacro`` package (PyPI, or ROS's ``ros-jazzy-xacro``), then as a URDF file.
    URDF text (a string starting with ``<``), e.g. what robot_state_publisher publishes on ``robot_description``
        The model is named after its ``<robot name=...>``.  The exact text of a robot above (as the sim
        publishes it) is that robot: the WAM with its rotor inertias, a panda with its fingers locked.

Joints (``load_robot(..., joints=[...])``)
    The joints named in ``joints`` are the model's degrees of freedom, in the URDF's order (whatever the order
    of the list); every other joint is locked with ``pinocchio.buildReducedModel`` at its neutral value
    (``pinocchio.neutral``, 0 for revolute and prismatic joints) clipped into its position limits, so a URDF
    with gripper fingers gives a 7-DoF arm.  ``joints=None``: all joints of the URDF (the panda's fingers
    locked, as listed in :data:`EXAMPLE_ROBOT_DATA`).

Default posture (:attr:`RobotModel.q_default`, where a simulator starts and a taught circle is centred)
    The WAM: :data:`WAM7_Q_WORK`.  Otherwise the reference posture of the robot's SRDF file when there is
    one (example-robot-data: :data:`EXAMPLE_ROBOT_DATA_SRDF`; a URDF path: ``<stem>.srdf`` next to it or in
    ``../srdf/``), read with ``pinocchio.loadReferenceConfigurations`` (the group state called ``default``,
    ``home``, ``ready`` or ``neutral``, else the first by name), if it lies inside the position limits; else
    the middle of each joint's range (0 for a joint without limits).  :attr:`RobotModel.q_default_source`
    says which.  Every group state of the SRDF that lies inside the limits is kept in
    :attr:`RobotModel.postures` (the taught circle tries them in turn).

Limits are taken from the URDF as Pinocchio parses it (``lowerPositionLimit``, ``upperPositionLimit``,
``velocityLimit``, ``effortLimit``); a velocity or effort limit of 0 (unset in the URDF) is reported as ``inf``.
No meshes are loaded (only the kinematic/dynamic model is built).

The code lives in small private modules:

``_catalogue``   the robots known by name (:data:`WAM7_ARMATURE`, :data:`EXAMPLE_ROBOT_DATA`, ...) and their files
``_urdf``        parsing URDF files and text, expanding xacro
``_joints``      the joints kept and locked, rotor inertias and limits
``_posture``     the default posture and the SRDF's group states
``_robot``       :class:`RobotModel`
``_load``        :func:`load_robot` and :func:`load_robot_for_model`, which tie them together
``_kinematics``  :func:`frame_position` and :func:`forward_kinematics`, vectorised over configurations
``_dynamics``    :func:`inverse_dynamics`, vectorised over samples
"""
from ._catalogue import EXAMPLE_ROBOT_DATA, EXAMPLE_ROBOT_DATA_SRDF, POSTURE_NAMES, WAM7_ARMATURE, WAM7_Q_WORK
from ._catalogue import _example_robot_data_dir as _example_robot_data_dir      # tests find URDF files with it
from ._catalogue import available_robots
from ._dynamics import inverse_dynamics
from ._kinematics import _VECTORISED_FROM as _VECTORISED_FROM                # tests size batches by it
from ._kinematics import forward_kinematics, frame_position
from ._load import load_robot, load_robot_for_model
from ._posture import _mid_range as _mid_range                                  # for robot.teach
from ._robot import RobotModel
from ._urdf import expand_xacro, urdf_robot_name

__all__ = ["EXAMPLE_ROBOT_DATA", "EXAMPLE_ROBOT_DATA_SRDF", "POSTURE_NAMES", "WAM7_ARMATURE", "WAM7_Q_WORK",
           "RobotModel", "available_robots", "expand_xacro", "forward_kinematics", "frame_position",
           "inverse_dynamics", "load_robot", "load_robot_for_model", "urdf_robot_name"]
