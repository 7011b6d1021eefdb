# The bracket-and-block product in a changed layout (as changed.yaml changes the
# default scene): every part moved and turned; see default.yaml for every key.
models:
  assembly: package://lfd_models/assembly/bracket_block.yaml
parts:
  base_part: {xy: [0.84, 0.03], yaw_deg: 12}
  cylinder: {xy: [0.58, 0.33], yaw_deg: 0}
  bracket: {xy: [0.66, -0.43], yaw_deg: 50}
  block: {xy: [0.98, 0.36], yaw_deg: 25}
seed: 1
