<?xml version="1.0"?>
<!--
  Barrett WAM, 7-DOF arm with the 3-DOF wrist, no hand.  Written for dmp_learning from published figures
  (Barrett WAM User's Manual D1001, libbarrett wam7w.conf, OpenRAVE wam7.kinbody.xml, jhu-lcsr barrett_model):

  * Kinematics: a joint-frame chain equal to the standard (Spong) DH chain of the manual, Table 5 (all theta
    offsets 0).  base_link is the base mounting face; the shoulder (libbarrett's frame 0) is 0.346 m above it.
    Links 1-3 sit at the shoulder, link4 on the elbow axis, links 5-7 at the wrist centre.
  * Fixed frames: `wrist_centre` (the common point of the J5, J6, J7 axes, coincident with link7's origin) and
    `toolplate`, d7 = 0.06 m (manual) along the J7 axis beyond the wrist centre.
  * Position limits: Barrett manual Table 6.  Note home (q2 = -2.0, q4 = 3.13) sits at or past them.
  * Velocity limits: OpenRAVE maxvel (Barrett publishes none).
  * Effort limits: continuous torque from the motor specs x transmission ratio.  J2/J3 and J5/J6 share
    motors through cable differentials, so their maxima cannot all be reached at once.
  * Inertials: libbarrett "Sept 2008" set (given in the DH frames) expressed in these URDF link frames (COM and
    tensor about the COM, axes parallel to the link frame, rpy 0).
  * Base: mass 9.97059584 kg (fixed, has no effect on the arm dynamics).  Its COM and tensor are not published;
    the values below are placeholders (COM on the J1 axis half-way up the base, small diagonal tensor).
  * Reflected rotor inertia (armature) and friction are NOT part of this file; see
    dmp_learning.robot.model.load_robot(armature=True).
  * Visual geometry: a few plain cylinders, only to make the chain visible in a viewer.
-->
<robot name="wam7">

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.173" rpy="0 0 0"/>
      <mass value="9.97059584"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.173" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.346"/></geometry>
    </visual>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="-0.00443 -0.00066 -0.12189" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.13488033" ixy="-0.00012485" ixz="0.00213041"
               iyy="0.09046330" iyz="-0.00068555" izz="0.11328369"/>
    </inertial>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="-0.00237 -0.01542 0.03106" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.02140958" ixy="-0.00002461" ixz="0.00027172"
               iyy="0.01558906" iyz="0.00181920" izz="0.01377875"/>
    </inertial>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0.00674 0.00003 0.34249" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.05911077" ixy="0.00000738" ixz="0.00249612"
               iyy="0.05927043" iyz="0.00001767" izz="0.00324550"/>
    </inertial>
    <visual>
      <!-- upper arm: shoulder to elbow, 0.55 m along z of this frame -->
      <origin xyz="0 0 0.275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.55"/></geometry>
    </visual>
  </link>

  <link name="link4">
    <inertial>
      <origin xyz="-0.03946592 -0.11927695 0.00006822" rpy="0 0 0"/>
      <mass value="2.17266212"/>
      <inertia ixx="0.01067491" ixy="0.00135557" ixz="0.00004503"
               iyy="0.00282036" iyz="0.00011002" izz="0.01058659"/>
    </inertial>
    <visual>
      <!-- forearm: elbow to wrist centre, 0.3 m along -y of this frame, offset -0.045 in x -->
      <origin xyz="-0.045 -0.15 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
    </visual>
  </link>

  <link name="link5">
    <inertial>
      <origin xyz="0.00005483 0.00148493 -0.02886286" rpy="0 0 0"/>
      <mass value="0.35655692"/>
      <inertia ixx="0.00037112" ixy="-0.00000003" ixz="0.00000008"
               iyy="0.00038209" iyz="0.00001613" izz="0.00019434"/>
    </inertial>
  </link>

  <link name="link6">
    <inertial>
      <origin xyz="-0.00005923 -0.02419052 -0.01686123" rpy="0 0 0"/>
      <mass value="0.40915886"/>
      <inertia ixx="0.00054889" ixy="0.00000010" ixz="0.00000019"
               iyy="0.00045133" iyz="0.00004430" izz="0.00023846"/>
    </inertial>
  </link>

  <link name="link7">
    <inertial>
      <origin xyz="0.00014836 0.00007252 0.05664815" rpy="0 0 0"/>
      <mass value="0.07548270"/>
      <inertia ixx="0.00003911" ixy="0.00000019" ixz="0"
               iyy="0.00003877" iyz="0" izz="0.00007614"/>
    </inertial>
    <visual>
      <!-- wrist to tool plate, 0.06 m along z -->
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.06"/></geometry>
    </visual>
  </link>

  <link name="wrist_centre"/>
  <link name="toolplate"/>

  <joint name="wam_j1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.346" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" velocity="1.571" effort="62.6"/>
  </joint>

  <joint name="wam_j2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" velocity="1.047" effort="84.2"/>
  </joint>

  <joint name="wam_j3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" velocity="2.094" effort="50.1"/>
  </joint>

  <joint name="wam_j4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.045 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" velocity="2.094" effort="26.8"/>
  </joint>

  <joint name="wam_j5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="-0.045 -0.3 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" velocity="4.189" effort="6.9"/>
  </joint>

  <joint name="wam_j6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="4.189" effort="6.9"/>
  </joint>

  <joint name="wam_j7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="1.047" effort="1.36"/>
  </joint>

  <joint name="wam_wrist_centre" type="fixed">
    <parent link="link7"/>
    <child link="wrist_centre"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <joint name="wam_toolplate" type="fixed">
    <parent link="link7"/>
    <child link="toolplate"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>

</robot>
