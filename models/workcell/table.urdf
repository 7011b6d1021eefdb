<?xml version="1.0"?>
<!-- The work table in front of the robot: a 0.80 m (x) by 1.40 m (y) top, 0.04 m thick,
     its surface 0.80 m above the floor, its centre 0.80 m in front of the torso. Like the
     torso, the model frame is the cell's world frame (on the floor below the torso, x
     towards the table, z up): weld it to the world origin. The frame "top_center" is the
     centre of the top surface. Scenarios are checked against the collision box
     "top_collision". -->
<robot name="table" xmlns:drake="http://drake.mit.edu">
  <link name="table">
    <visual name="top_visual"><origin xyz="0.80 0 0.78"/><geometry><box size="0.80 1.40 0.04"/></geometry><material name="top_visual"><color rgba="0.78 0.72 0.6 1"/></material></visual>
    <collision name="top_collision"><origin xyz="0.80 0 0.78"/><geometry><box size="0.80 1.40 0.04"/></geometry>
      <drake:proximity_properties><drake:mu_static value="0.6"/><drake:mu_dynamic value="0.5"/></drake:proximity_properties></collision>
    <visual name="leg_1_visual"><origin xyz="1.16 0.66 0.38"/><geometry><box size="0.05 0.05 0.76"/></geometry><material name="leg_1_visual"><color rgba="0.4 0.4 0.42 1"/></material></visual>
    <visual name="leg_2_visual"><origin xyz="1.16 -0.66 0.38"/><geometry><box size="0.05 0.05 0.76"/></geometry><material name="leg_2_visual"><color rgba="0.4 0.4 0.42 1"/></material></visual>
    <visual name="leg_3_visual"><origin xyz="0.44 0.66 0.38"/><geometry><box size="0.05 0.05 0.76"/></geometry><material name="leg_3_visual"><color rgba="0.4 0.4 0.42 1"/></material></visual>
    <visual name="leg_4_visual"><origin xyz="0.44 -0.66 0.38"/><geometry><box size="0.05 0.05 0.76"/></geometry><material name="leg_4_visual"><color rgba="0.4 0.4 0.42 1"/></material></visual>
  </link>
  <frame name="top_center" link="table" xyz="0.80 0 0.80" rpy="0 0 0"/>
</robot>
