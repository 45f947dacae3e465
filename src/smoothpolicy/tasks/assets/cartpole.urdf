<?xml version="1.0"?>
<!--
  Cart-pole written for smoothpolicy: a 1 kg cart on a rail along x (prismatic joint "slider",
  actuated by a horizontal force) carrying a 0.3 kg, 0.5 m uniform pole on a passive hinge
  ("hinge", axis y). Angle convention: hinge = 0 is hanging straight down, hinge = pi is upright.
  The joint ranges are wide on purpose (no limit is ever reached in the task); damping and
  friction are zero so that Pinocchio and MuJoCo give the same dynamics.
-->
<robot name="cartpole">
  <mujoco>
    <compiler discardvisual="true" fusestatic="false" balanceinertia="false" angle="radian"/>
  </mujoco>

  <link name="rail"/>

  <joint name="slider" type="prismatic">
    <parent link="rail"/>
    <child link="cart"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-20" upper="20" effort="30" velocity="100"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <!-- solid box 0.3 x 0.2 x 0.1 m -->
      <inertia ixx="0.004166666666666667" ixy="0" ixz="0" iyy="0.008333333333333333" iyz="0" izz="0.010833333333333334"/>
    </inertial>
  </link>

  <joint name="hinge" type="revolute">
    <parent link="cart"/>
    <child link="pole"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-100" upper="100" effort="0" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="pole">
    <inertial>
      <!-- uniform rod of length 0.5 m hanging along -z at hinge = 0 -->
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00625" ixy="0" ixz="0" iyy="0.00625" iyz="0" izz="0.00001"/>
    </inertial>
  </link>

  <!-- Pole tip: the end-effector point whose position defines the task error. -->
  <joint name="tip_joint" type="fixed">
    <parent link="pole"/>
    <child link="tip"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
