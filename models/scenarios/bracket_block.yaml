# The demonstrations' scene of the bracket-and-block product
# (models/assembly/bracket_block.yaml), laid out as mesh_parts.yaml; see default.yaml
# for every key.
models:
  assembly: package://lfd_models/assembly/bracket_block.yaml
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  cylinder: {xy: [0.62, 0.38], yaw_deg: 0}
  bracket: {xy: [0.62, -0.38], yaw_deg: 30}
  block: {xy: [0.95, 0.40], yaw_deg: 0}
