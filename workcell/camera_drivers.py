"""The topic and frame names RGB-D camera drivers for ROS 2 publish by default
(``--driver``, docs/real_camera.md): each driver's :class:`CameraTopics` and
:class:`CameraFrames`, the UR driver's joint states beside them.

- ``azure_kinect``: the Azure Kinect ROS driver (``/depth/image_raw``, ``/rgb/image_raw``).
- ``realsense2_camera``: Intel's RealSense wrapper (4.54 on, camera ``camera`` in
  namespace ``camera``): ``/camera/camera/depth/image_rect_raw``,
  ``/camera/camera/color/image_raw``; its depth aligned to colour,
  ``/camera/camera/aligned_depth_to_color/image_raw``, is given with the topic options.
- ``orbbec``: OrbbecSDK_ROS2 (``/camera/depth/image_raw``, ``/camera/color/image_raw``).
- ``iai_kinect2``: kinect2_bridge's quarter-HD images, the depth registered to the colour
  camera (``/kinect2/qhd/image_depth_rect``, ``/kinect2/qhd/image_color_rect``) with
  one CameraInfo for both (``/kinect2/qhd/camera_info``) in one optical frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from workcell.ros2_images import CameraFrames, CameraTopics

__all__ = ["CameraDriver", "DRIVERS", "DEFAULT_DRIVER"]


@dataclass(frozen=True)
class CameraDriver:
    """A camera driver's default names: its topics and its images' optical frames."""

    topics: CameraTopics
    frames: CameraFrames

    @property
    def registered(self) -> bool:
        """Whether the driver publishes depth registered to the colour camera (one
        CameraInfo, one optical frame for both images)."""
        return self.topics.depth_info == self.topics.color_info or self.frames.depth == self.frames.color


def _topics(depth: str, depth_info: str, color: str, color_info: str) -> CameraTopics:
    return CameraTopics(depth=depth, depth_info=depth_info, color=color, color_info=color_info)


DRIVERS = {
    "azure_kinect": CameraDriver(CameraTopics(), CameraFrames()),
    "realsense2_camera": CameraDriver(
        _topics("/camera/camera/depth/image_rect_raw", "/camera/camera/depth/camera_info",
                "/camera/camera/color/image_raw", "/camera/camera/color/camera_info"),
        CameraFrames(depth="camera_depth_optical_frame", color="camera_color_optical_frame")),
    "orbbec": CameraDriver(
        _topics("/camera/depth/image_raw", "/camera/depth/camera_info", "/camera/color/image_raw",
                "/camera/color/camera_info"),
        CameraFrames(depth="camera_depth_optical_frame", color="camera_color_optical_frame")),
    "iai_kinect2": CameraDriver(
        _topics("/kinect2/qhd/image_depth_rect", "/kinect2/qhd/camera_info", "/kinect2/qhd/image_color_rect",
                "/kinect2/qhd/camera_info"),
        CameraFrames(depth="kinect2_rgb_optical_frame", color="kinect2_rgb_optical_frame")),
}
DEFAULT_DRIVER = "azure_kinect"
