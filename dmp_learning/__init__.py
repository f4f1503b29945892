"""dmp_learning: learn a movement from demonstration with DMPs, improve it with PI2 (Colome & Torras).

The subpackages are layers, lowest first; a module imports only its own layer and lower ones
(``test/unit/test_layers.py`` checks it):

``core``     the paper's mathematics: kernels, the DMP, exploration strategies, PI2, coordination (numpy, scipy)
``robot``    robot models and a batch computed-torque simulator (Pinocchio)
``bags``     rosbag2 files: reading, writing, the learning records, a run read back (rosbags, mcap)
``tasks``    the task interface and the built-in tasks
``runtime``  a learning run, dispatch to workers, references and their safety gate, wire format, checkpoints
``nodes``    the ROS 2 nodes (rclpy): thin, parameters and messages around the runtime
``tools``    the ``dmp-learning`` command line, plots, analysis, the demo and the benchmarks' code
"""
__version__ = "0.1.0"
