# Trajectory generator and safety gate (ros2 run dmp_learning generator --ros-args --params-file config/generator.yaml)
/**:
  ros__parameters:
    model: ""                 # required: DMP model from `dmp-learning fit` (or learned.yaml of a run)
    robot: wam7               # whose URDF limits gate every reference
    margin: 0.05              # fraction kept inside every position, velocity and acceleration limit
    acceleration_limit: 10.0  # rad/s^2 for every joint (URDF has no acceleration limits)
    mode: batch               # batch: whole trajectories to <worker>/batch/request; realtime: streamed points
    workers: [""]             # realtime mode: robots to stream to, e.g. ["/wam"] (also list them in the learner)
    approach_time: 2.0        # realtime mode: s of the minimum-jerk move to each reference's start
