# The two pegs' demonstration scene (the catalogue: models/assembly/two_pegs.yaml).
# Same keys as models/scenarios/default.yaml; left out keys take its defaults.
models:
  assembly: package://lfd_models/assembly/two_pegs.yaml
parts:
  plate: {xy: [0.80, 0.00], yaw_deg: 0}
  peg_a: {xy: [0.95, 0.40], yaw_deg: 0}
  peg_b: {xy: [0.95, -0.40], yaw_deg: 0}
seed: 0
