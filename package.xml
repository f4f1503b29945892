<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dmp_learning</name>
  <version>0.1.0</version>
  <description>
    Learn joint trajectories from demonstration with Dynamic Movement Primitives and improve them with
    PI2 / PI2-CMA, relevant-direction and dual-layer exploration and coordination matrices
    (Colome and Torras). ROS-free core, thin rclpy nodes, MCAP rollout logs.
  </description>
  <maintainer email="dmp-learning@example.com">dmp_learning maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- no <buildtool_depend>ament_python</buildtool_depend>: ament_python is a build type (see <export>), not a
       package, and rosdep cannot resolve it -->

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <!-- FollowJointTrajectory, the interface of ros2_control's joint_trajectory_controller -->
  <exec_depend>control_msgs</exec_depend>
  <!-- share/dmp_learning/launch/*.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <!-- expands a robot given as a .xacro file (pip: xacro, setup.py extra "robot") -->
  <exec_depend>xacro</exec_depend>
  <!-- example-robot-data is neither a Jazzy package nor a rosdep key.  It is needed only for robots other
       than the bundled WAM (config/wam7.urdf): `pip install example-robot-data` (setup.py extra "robot");
       without it the sim and learner say so when such a robot is asked for. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- pip: mcap-ros2-support, which pulls in mcap -->
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>ros2cli</test_depend>
  <test_depend>ros2run</test_depend>
  <test_depend>ros2param</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
