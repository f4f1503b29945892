"""Running a learning run, ROS-free: the run and its executors (``run``), the learner node's loop over remote workers
(``remote``) with what it knows of them (``workers``), dispatch of rollouts to them (``dispatch``), the external
task's scoring handshake (``scorer``), reuse of rollouts after a crash (``reuse``) and the run's output folder
(``output``), references from DMP weights and their safety gate (``reference``, ``safety``), the wire format, the
joint_trajectory_controller's rules (``jtc``), joint-state streaming, the recording gate, checkpoints and the
run's summary, and the child processes of the demo and the tests (``processes``)."""
