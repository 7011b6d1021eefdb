# The dual-arm assembly cell as Drake model directives: one description that the
# simulator's plant, the collision checker's plant and the arms' kinematics all load
# (workcell/cell.py). The world frame is on the floor below the torso, x towards the
# table, y to the robot's left, z up.
#
# lfd reads these model instances by name: torso, table, left_arm, left_gripper,
# right_arm, right_gripper (each arm a UR10 whose base_link is welded to its mount,
# each gripper welded to its arm's tool0 by its gripper_body), and two frames on the
# head: camera_optical (the depth camera; Drake's camera convention: x right, y down,
# z along the view) and color_optical (the colour camera beside it). A cell with other
# mounts, another camera pose or another table is another copy of this file, named by
# the scenario's models.directives.
directives:
- add_model:
    name: torso
    file: package://lfd_models/workcell/torso.sdf
- add_weld:
    parent: world
    child: torso::torso
- add_model:
    name: table
    file: package://lfd_models/workcell/table.sdf
- add_weld:
    parent: world
    child: table::table
# The arms stand upright on the shoulder plate, 0.6 m apart, turned by pi about z so
# that their zero configuration points at the table.
- add_model:
    name: left_arm
    file: package://lfd_models/ur10/ur10.urdf
- add_model:
    name: left_gripper
    file: package://lfd_models/suction_gripper/suction_gripper.sdf
- add_frame:
    name: left_arm_mount
    X_PF:
      base_frame: torso::torso
      translation: [0.10, 0.30, 1.00]
      rotation: !Rpy { deg: [0.0, 0.0, 180.0] }
- add_weld:
    parent: left_arm_mount
    child: left_arm::base_link
- add_weld:
    parent: left_arm::tool0
    child: left_gripper::gripper_body
- add_model:
    name: right_arm
    file: package://lfd_models/ur10/ur10.urdf
- add_model:
    name: right_gripper
    file: package://lfd_models/suction_gripper/suction_gripper.sdf
- add_frame:
    name: right_arm_mount
    X_PF:
      base_frame: torso::torso
      translation: [0.10, -0.30, 1.00]
      rotation: !Rpy { deg: [0.0, 0.0, 180.0] }
- add_weld:
    parent: right_arm_mount
    child: right_arm::base_link
- add_weld:
    parent: right_arm::tool0
    child: right_gripper::gripper_body
# The Kinect on the head, 1.8 m up, looking down at the table (139.6 deg about x of
# the camera convention); its colour camera sits 5.2 cm beside the depth camera.
- add_frame:
    name: camera_optical
    X_PF:
      base_frame: torso::torso
      translation: [-0.05, 0.0, 1.80]
      rotation: !Rpy { deg: [-139.63546346428382, 0.0, -90.0] }
- add_frame:
    name: color_optical
    X_PF:
      base_frame: camera_optical
      translation: [0.052, 0.0, 0.0]
