"""Running a learning run, ROS-free: the run and its executors (``run``), dispatch of rollouts to workers,
references from DMP weights and their safety gate (``reference``, ``safety``), the wire format, the
joint_trajectory_controller's rules (``jtc``), joint-state streaming, the recording gate, checkpoints and the
run's summary, and the child processes of the demo and the tests (``processes``)."""
