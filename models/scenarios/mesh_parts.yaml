# The mesh-parts product (models/assembly/mesh_parts.yaml) laid out as the default scene
# lays out the gripper's parts; see default.yaml for every key.
models:
  assembly: package://lfd_models/assembly/mesh_parts.yaml
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  cylinder: {xy: [0.62, 0.38], yaw_deg: 0}
  bracket: {xy: [0.62, -0.38], yaw_deg: 30}
