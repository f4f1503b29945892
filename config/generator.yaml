# Trajectory generator and safety gate (ros2 run dmp_learning generator --ros-args --params-file config/generator.yaml)
/**:
  ros__parameters:
    model: ""                 # required: DMP model from `dmp-learning fit` (or learned.yaml of a run)
    robot: wam7               # whose URDF limits gate every reference
    margin: 0.05              # fraction kept inside every position, velocity and acceleration limit
    acceleration_limit: 10.0  # rad/s^2 for every joint (URDF has no acceleration limits)
