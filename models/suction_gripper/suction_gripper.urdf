<?xml version="1.0"?>
<!-- Vacuum gripper: a short tool body with a 40 mm suction cup. The model frame is the
     mounting flange (weld it to the UR10's tool0); the frame "tcp" is at the centre of the
     cup face, z pointing out of the cup. Mass 0.6 kg. -->
<robot name="suction_gripper" xmlns:drake="http://drake.mit.edu">
  <link name="gripper_body">
    <inertial><origin xyz="0 0 0.055"/><mass value="0.6"/><inertia ixx="6.2e-4" iyy="6.2e-4" izz="2.7e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual name="flange_visual"><origin xyz="0 0 0.005"/><geometry><cylinder radius="0.045" length="0.01"/></geometry><material name="flange_visual"><color rgba="0.2 0.2 0.22 1"/></material></visual>
    <visual name="body_visual"><origin xyz="0 0 0.055"/><geometry><cylinder radius="0.03" length="0.09"/></geometry><material name="body_visual"><color rgba="0.85 0.55 0.1 1"/></material></visual>
    <visual name="cup_visual"><origin xyz="0 0 0.11"/><geometry><cylinder radius="0.02" length="0.02"/></geometry><material name="cup_visual"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision name="body_collision"><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.045" length="0.10"/></geometry></collision>
    <collision name="cup_collision"><origin xyz="0 0 0.11"/><geometry><cylinder radius="0.02" length="0.02"/></geometry></collision>
  </link>
  <frame name="tcp" link="gripper_body" xyz="0 0 0.12" rpy="0 0 0"/>
</robot>
