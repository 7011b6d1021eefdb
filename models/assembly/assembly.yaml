# The gripper assembly of the paper (Fig. 2a), with our dimensions: the paper gives
# none but the black part's mass (1 kg). Every part is a box with its frame at the box
# centre; size is [length along x, width along y, height along z] in metres, mass in
# kg, color RGBA in [0, 1]. The left and right side parts are identical on purpose:
# only their pose tells them apart.
#
# A part may be given by a mesh instead of a size (see mesh_parts.yaml):
#   bracket:
#     mesh: meshes/l_bracket.obj   # relative to this file, or package://lfd_models/...
#     mass: 0.3
#     color: [0.9, 0.7, 0.1, 1.0]
# The mesh is an OBJ or STL file in metres: one closed (watertight) body, faces facing
# out, 5 mm to 1 m on every side; anything else is refused, naming the fix. Its frame
# is the centre of its bounding box (the file's own origin does not matter), z up, and
# it rests on the table as it lies in the file. Mass properties are the mesh's, at
# uniform density; it collides as its convex hull; the suction cup seals only on a flat
# upward face that the whole 40 mm cup fits on (a part without one is refused).
base: base_part
parts:
  base_part:
    size: [0.20, 0.08, 0.04]
    mass: 1.5
    color: [0.62, 0.64, 0.68, 1.0]
  top_part:
    size: [0.12, 0.06, 0.02]
    mass: 0.35
    color: [0.85, 0.2, 0.15, 1.0]
  black_part:
    size: [0.08, 0.08, 0.05]
    mass: 1.0
    color: [0.05, 0.05, 0.05, 1.0]
  left_side_part:
    size: [0.05, 0.04, 0.06]
    mass: 0.25
    color: [0.2, 0.5, 0.85, 1.0]
  right_side_part:
    size: [0.05, 0.04, 0.06]
    mass: 0.25
    color: [0.2, 0.5, 0.85, 1.0]
# The assembled gripper: each part's pose relative to the base part's frame, xyz in
# metres, yaw in degrees. The top part lies on the base; the black part stands on the
# table against the base's +x end; the side parts stand on the table along the base's
# long sides. Parts beside the base keep a 2 mm gap for the human to fasten them.
goal:
  top_part: {xyz: [0.0, 0.0, 0.03], yaw_deg: 0.0}
  black_part: {xyz: [0.142, 0.0, 0.005], yaw_deg: 0.0}
  left_side_part: {xyz: [0.0, 0.062, 0.01], yaw_deg: 0.0}
  right_side_part: {xyz: [0.0, -0.062, 0.01], yaw_deg: 0.0}
# The demonstrated task: which arm moves which part, in this order.
demonstrated_sequence:
  - {part: top_part, arm: left}
  - {part: black_part, arm: right}
  - {part: left_side_part, arm: left}
  - {part: right_side_part, arm: right}
