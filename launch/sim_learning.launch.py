"""Learn in simulation: N simulated arms (``sim`` in batch mode, faster than real time), one generator per arm,
and the learner; everything stops when the learner does.

    ros2 launch dmp_learning sim_learning.launch.py model:=circle.yaml workers:=2 n_updates:=50 output:=run1

Arguments (``ros2 launch dmp_learning sim_learning.launch.py --show-args``): robot (named once for every
node), joints, model, task, task_params, task_file, workers, n_updates, n_rollouts, output, max_in_flight (the
rollouts each worker holds, one batch in its sim; by default its share of an update, which overrides the
parameter file's), learner_params (a parameter file for the learner; the installed config/learner.yaml by
default), blas_threads (BLAS/OpenMP threads of each node, default 1).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dmp_learning.tools.launching import BLAS_THREADS_ARG, blas_threads, given, joint_list, stop_with

ARGS = {
    "robot": ("wam7", "wam7, an example-robot-data name or a URDF path: the same for every node"),
    "joints": ("", "comma-separated joints to move, the others locked (default: the model's, for the sims and "
               "the generators alike)"),
    "model": ("", "DMP model file from `dmp-learning fit` (required)"),
    "task": ("circle", "the learner's task: circle | viapoint | track | external | package.module:Name"),
    "task_params": ("", "the task's settings as name=value pairs or YAML text of a mapping (see docs/tasks.md)"),
    "task_file": ("", "a YAML file of the task's settings"),
    "workers": ("2", "number of simulated arms (sim + generator pairs)"),
    "n_updates": ("200", "PI2 updates"),
    "n_rollouts": ("10", "rollouts per update"),
    "output": ("learning_run", "the learner's output folder (resumed if it holds a checkpoint)"),
    "max_in_flight": ("", "rollouts each worker holds at once, simulated as one batch (default: its share of an "
                      "update, ceil((n_rollouts + 1) / workers))"),
    "learner_params": (PathJoinSubstitution([FindPackageShare("dmp_learning"), "config", "learner.yaml"]),
                       "parameter file for the learner"),
    "blas_threads": BLAS_THREADS_ARG,
}


def worker_count(context):
    text = LaunchConfiguration("workers").perform(context)
    try:
        n = int(text)
    except ValueError:
        raise RuntimeError(f"workers: expected a whole number >= 1, got {text!r}") from None
    if n < 1:
        raise RuntimeError(f"workers: expected a whole number >= 1, got {n}")
    return n


def workers(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)
    n = worker_count(context)
    if not arg("model"):
        raise RuntimeError("model: a DMP model file is required (make one with `dmp-learning fit`)")
    robot, model, joints = arg("robot"), arg("model"), joint_list(context)
    actions = []
    for i in range(1, n + 1):
        actions.append(Node(package="dmp_learning", executable="sim", name="sim", namespace=f"sim{i}",
                            parameters=[{"robot": robot, "mode": "batch", "seed": i, **joints}], output="screen"))
        actions.append(Node(package="dmp_learning", executable="generator", name=f"generator_{i}",
                            parameters=[{"model": model, "robot": robot, "interface": "batch",
                                         "controller": f"/sim{i}", **joints}], output="screen"))
    return actions


def learner(context):
    """The learner, with the task's settings only where given (an empty argument leaves the parameter file's)."""
    params = {name: LaunchConfiguration(name) for name in ("model", "robot", "task", "n_updates", "n_rollouts",
                                                            "output")}
    params.update(given(context, "task_params", "task_file"))
    # the learner waits for every worker of this launch before its first update, so all of them share the run
    n = worker_count(context)
    params["workers"] = [f"/generator_{i}" for i in range(1, n + 1)]
    # each worker gets its share of an update at once, which its sim simulates as one batch
    value = {}
    for name in ("n_rollouts", "max_in_flight"):
        text = LaunchConfiguration(name).perform(context)
        if (text or name == "n_rollouts") and (not text.isdigit() or int(text) < 1):
            raise RuntimeError(f"{name}: expected a whole number >= 1, got {text!r}")
        value[name] = int(text) if text else None
    params["max_in_flight"] = value["max_in_flight"] or -(-(value["n_rollouts"] + 1) // n)
    node = Node(package="dmp_learning", executable="learner", name="learner", output="screen",
                parameters=[LaunchConfiguration("learner_params"), params])
    return [node, stop_with(node, "the learner")]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGS.items()]
        + [OpaqueFunction(function=blas_threads), OpaqueFunction(function=workers),
           OpaqueFunction(function=learner)])
