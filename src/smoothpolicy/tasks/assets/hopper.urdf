<?xml version="1.0"?>
<!--
  Planar single-leg hopper written for smoothpolicy (VERONICA §4, Fig. 10: 5 degrees of freedom,
  heel and toe contact points). Masses and lengths follow Gymnasium's Hopper (torso 3.53 kg / 0.4 m,
  thigh 3.93 kg / 0.45 m, shank ("leg") 2.71 kg / 0.5 m, foot 0.39 m) except the foot: it is rigid on
  the shank (no ankle joint), weighs 1 kg (Gymnasium: 5.09 kg, which a rigid-footed leg cannot lift
  in a hop) and is pitched by 0.8 rad, so that with the foot flat the shank leans 0.8 rad forward.
  With a rigid foot the shank cannot move in stance; the push-off comes from the thigh turning about
  the knee, and the crouched stance (thigh 0.8 rad back) gives it a 14 cm stroke while the centre of
  mass stays over the foot. Inertias are those of solid cylinders (links) and a solid box (foot).

  Moving joints, in the order of q: rootx (prismatic, world x), rootz (prismatic, world z), rooty
  (revolute about y at the torso centre: torso pitch, passive), hip and knee (revolute about y,
  actuated). The two intermediate prismatic links carry 1 g so that MuJoCo accepts them as moving
  bodies; both engines see the same masses. Angles: a link hanging along -z rotated by +a about y
  has its lower end at -x (rotation about y turns z toward x).

  Contact points: frames "heel" and "toe" on the sole, 6 cm below the ankle, 0.13 m behind and
  0.26 m ahead of it. With the foot flat they are aligned with the world axes and, on the ground,
  at z = 0. No collision geometry here: sim/model.py adds the contact spheres and the floor.
  Damping, friction and armature are zero so that Pinocchio and MuJoCo give the same dynamics.
-->
<robot name="hopper">
  <mujoco>
    <compiler discardvisual="true" fusestatic="false" balanceinertia="false" angle="radian"/>
  </mujoco>

  <link name="ground"/>

  <joint name="rootx" type="prismatic">
    <parent link="ground"/>
    <child link="root_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="0" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="root_x">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="rootz" type="prismatic">
    <parent link="root_x"/>
    <child link="root_z"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="0" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="root_z">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
  </link>

  <joint name="rooty" type="revolute">
    <parent link="root_z"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-100" upper="100" effort="0" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="torso">
    <inertial>
      <!-- solid cylinder 0.4 m x r 0.05 m centred on the rooty joint -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.53"/>
      <inertia ixx="0.04927291666666667" ixy="0" ixz="0" iyy="0.04927291666666667" iyz="0" izz="0.0044125"/>
    </inertial>
  </link>

  <joint name="hip" type="revolute">
    <parent link="torso"/>
    <child link="thigh"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-100" upper="100" effort="200" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="thigh">
    <inertial>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <mass value="3.93"/>
      <inertia ixx="0.06877500000000002" ixy="0" ixz="0" iyy="0.06877500000000002" iyz="0" izz="0.0049125"/>
    </inertial>
  </link>

  <joint name="knee" type="revolute">
    <parent link="thigh"/>
    <child link="shank"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-100" upper="100" effort="200" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="shank">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="2.71"/>
      <inertia ixx="0.057542333333333334" ixy="0" ixz="0" iyy="0.057542333333333334" iyz="0" izz="0.002168"/>
    </inertial>
  </link>

  <!-- rigid ankle: the foot is pitched by -0.8 rad relative to the shank -->
  <joint name="ankle" type="fixed">
    <parent link="shank"/>
    <child link="foot"/>
    <origin xyz="0 0 -0.5" rpy="0 -0.8 0"/>
  </joint>
  <link name="foot">
    <inertial>
      <!-- solid box 0.39 x 0.1 x 0.06 m between heel and toe -->
      <origin xyz="0.065 0 -0.03" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0011333333333333336" ixy="0" ixz="0" iyy="0.012975" iyz="0" izz="0.013508333333333334"/>
    </inertial>
  </link>

  <joint name="heel_joint" type="fixed">
    <parent link="foot"/>
    <child link="heel"/>
    <origin xyz="-0.13 0 -0.06" rpy="0 0 0"/>
  </joint>
  <link name="heel"/>

  <joint name="toe_joint" type="fixed">
    <parent link="foot"/>
    <child link="toe"/>
    <origin xyz="0.26 0 -0.06" rpy="0 0 0"/>
  </joint>
  <link name="toe"/>
</robot>
