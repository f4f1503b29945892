"""BLAS/OpenMP threads per process: one by default for the nodes (they share the cores), set by
DMP_LEARNING_BLAS_THREADS, the demo's --blas-threads and the launch files' blas_threads argument."""

import pytest

from dmp_learning.runtime.threads import LIBRARY_VARIABLES, VARIABLE, child_env, limit_blas_threads

# What OpenBLAS itself says, asked through its C API in a fresh process (numpy's wheels bundle OpenBLAS; an
# installation built on another BLAS has no such library loaded, and the probe prints "none").
def test_the_rule_for_each_environment():
    env = {}
    assert limit_blas_threads(env) == 1 and all(env[v] == "1" for v in LIBRARY_VARIABLES)
    env = {"OMP_NUM_THREADS": "4"}
    assert limit_blas_threads(env) is None and env == {"OMP_NUM_THREADS": "4"}
    env = {"OMP_NUM_THREADS": "4", VARIABLE: "3"}
    assert limit_blas_threads(env) == 3 and all(env[v] == "3" for v in LIBRARY_VARIABLES)
    env = {VARIABLE: "0", "MKL_NUM_THREADS": "2"}
    assert limit_blas_threads(env) is None and env == {VARIABLE: "0", "MKL_NUM_THREADS": "2"}
    for bad in ("-1", "two", "1.5", ""):
        with pytest.raises(ValueError, match=f"{VARIABLE}: expected a whole number of threads >= 0"):
            limit_blas_threads({VARIABLE: bad})
    assert child_env(2, {"OMP_NUM_THREADS": "4"}) == {VARIABLE: "2", **{v: "2" for v in LIBRARY_VARIABLES}}
    assert child_env(0, {"OMP_NUM_THREADS": "4"}) == {VARIABLE: "0", "OMP_NUM_THREADS": "4"}


def test_the_launch_argument_sets_every_nodes_thread_count():
    pytest.importorskip("launch", reason="ROS 2's launch is not installed (../shared/ros2-tools)")
    from launch import LaunchContext

    from dmp_learning.tools.launching import blas_threads

    context = LaunchContext()
    context.launch_configurations["blas_threads"] = "2"
    for action in blas_threads(context):
        action.execute(context)
    assert context.environment[VARIABLE] == "2"
    context.launch_configurations["blas_threads"] = "all"
    with pytest.raises(RuntimeError, match="blas_threads: expected a whole number of threads >= 0"):
        blas_threads(context)
