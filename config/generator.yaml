# Rollout worker: generator and safety gate (ros2 run dmp_learning generator --ros-args --params-file config/generator.yaml)
# One generator per robot or simulator. "dynamic": can be changed while it runs (ros2 param set); others read-only.
/**:
  ros__parameters:
    model: ""                 # required: DMP model from `dmp-learning fit` (or learned.yaml of a run)
    robot: wam7               # whose URDF limits gate every reference
    joints: [""]              # joints the robot drives (the others locked); [""]: the model's joints
    margin: 0.05              # dynamic: fraction kept inside every position, velocity and acceleration limit
    acceleration_limit: 10.0  # dynamic: rad/s^2 for every joint (URDF has no acceleration limits)
    interface: batch          # batch: sim in batch mode; action: FollowJointTrajectory; topic: JointTrajectory
    controller: ""            # batch: the sim's namespace (e.g. /sim1); action/topic: the controller's name
                              # ("": joint_trajectory_controller)
    joint_states: joint_states  # action/topic: the robot's JointState topic (matched by joint name, any QoS)
    approach_time: 2.0        # dynamic; action/topic: s of the minimum-jerk move to each rollout's start
    start_delay: 0.2          # dynamic; action/topic: s between sending a rollout and its stamped start
    settle_time: 0.1          # dynamic; topic: s after a trajectory's end before it counts as done
    path_tolerance: 0.0       # dynamic; action: rad off the path that aborts a rollout (0: the controller's own)
