# A sensor mount: a second product, unlike the gripper where it matters. Its base plate
# and most parts are longer along y than along x; the cover goes on the spacer, which an
# earlier subtask places, so the task allows only the orders with the spacer first; the
# left arm does two subtasks in a row; the sensor is a cylinder given as a mesh. Same
# format as assembly.yaml: a box part has its frame at the box centre, size [x, y, z] in
# metres; a mesh part's frame is its bounding box's centre; mass in kg, RGBA colour.
base: mount_plate
parts:
  mount_plate:
    size: [0.10, 0.22, 0.025]
    mass: 1.2
    color: [0.55, 0.6, 0.5, 1.0]
  spacer:
    size: [0.07, 0.12, 0.02]
    mass: 0.2
    color: [0.9, 0.55, 0.1, 1.0]
  cover:
    size: [0.05, 0.08, 0.015]
    mass: 0.15
    color: [0.15, 0.3, 0.75, 1.0]
  sensor:
    mesh: meshes/cylinder.obj     # 0.07 m across, 0.05 m tall: round, any yaw fits
    mass: 0.4
    color: [0.1, 0.1, 0.1, 1.0]
  bracket:
    size: [0.06, 0.10, 0.03]
    mass: 0.3
    color: [0.8, 0.15, 0.2, 1.0]
# The assembled mount, relative to the plate's frame (xyz in metres, yaw in degrees):
# the spacer lies on the plate, the cover on the spacer; the sensor stands on the table
# against the plate's +x side, the bracket against its -x side, 2 mm gaps to fasten;
# the gripper's flange (90 mm across) clears the stack by 12 mm as it sets them down;
# the spacer is 20 mm wider than the cover, which a cup a few millimetres off would
# otherwise set down hanging over its edge, tilted.
goal:
  spacer: {xyz: [0.0, 0.0, 0.0225], yaw_deg: 0.0}
  cover: {xyz: [0.0, 0.0, 0.04], yaw_deg: 0.0}
  sensor: {xyz: [0.087, 0.0, 0.0125], yaw_deg: 0.0}
  bracket: {xyz: [-0.082, 0.0, 0.0025], yaw_deg: 0.0}
demonstrated_sequence:
  - {part: spacer, arm: left}
  - {part: cover, arm: left}
  - {part: sensor, arm: right}
  - {part: bracket, arm: right}
