"""Learn in simulation: N simulated arms (``sim`` in batch mode, faster than real time), one generator per arm,
and the learner; everything stops when the learner does.

    ros2 launch dmp_learning sim_learning.launch.py model:=circle.yaml workers:=2 n_updates:=50 output:=run1

Arguments (``ros2 launch dmp_learning sim_learning.launch.py --show-args``): robot (named once for every
node), model, task, task_params, task_file, workers, n_updates, n_rollouts, output, learner_params (a
parameter file for the learner; the installed config/learner.yaml by default).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dmp_learning.launching import stop_with

ARGS = {
    "robot": ("wam7", "wam7, an example-robot-data name or a URDF path: the same for every node"),
    "model": ("", "DMP model file from `dmp-learning fit` (required)"),
    "task": ("circle", "the learner's task: circle | viapoint | track | external | package.module:Name"),
    "task_params": ("", "the task's settings as YAML text of a mapping (see the README's Tasks section)"),
    "task_file": ("", "a YAML file of the task's settings"),
    "workers": ("2", "number of simulated arms (sim + generator pairs)"),
    "n_updates": ("200", "PI2 updates"),
    "n_rollouts": ("10", "rollouts per update"),
    "output": ("learning_run", "the learner's output folder (resumed if it holds a checkpoint)"),
    "learner_params": (PathJoinSubstitution([FindPackageShare("dmp_learning"), "config", "learner.yaml"]),
                       "parameter file for the learner"),
}


def workers(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)
    try:
        n = int(arg("workers"))
    except ValueError:
        raise RuntimeError(f"workers: expected a whole number >= 1, got {arg('workers')!r}") from None
    if n < 1:
        raise RuntimeError(f"workers: expected a whole number >= 1, got {n}")
    if not arg("model"):
        raise RuntimeError("model: a DMP model file is required (make one with `dmp-learning fit`)")
    robot, model = arg("robot"), arg("model")
    actions = []
    for i in range(1, n + 1):
        actions.append(Node(package="dmp_learning", executable="sim", name="sim", namespace=f"sim{i}",
                            parameters=[{"robot": robot, "mode": "batch", "seed": i}], output="screen"))
        actions.append(Node(package="dmp_learning", executable="generator", name=f"generator_{i}",
                            parameters=[{"model": model, "robot": robot, "interface": "batch",
                                         "controller": f"/sim{i}"}], output="screen"))
    return actions


def learner(context):
    """The learner, with the task's settings only where given (an empty argument leaves the parameter file's)."""
    given = {name: LaunchConfiguration(name) for name in ("model", "robot", "task", "n_updates", "n_rollouts",
                                                           "output")}
    given.update({name: LaunchConfiguration(name).perform(context) for name in ("task_params", "task_file")
                  if LaunchConfiguration(name).perform(context)})
    node = Node(package="dmp_learning", executable="learner", name="learner", output="screen",
                parameters=[LaunchConfiguration("learner_params"), given])
    return [node, stop_with(node, "the learner")]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGS.items()]
        + [OpaqueFunction(function=workers), OpaqueFunction(function=learner)])
