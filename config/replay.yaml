# Bag replay (ros2 run dmp_learning replay --ros-args --params-file config/replay.yaml -p bag:=demo_bag)
/**:
  ros__parameters:
    bag: ""                   # bag folder or .mcap file to play (required)
    topic: ""                 # JointState topic to read; "": /joint_states or the only one
    rollout_update: -1        # >= 0: play this update's rollout of a learning run instead
    rollout_index: -1         # ... with this index (the noise-free one is the last)
    output_topic: joint_states
    speed: 1.0                # playback speed factor; can be changed while playing (ros2 param set /replay speed 2.0)
    restamp: true             # stamp with the node's clock; false: the recorded stamps
    wait_for_subscriber: 10.0 # s to wait for a subscriber before starting; 0: do not wait
