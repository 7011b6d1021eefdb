# Two identical pegs stand beside a plate: the same size and colour, so the camera tells
# them apart only by where they lie. Their goals are not each other's twins by the
# plate's half-turn (peg_a's twin lies 10 cm from peg_b's goal): a peg fastened by
# its simulator body's name rather than by the identity it was perceived as would miss.
# Sizes in metres, yaw in degrees, as in assembly.yaml.
base: plate
parts:
  plate:
    size: [0.20, 0.08, 0.04]
    mass: 1.5
    color: [0.62, 0.64, 0.68, 1.0]
  peg_a:
    size: [0.05, 0.04, 0.06]
    mass: 0.25
    color: [0.2, 0.5, 0.85, 1.0]
  peg_b:
    size: [0.05, 0.04, 0.06]
    mass: 0.25
    color: [0.2, 0.5, 0.85, 1.0]
goal:
  peg_a: {xyz: [0.05, 0.062, 0.01], yaw_deg: 0.0}
  peg_b: {xyz: [0.05, -0.062, 0.01], yaw_deg: 0.0}
demonstrated_sequence:
  - {part: peg_a, arm: left}
  - {part: peg_b, arm: right}
