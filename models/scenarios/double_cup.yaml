# The changed scene (changed.yaml) with both arms carrying the double-cup gripper (two
# 20 mm cups 28 mm apart, workcell/grippers/double_cup.py) instead of the round 40 mm
# cup. The demos are the round cup's: both grippers put the TCP at the cup faces, 12 cm
# from the flange, so the learned paths hold for either.
models:
  gripper: double_cup

parts:
  base_part: {xy: [0.84, 0.03], yaw_deg: 12}
  top_part: {xy: [0.58, 0.33], yaw_deg: -20}
  black_part: {xy: [0.66, -0.43], yaw_deg: 25}
  left_side_part: {xy: [0.98, 0.36], yaw_deg: 30}
  right_side_part: {xy: [0.92, -0.35], yaw_deg: -15}

obstacles:
  - {name: tool_case, xy: [0.70, -0.20], yaw_deg: 40, size: [0.16, 0.06, 0.05]}

seed: 1
