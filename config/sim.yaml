# Simulated robot (ros2 run dmp_learning sim --ros-args --params-file config/sim.yaml [-r __ns:=/sim1])
# "dynamic": can be changed while it runs (ros2 param set /sim NAME VALUE); the others are read-only.
/**:
  ros__parameters:
    robot: wam7               # wam7 (config/wam7.urdf), an example-robot-data name (panda, ur5, ...), a .urdf/.xacro
                              # path (published on robot_description); "": the URDF on robot_description
    description_timeout: 30.0 # s to wait for robot_description when robot is ""
    joints: [""]              # joints to simulate (the others locked, e.g. a gripper); [""]: all (panda: fingers locked)
    mode: batch               # batch (faster than real time) | realtime (a joint_trajectory_controller) | teach
    rate: 1000.0              # control rate (Hz); semi-implicit Euler plant integration at this rate
    kp: 900.0                 # dynamic; computed-torque error dynamics: wn^2 with wn = 30 rad/s
    kd: 60.0                  # dynamic; 2 zeta wn with zeta = 1
    payload: 0.0              # model mismatch: kg at the end effector, unknown to the controller
    viscous_friction: 0.0     # model mismatch: N m s/rad on every joint, unknown to the controller
    noise_std: 0.0            # measurement noise on q (rad), also on qd (rad/s)
    seed: 0
    publish_rate: 500.0       # joint_states rate in realtime and teach modes (Hz)
    initial_position: [0.0]   # [0.0]: the robot's default (WAM: q_c = 0, 0.6, 0, 1.8, 0, 0, 0; else SRDF posture or mid-range)
    controller_name: joint_trajectory_controller  # realtime: <name>/follow_joint_trajectory, <name>/joint_trajectory
    path_tolerance: 0.0       # dynamic; realtime: rad off the path that aborts a goal (0: not checked)
    goal_tolerance: 0.0       # dynamic; realtime: rad from the last point at the end (0: not checked)
    goal_time: 0.0            # dynamic; realtime: s after the end to reach the goal tolerance
    stopped_velocity_tolerance: 0.01  # dynamic; realtime: rad/s every joint must be below at the goal (0: not checked)
    allow_nonzero_velocity_at_trajectory_end: false  # realtime: accept a last point that moves (the controller's default: no)
    allow_partial_joints_goal: false  # realtime: accept goals for some of the joints (the others hold)
    speed_scaling: 1.0        # dynamic; realtime: trajectories played at this fraction of their times' speed (a speed slider)
    active: true              # dynamic; realtime: whether the controller is active (inactive: goals rejected, arm holds)
    controller_manager: controller_manager  # realtime: its list_controllers/switch_controller (with controller_manager_msgs)
    teach: circle             # teach mode: circle (any arm of >= 6 DoF) | coaching (WAM only: moves J3 too, Sec. III-C)
    teach_duration: 20.0      # s for the taught loop
    teach_tail: 2.0           # s of holding still before the teach sim exits
    teach_seed: 0
