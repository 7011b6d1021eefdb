# The changed scene (changed.yaml) with the two identical side parts in each other's
# places: the camera perceives the body right_side_part as left_side_part and the body
# left_side_part as right_side_part. Each is carried to, fastened at and measured
# against the goal of the part it was perceived as. Same keys as default.yaml.
parts:
  base_part: {xy: [0.84, 0.03], yaw_deg: 12}
  top_part: {xy: [0.58, 0.33], yaw_deg: -20}
  black_part: {xy: [0.66, -0.43], yaw_deg: 25}
  left_side_part: {xy: [0.92, -0.35], yaw_deg: -15}
  right_side_part: {xy: [0.98, 0.36], yaw_deg: 30}

obstacles:
  - {name: tool_case, xy: [0.70, -0.20], yaw_deg: 40, size: [0.16, 0.06, 0.05]}

seed: 1
