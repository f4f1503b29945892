"""Learn on an arm driven by ros2_control's joint_trajectory_controller: one generator (the arm's worker)
and the learner.

    ros2 launch dmp_learning robot_learning.launch.py model:=circle.yaml controller:=/arm_controller

The generator sends each safety-gated rollout as a FollowJointTrajectory goal to
``<controller>/follow_joint_trajectory`` (``interface:=topic``: one JointTrajectory on
``<controller>/joint_trajectory``, confirmed from ``<controller>/controller_state``) and rebuilds what the arm
did from ``joint_states``.  ``simulate:=true`` also starts ``sim`` in realtime mode as that controller, so the
same file runs without an arm.

For a bringup: ``namespace`` puts both nodes in a namespace, where the relative topic arguments (``controller``,
``joint_states``, ``controller_manager``; their defaults are relative) resolve as the bringup's own names do;
give an absolute name (``/arm_controller``) for a topic outside it.  ``shutdown_when_done:=false`` (for
inclusion from a bringup) ends only this file's nodes when learning ends, not the launch and its robot driver;
``true`` (the default) ends the launch, and a failed learner makes ``ros2 launch`` exit 1.
``generator_params`` is a parameter file for the generator (its safety gate, tolerances, timing:
``config/generator.yaml``), ``learner_params`` the learner's.

Arguments (``--show-args``): robot (named once for every node), joints, model, controller, controller_manager,
interface, joint_states, simulate, namespace, use_sim_time, shutdown_when_done, task, task_params, task_file,
n_updates, n_rollouts, output, approach_time, rollout_timeout, generator_params, learner_params,
blas_threads (BLAS/OpenMP threads of each node, default 1).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dmp_learning.tools.launching import BLAS_THREADS_ARG, blas_threads, end_with, given, joint_list, true_or_false

ARGS = {
    "robot": ("", "wam7, an example-robot-data name, a .urdf or .xacro path: the same for every node; '': the "
              "URDF on robot_description (the bringup's; with simulate:=true the sim's, of wam7)"),
    "joints": ("", "comma-separated joints the generator (and a simulated arm) drive (default: the model's); the "
               "others are locked"),
    "model": ("", "DMP model file from `dmp-learning fit` (required)"),
    "controller": ("joint_trajectory_controller", "the arm's joint_trajectory_controller (relative: in namespace)"),
    "controller_manager": ("controller_manager", "the controller_manager that says whether the controller is "
                           "active (relative: in namespace; '': not checked)"),
    "interface": ("action", "action (FollowJointTrajectory) | topic (JointTrajectory, confirmed from the "
                  "controller's controller_state)"),
    "joint_states": ("joint_states", "the arm's sensor_msgs/JointState topic (relative: in namespace)"),
    "simulate": ("false", "true: also start sim in realtime mode as the controller"),
    "namespace": ("", "namespace of the generator, the learner (and a simulated arm)"),
    "use_sim_time": ("false", "true: every node takes time from /clock"),
    "shutdown_when_done": ("true", "true: learning's end ends the launch (exit 1 if the learner failed); false: "
                           "only this file's nodes stop (for inclusion from a bringup)"),
    "task": ("circle", "the learner's task: circle | viapoint | track | external | package.module:Name"),
    "task_params": ("", "the task's settings as name=value pairs or YAML text of a mapping"),
    "task_file": ("", "a YAML file of the task's settings"),
    "n_updates": ("200", "PI2 updates"),
    "n_rollouts": ("10", "rollouts per update"),
    "output": ("learning_run", "the learner's output folder (resumed if it holds a checkpoint)"),
    "approach_time": ("2.0", "s of the move to each rollout's start"),
    "rollout_timeout": ("120.0", "s the learner waits for a rollout (more than approach_time + the movement)"),
    "generator_params": ("", "parameter file for the generator (e.g. a copy of config/generator.yaml); the "
                         "arguments above override it"),
    "learner_params": (PathJoinSubstitution([FindPackageShare("dmp_learning"), "config", "learner.yaml"]),
                       "parameter file for the learner"),
    "blas_threads": BLAS_THREADS_ARG,
}


def nodes(context):
    arg = LaunchConfiguration
    joints = joint_list(context)
    simulated = given(context, "robot").get("robot", "wam7")        # the sim publishes it on robot_description
    sim_time = {"use_sim_time": true_or_false(context, "use_sim_time")}
    shutdown = true_or_false(context, "shutdown_when_done")
    namespace = arg("namespace").perform(context).strip()
    arm = Node(package="dmp_learning", executable="sim", name="sim", namespace=namespace, output="screen",
               condition=IfCondition(arg("simulate")), remappings=[("joint_states", arg("joint_states"))],
               parameters=[{"robot": simulated, "mode": "realtime", "controller_name": arg("controller"),
                            **joints, **sim_time}])
    generator_files = [given(context, "generator_params")["generator_params"]] if given(context, "generator_params") \
        else []
    generator = Node(package="dmp_learning", executable="generator", name="generator", namespace=namespace,
                     output="screen",
                     parameters=[*generator_files,
                                 {"model": arg("model"), "robot": arg("robot"), "interface": arg("interface"),
                                  "controller": arg("controller"), "joint_states": arg("joint_states"),
                                  "controller_manager": arg("controller_manager"),
                                  "approach_time": arg("approach_time"), **joints, **sim_time}])
    learner = Node(package="dmp_learning", executable="learner", name="learner", namespace=namespace, output="screen",
                   parameters=[arg("learner_params"),
                               {"model": arg("model"), "robot": arg("robot"), "task": arg("task"),
                                "n_updates": arg("n_updates"), "n_rollouts": arg("n_rollouts"),
                                "output": arg("output"), "max_in_flight": 1,
                                "rollout_timeout": arg("rollout_timeout"),
                                **given(context, "task_params", "task_file"), **sim_time}])
    return [arm, generator, learner, end_with(learner, "the learner", shutdown, also=[generator, arm])]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGS.items()]
        + [OpaqueFunction(function=blas_threads), OpaqueFunction(function=nodes)])
