# Model player (ros2 run dmp_learning player --ros-args --params-file config/player.yaml -p model:=learned.yaml)
# Plans: ros2 topic pub --once /player/plan_request trajectory_msgs/msg/JointTrajectory ...; ros2 topic echo /player/plan
# Executes: ros2 action send_goal /player/execute control_msgs/action/FollowJointTrajectory ...
/**:
  ros__parameters:
    model: ""                   # model file from dmp-learning fit or the learner (required)
    robot: ""                   # wam7, an example-robot-data name, a .urdf/.xacro path; "": robot_description
    description_timeout: 30.0   # s to wait for robot_description when robot is ""
    controller: /arm_controller # the joint_trajectory_controller's namespace
    joint_states: /joint_states # the robot's JointState topic (joints read by name)
    approach_time: 3.0          # s of the minimum-jerk move from the measured state to a plan's start
    settle_segment: 0.2         # s of the segment that brings a plan not ending at rest to rest
    margin: 0.05                # fraction kept inside every limit of the safety gate
    acceleration_limit: 10.0    # rad/s^2 for joints without their own
    jerk_limit: 1000.0          # rad/s^3 for joints without their own
    joint_limits_file: ""       # a ros2_control joint_limits YAML that tightens the URDF's limits
    state_timeout: 0.1          # s: older joint states are stale, no goal is sent
    rest_velocity: 0.01         # rad/s every joint must be below before a goal is sent
    goal_tolerance: 0.05        # rad from the goal the arm must end within (0: the controller's)
    goal_time_tolerance: 1.0    # s after the last point to get within goal_tolerance
