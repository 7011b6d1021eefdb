# The demonstration scene (default.yaml) seen by a RealSense D435-like stereo camera
# instead of the Kinect-like one: depth 848 x 480, colour 1280 x 720 through its lens
# (docs/cell.md). `lfd evaluate --scenario` of this file randomises it with this camera.
# Same keys as default.yaml.
parts:
  base_part: {xy: [0.80, 0.00], yaw_deg: 0}
  top_part: {xy: [0.62, 0.38], yaw_deg: 0}
  black_part: {xy: [0.62, -0.38], yaw_deg: 0}
  left_side_part: {xy: [0.95, 0.40], yaw_deg: 0}
  right_side_part: {xy: [0.95, -0.40], yaw_deg: 0}

camera:
  profile: realsense_d435

seed: 0
