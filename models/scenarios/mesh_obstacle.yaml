# The demonstration scene with a cordless drill left standing between the black part and
# the base part, across the black part's carry: an obstacle given as a mesh
# (models/obstacles/drill.obj, 0.20 x 0.06 x 0.16 m). See default.yaml for every key.
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  top_part: {xy: [0.62, 0.38], yaw_deg: 0}
  black_part: {xy: [0.62, -0.38], yaw_deg: 0}
  left_side_part: {xy: [0.95, 0.40], yaw_deg: 0}
  right_side_part: {xy: [0.95, -0.40], yaw_deg: 0}

obstacles:
  - {name: drill, xy: [0.70, -0.19], yaw_deg: -30, mesh: package://lfd_models/obstacles/drill.obj}
