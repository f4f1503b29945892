"""ROS-free robot models (Pinocchio) and a batch computed-torque simulator.

``model``
    :func:`~dmp_learning.robot.model.load_robot` builds a :class:`~dmp_learning.robot.model.RobotModel`
    (Barrett WAM from ``config/wam7.urdf``, a robot shipped by example-robot-data, or any URDF file, with the
    joints not listed in ``joints`` locked) with a default posture ``q_default`` inside its limits, and
    :func:`~dmp_learning.robot.model.forward_kinematics` evaluates end-effector positions for batches.
    :func:`~dmp_learning.robot.model.load_robot_for_model` builds the robot a DMP model's joints run on.
``teach``
    Built-in demonstrations: the WAM's circle and coaching demonstrations, and a circle of the tool of any
    other arm of at least 6 DoF (:func:`~dmp_learning.robot.teach.circle_demonstration`).
``simulator``
    :class:`~dmp_learning.robot.simulator.ComputedTorqueSim` tracks joint references with a computed-torque
    controller on a plant that may differ from the controller's model (payload, friction, noise).

Nothing here imports rclpy; Pinocchio (PyPI ``pin``) is the only extra dependency.
"""
