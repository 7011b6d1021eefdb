# A toolbox 30 cm high between the camera and the right arm's way (the parts as in
# changed.yaml): the right arm passes behind it, where the camera cannot see. The plan
# is verified clear of everything perceived and names that space; the collaborator,
# who sees the cell, confirms it clear before it runs (lfd execute --hidden-space-clear).
parts:
  base_part: {xy: [0.84, 0.03], yaw_deg: 12}
  top_part: {xy: [0.58, 0.33], yaw_deg: -20}
  black_part: {xy: [0.66, -0.43], yaw_deg: 25}
  left_side_part: {xy: [0.98, 0.36], yaw_deg: 30}
  right_side_part: {xy: [0.92, -0.35], yaw_deg: -15}

obstacles:
  - {name: toolbox, xy: [0.80, -0.20], yaw_deg: 10, size: [0.10, 0.08, 0.30]}

seed: 1
