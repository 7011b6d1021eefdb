# The mesh-parts product (mesh_parts.yaml) with a block that stands in the L-bracket's
# notch: a cylinder on the base plate, the L-bracket on the table against the plate's +x
# end (2 mm from it), and a 40 x 25 x 40 mm block in the bracket's notch, 3 mm from
# either arm. The block lies inside the bracket's bounding box: only the outlines say
# it fits (docs/cell.md). It stands 10 mm above the bracket, so that the cup on it
# clears the bracket's arms.
base: base_part
parts:
  base_part:
    size: [0.20, 0.08, 0.04]
    mass: 1.5
    color: [0.62, 0.64, 0.68, 1.0]
  cylinder:
    mesh: meshes/cylinder.obj     # 0.07 m across, 0.05 m tall
    mass: 0.3
    color: [0.15, 0.55, 0.3, 1.0]
  bracket:
    mesh: meshes/l_bracket.obj    # 0.10 x 0.08 m, 0.03 m thick, notch at +x +y
    mass: 0.3
    color: [0.9, 0.7, 0.1, 1.0]
  block:
    size: [0.04, 0.025, 0.04]
    mass: 0.1
    color: [0.2, 0.35, 0.8, 1.0]
goal:
  cylinder: {xyz: [-0.05, 0.0, 0.045], yaw_deg: 0.0}
  bracket: {xyz: [0.152, 0.0, -0.005], yaw_deg: 0.0}
  # In the bracket's frame (0.018, 0.0205): the notch spans x -0.005 to 0.05, y 0.005 to 0.04.
  block: {xyz: [0.170, 0.0205, 0.0], yaw_deg: 0.0}
demonstrated_sequence:
  - {part: cylinder, arm: left}
  - {part: bracket, arm: right}
  - {part: block, arm: left}
