# The two pegs' working scene: each peg lies where the other was demonstrated, so the
# camera perceives the body peg_a as peg_b and the body peg_b as peg_a. Each is carried
# to, fastened at and measured against the goal of the identity it was perceived as.
models:
  assembly: package://lfd_models/assembly/two_pegs.yaml
parts:
  plate: {xy: [0.84, 0.03], yaw_deg: 12}
  peg_a: {xy: [0.92, -0.35], yaw_deg: -15}
  peg_b: {xy: [0.98, 0.36], yaw_deg: 30}
seed: 1
