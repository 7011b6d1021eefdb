# The changed scene of `lfd run` (the paper's Fig. 2c situation): the parts of the
# demonstration scene (default.yaml) moved by 3-7 cm and turned by up to 30 degrees,
# and a tool case left on the table in the right arm's way. Same keys as default.yaml.
parts:
  base_part: {xy: [0.84, 0.03], yaw_deg: 12}
  top_part: {xy: [0.58, 0.33], yaw_deg: -20}
  black_part: {xy: [0.66, -0.43], yaw_deg: 25}
  left_side_part: {xy: [0.98, 0.36], yaw_deg: 30}
  right_side_part: {xy: [0.92, -0.35], yaw_deg: -15}

obstacles:
  - {name: tool_case, xy: [0.70, -0.20], yaw_deg: 40, size: [0.16, 0.06, 0.05]}

seed: 1
