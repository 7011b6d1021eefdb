# The sensor mount's changed scene: every part moved by 3-7 cm and turned by up to 35
# degrees, and a tool left in the left arm's way.
models:
  assembly: package://lfd_models/assembly/sensor_mount.yaml
parts:
  mount_plate: {xy: [0.83, -0.03], yaw_deg: -10}
  spacer: {xy: [0.58, 0.40], yaw_deg: 25}
  cover: {xy: [0.99, 0.34], yaw_deg: -35}
  sensor: {xy: [0.66, -0.42], yaw_deg: 15}
  bracket: {xy: [0.91, -0.35], yaw_deg: 20}
obstacles:
  - {name: wrench, xy: [0.72, 0.22], yaw_deg: -30, size: [0.18, 0.04, 0.02]}
seed: 1
