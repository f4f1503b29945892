"""ROS-free robot models (Pinocchio) and a batch computed-torque simulator.

``model``
    :func:`~dmp_learning.robot.model.load_robot` builds a :class:`~dmp_learning.robot.model.RobotModel`
    (Barrett WAM from ``config/wam7.urdf``, a robot shipped by example-robot-data, or any URDF file) and
    :func:`~dmp_learning.robot.model.forward_kinematics` evaluates end-effector positions for batches.
``simulator``
    :class:`~dmp_learning.robot.simulator.ComputedTorqueSim` tracks joint references with a computed-torque
    controller on a plant that may differ from the controller's model (payload, friction, noise).

Nothing here imports rclpy; Pinocchio (PyPI ``pin``) is the only extra dependency.
"""
