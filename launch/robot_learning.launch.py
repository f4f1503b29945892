"""Learn on an arm driven by ros2_control's joint_trajectory_controller: one generator (the arm's worker)
and the learner; everything stops when the learner does.

    ros2 launch dmp_learning robot_learning.launch.py model:=circle.yaml controller:=/arm_controller

The generator sends each safety-gated rollout as a FollowJointTrajectory goal to
``<controller>/follow_joint_trajectory`` (``interface:=topic``: one JointTrajectory on
``<controller>/joint_trajectory``) and rebuilds what the arm did from ``joint_states``.  ``simulate:=true``
also starts ``sim`` in realtime mode as that controller, so the same file runs without an arm.

Arguments (``--show-args``): robot (named once for every node), joints, model, controller, interface,
joint_states, simulate, task, task_params, task_file, n_updates, n_rollouts, output, approach_time,
rollout_timeout, learner_params, blas_threads (BLAS/OpenMP threads of each node, default 1).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dmp_learning.tools.launching import BLAS_THREADS_ARG, blas_threads, given, joint_list, stop_with

ARGS = {
    "robot": ("wam7", "wam7, an example-robot-data name or a URDF path: the same for every node"),
    "joints": ("", "comma-separated joints the generator (and a simulated arm) drive (default: the model's); the "
               "others are locked"),
    "model": ("", "DMP model file from `dmp-learning fit` (required)"),
    "controller": ("joint_trajectory_controller", "name of the arm's joint_trajectory_controller"),
    "interface": ("action", "action (FollowJointTrajectory) | topic (JointTrajectory, without control_msgs)"),
    "joint_states": ("/joint_states", "the arm's sensor_msgs/JointState topic"),
    "simulate": ("false", "true: also start sim in realtime mode as the controller"),
    "task": ("circle", "the learner's task: circle | viapoint | track | external | package.module:Name"),
    "task_params": ("", "the task's settings as name=value pairs or YAML text of a mapping"),
    "task_file": ("", "a YAML file of the task's settings"),
    "n_updates": ("200", "PI2 updates"),
    "n_rollouts": ("10", "rollouts per update"),
    "output": ("learning_run", "the learner's output folder (resumed if it holds a checkpoint)"),
    "approach_time": ("2.0", "s of the move to each rollout's start"),
    "rollout_timeout": ("120.0", "s the learner waits for a rollout (more than approach_time + the movement)"),
    "learner_params": (PathJoinSubstitution([FindPackageShare("dmp_learning"), "config", "learner.yaml"]),
                       "parameter file for the learner"),
    "blas_threads": BLAS_THREADS_ARG,
}


def nodes(context):
    arg = LaunchConfiguration
    joints = joint_list(context)
    arm = Node(package="dmp_learning", executable="sim", name="sim", output="screen",
               condition=IfCondition(arg("simulate")), remappings=[("joint_states", arg("joint_states"))],
               parameters=[{"robot": arg("robot"), "mode": "realtime", "controller_name": arg("controller"),
                            **joints}])
    generator = Node(package="dmp_learning", executable="generator", name="generator", output="screen",
                     parameters=[{"model": arg("model"), "robot": arg("robot"), "interface": arg("interface"),
                                  "controller": arg("controller"), "joint_states": arg("joint_states"),
                                  "approach_time": arg("approach_time"), **joints}])
    learner = Node(package="dmp_learning", executable="learner", name="learner", output="screen",
                   parameters=[arg("learner_params"),
                               {"model": arg("model"), "robot": arg("robot"), "task": arg("task"),
                                "n_updates": arg("n_updates"), "n_rollouts": arg("n_rollouts"),
                                "output": arg("output"), "max_in_flight": 1,
                                "rollout_timeout": arg("rollout_timeout"),
                                **given(context, "task_params", "task_file")}])
    return [arm, generator, learner, stop_with(learner, "the learner")]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGS.items()]
        + [OpaqueFunction(function=blas_threads), OpaqueFunction(function=nodes)])
