"""Record a demonstration from a joint-state topic into a rosbag2 MCAP bag.

    ros2 launch dmp_learning record.launch.py topic:=/joint_states output:=circle_demo start_mode:=motion

Arguments (``--show-args``): topic, output, robot, start_mode, duration, recorder_params (the installed
config/recorder.yaml by default), blas_threads.  With start_mode service, start and stop it with
``ros2 service call /recorder/start std_srvs/srv/Trigger`` (and ``/recorder/stop``).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from dmp_learning.tools.launching import BLAS_THREADS_ARG, blas_threads, stop_with

ARGS = {
    "topic": ("joint_states", "sensor_msgs/JointState topic to record (any joint order, QoS or extra joints)"),
    "output": ("", "bag folder to create ('': demo_<date>_<time>); an existing path is refused"),
    "robot": ("wam7", "robot the demonstration belongs to (metadata)"),
    "start_mode": ("service", "service | motion | immediate"),
    "duration": ("0.0", "s after the start to stop; 0: no limit"),
    "recorder_params": (PathJoinSubstitution([FindPackageShare("dmp_learning"), "config", "recorder.yaml"]),
                        "parameter file for the recorder"),
    "blas_threads": BLAS_THREADS_ARG,
}


def generate_launch_description():
    recorder = Node(package="dmp_learning", executable="recorder", name="recorder", output="screen",
                    parameters=[LaunchConfiguration("recorder_params"),
                                {name: LaunchConfiguration(name)
                                 for name in ("topic", "output", "robot", "start_mode", "duration")}])
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGS.items()]
        + [OpaqueFunction(function=blas_threads), recorder, stop_with(recorder, "the recorder")])
