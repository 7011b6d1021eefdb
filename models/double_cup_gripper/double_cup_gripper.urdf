<?xml version="1.0"?>
<!-- Vacuum gripper with two 20 mm cups 28 mm apart along x, on a bar under the same tool
     body as models/suction_gripper. The model frame is the mounting flange (weld it to
     the UR10's tool0); the frame "tcp" is at the centre of the cup faces, between the
     cups, z pointing out of them, x along the bar. Mass 0.65 kg. -->
<robot name="double_cup_gripper" xmlns:drake="http://drake.mit.edu">
  <link name="gripper_body">
    <inertial><origin xyz="0 0 0.057"/><mass value="0.65"/><inertia ixx="6.8e-4" iyy="7.0e-4" izz="3.0e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual name="flange_visual"><origin xyz="0 0 0.005"/><geometry><cylinder radius="0.045" length="0.01"/></geometry><material name="flange_visual"><color rgba="0.2 0.2 0.22 1"/></material></visual>
    <visual name="body_visual"><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.03" length="0.08"/></geometry><material name="body_visual"><color rgba="0.15 0.45 0.75 1"/></material></visual>
    <visual name="bar_visual"><origin xyz="0 0 0.095"/><geometry><box size="0.06 0.024 0.01"/></geometry><material name="bar_visual"><color rgba="0.6 0.6 0.62 1"/></material></visual>
    <visual name="cup_a_visual"><origin xyz="-0.014 0 0.11"/><geometry><cylinder radius="0.01" length="0.02"/></geometry><material name="cup_visual"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <visual name="cup_b_visual"><origin xyz="0.014 0 0.11"/><geometry><cylinder radius="0.01" length="0.02"/></geometry><material name="cup_visual"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision name="body_collision"><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.045" length="0.10"/></geometry></collision>
    <collision name="cup_a_collision"><origin xyz="-0.014 0 0.11"/><geometry><cylinder radius="0.01" length="0.02"/></geometry></collision>
    <collision name="cup_b_collision"><origin xyz="0.014 0 0.11"/><geometry><cylinder radius="0.01" length="0.02"/></geometry></collision>
  </link>
  <frame name="tcp" link="gripper_body" xyz="0 0 0.12" rpy="0 0 0"/>
</robot>
