"""dmp_learning: learn a movement from demonstration with DMPs, improve it with PI2 (Colome & Torras).

The core modules (kernels, dmp, exploration, pi2, coordination, learning, tasks) depend on numpy and scipy
only; ROS lives in ``dmp_learning.nodes``.
"""
__version__ = "0.1.0"
