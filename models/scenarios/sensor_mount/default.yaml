# The sensor mount's demonstration scene (the catalogue: models/assembly/sensor_mount.yaml).
# Same keys as models/scenarios/default.yaml; left out keys take its defaults.
models:
  assembly: package://lfd_models/assembly/sensor_mount.yaml
parts:
  mount_plate: {xy: [0.80, 0.00], yaw_deg: 0}
  spacer: {xy: [0.62, 0.36], yaw_deg: 0}
  cover: {xy: [0.95, 0.38], yaw_deg: 0}
  sensor: {xy: [0.62, -0.38], yaw_deg: 0}
  bracket: {xy: [0.95, -0.38], yaw_deg: 0}
obstacles: []
seed: 0
