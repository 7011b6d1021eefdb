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
    file: package://lfd_models/workcell/torso.urdf
- add_weld:
    parent: world
    child: torso::torso
- add_model:
    name: table
    file: package://lfd_models/workcell/table.urdf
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
    file: package://lfd_models/suction_gripper/suction_gripper.urdf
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
    file: package://lfd_models/suction_gripper/suction_gripper.urdf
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
# Pairs that cannot meet, as a URDF/SRDF user expects them left out of collision checks
# (Drake already leaves out links joined by a joint): their distance depends on one or
# two joints only and, over 20,000 random configurations of an arm, never fell below
# the figure given. Checked, they only hid the clearance to the world (the forearm and
# wrist 2 capsules sit 4.9 mm apart in every configuration).
- add_collision_filter_group:  # wrist 1 / wrist 3 20.7 mm, wrist 1 / gripper 20.7 mm, wrist 2 / gripper 42.2 mm
    name: left_wrist
    members: [left_arm::wrist_1_link, left_arm::wrist_2_link, left_arm::wrist_3_link, left_gripper::gripper_body]
    ignored_collision_filter_groups: [left_wrist]
- add_collision_filter_group:  # 4.9 mm (only the wrist 1 joint between them)
    name: left_forearm_wrist_2
    members: [left_arm::forearm_link, left_arm::wrist_2_link]
    ignored_collision_filter_groups: [left_forearm_wrist_2]
- add_collision_filter_group:  # 11.0 mm (only the shoulder joints between them)
    name: left_base_upper_arm
    members: [left_arm::base_link, left_arm::upper_arm_link]
    ignored_collision_filter_groups: [left_base_upper_arm]
- add_collision_filter_group:  # shoulder / torso 50.9 mm, shoulder / table 259 mm (the shoulder only pans)
    name: left_shoulder_on_torso
    members: [torso::torso, table::table, left_arm::shoulder_link]
    ignored_collision_filter_groups: [left_shoulder_on_torso]
- add_collision_filter_group:  # wrist 1 / wrist 3 20.7 mm, wrist 1 / gripper 20.7 mm, wrist 2 / gripper 42.2 mm
    name: right_wrist
    members: [right_arm::wrist_1_link, right_arm::wrist_2_link, right_arm::wrist_3_link, right_gripper::gripper_body]
    ignored_collision_filter_groups: [right_wrist]
- add_collision_filter_group:  # 4.9 mm (only the wrist 1 joint between them)
    name: right_forearm_wrist_2
    members: [right_arm::forearm_link, right_arm::wrist_2_link]
    ignored_collision_filter_groups: [right_forearm_wrist_2]
- add_collision_filter_group:  # 11.0 mm (only the shoulder joints between them)
    name: right_base_upper_arm
    members: [right_arm::base_link, right_arm::upper_arm_link]
    ignored_collision_filter_groups: [right_base_upper_arm]
- add_collision_filter_group:  # shoulder / torso 50.9 mm, shoulder / table 259 mm (the shoulder only pans)
    name: right_shoulder_on_torso
    members: [torso::torso, table::table, right_arm::shoulder_link]
    ignored_collision_filter_groups: [right_shoulder_on_torso]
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
