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

# Boxes that are no part of the assembly (a tool left on the table):
#   - {name: toolbox, xy: [0.8, 0.3], yaw_deg: 10, size: [0.25, 0.1, 0.12]}
# `size` is [length x, width y, height z] in metres.
obstacles: []

# The Kinect-like RGB-D camera on the robot's head.
camera:
  enabled: true
  width: 512        # px
  height: 424       # px
  focal_px: 365     # fx = fy; about 70 x 60 degrees field of view
  near_m: 0.5       # depth range
  far_m: 4.5
  noise: true       # depth noise growing with distance, unreliable edge pixels; colour noise
  color_width: 1920   # px, the Kinect's colour camera, 5.2 cm beside the depth camera
  color_height: 1080  # px
  color_focal_px: 1066  # about 84 x 54 degrees

time_step: 0.003    # s, of the discrete (SAP) plant
seed: 0             # seeds every random choice (sensor noise, ...)
