# Rollout worker: generator and safety gate (ros2 run dmp_learning generator --ros-args --params-file config/generator.yaml)
# One generator per robot or simulator. "dynamic": can be changed while it runs (ros2 param set); others read-only.
/**:
  ros__parameters:
    model: ""                 # required: DMP model from `dmp-learning fit` (or learned.yaml of a run)
    robot: ""                 # whose limits gate every reference: wam7, a name, a .urdf/.xacro path; "": the URDF
                              # on robot_description (interface batch: <controller>/robot_description, the sim's)
    description_timeout: 30.0 # s to wait for robot_description when robot is ""
    joints: [""]              # joints the robot drives (the others locked); [""]: the model's joints
    margin: 0.05              # dynamic: fraction kept inside every limit of the gate
    acceleration_limit: 10.0  # dynamic: rad/s^2 for joints joint_limits_file gives none (URDFs have none);
                              # 0: every joint needs its own in joint_limits_file
    jerk_limit: 1000.0        # dynamic: rad/s^3 likewise (also the acceleration steps at start and end)
    joint_limits_file: ""     # ros2_control joint_limits YAML (joint_limits: {<joint>: {has_velocity_limits: true,
                              # max_velocity: 1.0, has_acceleration_limits: true, max_acceleration: 2.0, ...}})
    workspace_frame: ""       # frame kept inside the box below ("": no box), e.g. toolplate
    workspace_min: [0.0, 0.0, 0.0]   # lowest x, y, z of the box (m, URDF base frame)
    workspace_max: [0.0, 0.0, 0.0]   # highest x, y, z of the box
    interface: batch          # batch: sim in batch mode; action: FollowJointTrajectory; topic: JointTrajectory
    controller: ""            # batch: the sim's namespace (e.g. /sim1); action/topic: the controller's name
                              # ("": joint_trajectory_controller)
    joint_states: joint_states  # action/topic: the robot's JointState topic (matched by joint name, any QoS)
    approach_time: 2.0        # dynamic; action/topic: s of the minimum-jerk move to each rollout's start
    start_delay: 0.2          # dynamic; action/topic: s between sending a rollout and its stamped start; the
                              # controller's move from its state to the first point in that time is gated
    settle_time: 0.1          # dynamic; topic: s after a trajectory's end before it counts as done
    settle_segment: 0.2       # dynamic; action/topic: s of the segment bringing a rollout that does not end at
                              # rest to rest (the controller rejects a moving last point); executed, not scored
    path_tolerance: 0.0       # dynamic; action: rad off the path that aborts a rollout, set in every goal (0: the controller's own)
    goal_tolerance: 0.05      # dynamic; action/topic: rad from the last point the arm must end within, set in every goal
    goal_time_tolerance: 1.0  # dynamic; action: s after the last point's time to get within goal_tolerance
    state_timeout: 0.1        # dynamic; action/topic: joint states older than this (s) are stale: no goal is sent
    start_tolerance: 0.01     # dynamic; action/topic: rad the arm may be from a rollout's first point when it starts
    rest_velocity: 0.01       # dynamic; action/topic: rad/s every joint must be below before a goal is sent
    controller_manager: controller_manager  # action/topic: its list_controllers says whether the controller is
                              # active (inactive: the worker pauses); "": not checked
    busy_timeout: 10.0        # dynamic; action: s to wait while another client's goal runs before failing the
                              # rollout (that goal is never preempted)
