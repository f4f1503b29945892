# Demonstration recorder (ros2 run dmp_learning recorder --ros-args --params-file config/recorder.yaml)
# "dynamic": can be changed while recording (ros2 param set /recorder NAME VALUE); the others are read-only
/**:
  ros__parameters:
    topic: joint_states       # any sensor_msgs/JointState topic; joint order and extra joints do not matter
    output: ""                # bag folder to create; "": demo_<date>_<time>. An existing path is refused.
    robot: ""                 # written into the recording's metadata; "": the name in robot_description
    joints: [""]              # joints of interest; [""]: those of the first message
    start_mode: service       # service (~/start, ~/stop) | motion | immediate
    motion_threshold: 0.05    # rad/s that count as motion (use ~0.01 for slow, clean demonstrations); dynamic
    still_time: 1.0           # s of stillness that end a motion-triggered recording; dynamic
    duration: 0.0             # s after the start to stop; 0: no limit; dynamic
    rate: 0.0                 # nominal source rate (metadata only)
    no_data_timeout: 0.0      # s to wait for a first message before giving up; 0: forever; dynamic
    qos_depth: 10000          # samples the subscription buffers while the recorder is busy (10 s at 1 kHz)
