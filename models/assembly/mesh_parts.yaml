# A small product with parts given as meshes (see assembly.yaml for the format): a
# cylinder that stands on a base plate and an L-bracket that lies on the table against
# the plate's +x end, 2 mm from it. The meshes are written by meshes/make_meshes.py.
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
goal:
  cylinder: {xyz: [-0.05, 0.0, 0.045], yaw_deg: 0.0}
  bracket: {xyz: [0.152, 0.0, -0.005], yaw_deg: 0.0}
demonstrated_sequence:
  - {part: cylinder, arm: left}
  - {part: bracket, arm: right}
