# The default scenario: the scene of the demonstrations (the paper's Fig. 2b).
# Units are metres and degrees. Every key but `parts` may be left out; the values
# below are the defaults where one exists.

# Model files, as package://lfd_models/... URLs or file paths: the cell (Drake model
# directives: torso, table, both UR10s and their grippers, where they and the head
# camera are mounted) and the product's catalogue.
models:
  directives: package://lfd_models/cell/dual_ur10.dmd.yaml      # the cell
  assembly: package://lfd_models/assembly/assembly.yaml         # parts, goal, task order
  # gripper: double_cup   # both arms' gripper by name (workcell/grippers): suction_cup (one
  #                       # 40 mm cup) or double_cup (two 20 mm cups); left out: the cell's own

# Where each part lies on the table: `xy` of its centre (m), `yaw_deg` about the
# table normal, optional `z` of its centre (m; left out: resting on the table).
# A part may be left out (it is then missing from the scene).
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  top_part: {xy: [0.62, 0.38], yaw_deg: 0}
  black_part: {xy: [0.62, -0.38], yaw_deg: 0}
  left_side_part: {xy: [0.95, 0.40], yaw_deg: 0}
  right_side_part: {xy: [0.95, -0.40], yaw_deg: 0}

# What is no part of the assembly (a tool left on the table), each of one shape: a box
# (`size`) or a mesh (`mesh`), never both:
#   - {name: toolbox, xy: [0.8, 0.3], yaw_deg: 10, size: [0.25, 0.1, 0.12]}
#   - {name: drill, xy: [0.70, -0.19], yaw_deg: -30, mesh: package://lfd_models/obstacles/drill.obj}
# `size` is [length x, width y, height z] in metres (5 mm to 1.5 m a side). `mesh` is an
# OBJ or STL file in metres (5 mm to 1 m a side, closed), a name inside this file's folder
# or a package://lfd_models/ URL; `xy` and `z` place the centre of its bounding box.
# lfd believes an obstacle to be its upright bounding box (what the camera measures).
obstacles: []

# The RGB-D camera on the robot's head. `profile` says which camera it is and gives the
# defaults of the keys below it (each can still be given): kinect_v2 (default; the values
# below are its own), a Kinect for Xbox One: time-of-flight depth, noise 1.5 mm x z^2,
# unreliable edge pixels; or realsense_d435, a RealSense D435-like stereo camera: depth
# 848 x 480 at 440 px (88 x 57 degrees), colour 1280 x 720 at 920 px (70 x 43 degrees)
# through a lens with plumb_bob distortion, stereo noise z^2 x 0.08 px / (f x 50 mm),
# unreliable edge pixels and a shadow band left of each depth step (realsense_d435.yaml;
# workcell/camera_profiles.py).
camera:
  enabled: true
  profile: kinect_v2
  width: 512        # px
  height: 424       # px
  focal_px: 365     # fx = fy; about 70 x 60 degrees field of view
  near_m: 0.5       # depth range
  far_m: 4.5
  noise: true       # depth noise growing with distance, unreliable edge pixels; colour noise
  color_width: 1920   # px, the Kinect's colour camera, 5.2 cm beside the depth camera
  color_height: 1080  # px
  color_focal_px: 1066  # about 84 x 54 degrees
  # color_offset_m: [x, y, z] m, the colour camera in the depth camera's optical frame (the
  # profile's: realsense_d435 [-0.015, 0, 0]), or directives: where the cell's directives
  # put color_optical (kinect_v2's, 5.2 cm beside the depth camera). A cell whose camera
  # was measured elsewhere gives it here.

time_step: 0.003    # s, of the discrete (SAP) plant
seed: 0             # seeds every random choice (sensor noise, ...)
