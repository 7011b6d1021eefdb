<?xml version="1.0"?>
<!-- The torso of the dual-arm robot (a stand-in for the pi4 Workerbot 3; our layout):
     a pedestal, a shoulder plate that carries both UR10s, a neck and a head that carries
     the Kinect-like camera. The model frame sits on the floor below the torso, x towards
     the table, z up; weld it to the world origin. Where the arms and the camera are
     mounted on it is the cell's description: models/cell/dual_ur10.dmd.yaml. -->
<robot name="torso" xmlns:drake="http://drake.mit.edu">
  <link name="torso">
    <visual name="pedestal_visual"><origin xyz="-0.10 0 0.475"/><geometry><box size="0.35 0.45 0.95"/></geometry><material name="pedestal_visual"><color rgba="0.35 0.38 0.42 1"/></material></visual>
    <collision name="pedestal_collision"><origin xyz="-0.10 0 0.475"/><geometry><box size="0.35 0.45 0.95"/></geometry></collision>
    <visual name="shoulder_plate_visual"><origin xyz="0 0 0.975"/><geometry><box size="0.30 0.90 0.05"/></geometry><material name="shoulder_plate_visual"><color rgba="0.3 0.32 0.36 1"/></material></visual>
    <collision name="shoulder_plate_collision"><origin xyz="0 0 0.975"/><geometry><box size="0.30 0.90 0.05"/></geometry></collision>
    <visual name="neck_visual"><origin xyz="-0.12 0 1.375"/><geometry><box size="0.10 0.10 0.75"/></geometry><material name="neck_visual"><color rgba="0.35 0.38 0.42 1"/></material></visual>
    <collision name="neck_collision"><origin xyz="-0.12 0 1.375"/><geometry><box size="0.10 0.10 0.75"/></geometry></collision>
    <visual name="head_visual"><origin xyz="-0.09 0 1.80"/><geometry><box size="0.07 0.28 0.07"/></geometry><material name="head_visual"><color rgba="0.08 0.08 0.08 1"/></material></visual>
    <collision name="head_collision"><origin xyz="-0.09 0 1.80"/><geometry><box size="0.07 0.28 0.07"/></geometry></collision>
  </link>
</robot>
