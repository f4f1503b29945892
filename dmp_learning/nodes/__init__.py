"""The ROS 2 nodes (rclpy): thin layers of parameters and messages around :mod:`dmp_learning.runtime`.

Importing this package (every node's entry point does, before its module imports numpy) sets the BLAS and
OpenMP threads of the process from ``DMP_LEARNING_BLAS_THREADS``, one by default: the nodes of a job share
the cores (:mod:`dmp_learning.runtime.threads`).
"""
import sys

from ..runtime.threads import limit_blas_threads

try:
    limit_blas_threads()
except ValueError as exc:                       # a bad environment: one line, not a traceback from an import
    print(f"error: {exc}", file=sys.stderr)
    raise SystemExit(2) from None
