"""The head camera's profiles: which RGB-D camera the simulator models (scenario key
``camera: {profile: ...}``).

- ``kinect_v2``: the Kinect for Xbox One (time of flight): depth 512 x 424 at 365 px
  (70 x 60 degrees), its colour camera 1920 x 1080 at 1066 px (84 x 54 degrees), a
  pinhole; depth noise ``1.5 mm * z**2`` and unreliable edge pixels
  (:func:`workcell.camera.add_depth_noise`); the simulator also renders a colour image
  from the depth camera's place, registered to the depth.
- ``realsense_d435``: an Intel RealSense D435-like active stereo camera: depth 848 x 480
  at 440 px (88 x 57 degrees), colour 1280 x 720 at 920 px (70 x 43 degrees) through a
  lens with Brown-Conrady distortion (``plumb_bob``) that the simulator applies and the
  CameraInfo states; depth noise from the 0.08 px disparity over a 50 mm baseline, edge
  pixels matched across the step and the second imager's shadow beside each depth step
  (:mod:`workcell.stereo_depth`). Its colour camera sits 15 mm from the depth camera, on
  the side away from the second imager (a D435's factory extrinsics), not where the
  cell's directives put ``color_optical``. Its depth has no colour of its own: the colour
  registered to it is the colour camera's, each depth pixel's point projected through
  the colour lens into the distorted image (:func:`workcell.camera.registered_color`, as a
  driver's ``align_depth`` does).

The colour camera's place: a profile with ``color_offset_m`` puts it there in the depth
camera's optical frame (the camera's own extrinsics: the simulator's ``color_optical``
frame is moved there, so the colour sensor, :func:`workcell.camera.camera_models` and a
recorded bag's ``/tf_static`` all follow); without one it is where the cell's directives
put ``color_optical`` (the Kinect-like camera's 52 mm). A cell whose camera was measured
otherwise says so in its scenario: ``camera: {color_offset_m: [x, y, z]}``, or
``directives`` for its directives' ``color_optical``.

A profile gives the defaults of every camera key; the scenario's own keys (``width``,
``focal_px``, ...) still override them.
"""

from __future__ import annotations

from dataclasses import dataclass

from workcell.camera import DepthNoiseParams
from workcell.lens import LensDistortion
from workcell.stereo_depth import StereoDepthNoise

__all__ = ["CameraProfile", "PROFILES", "DEFAULT_PROFILE", "KINECT_V2", "REALSENSE_D435"]


@dataclass(frozen=True, kw_only=True)
class CameraProfile:
    """One RGB-D camera's sensors, noise and lens.

    Attributes
    ----------
    name : str
        The scenario's ``camera.profile``.
    width, height, focal_px : int, int, float
        The depth image (px; fx = fy).
    near_m, far_m : float
        The depth range (m): 0 nearer, +inf farther.
    color_width, color_height, color_focal_px : int, int, float
        The colour camera's image (px; fx = fy).
    color_distortion : LensDistortion or None
        The colour camera's lens (None: a pinhole).
    stereo_baseline_m : float or None
        An active stereo camera's baseline (m), the second imager at +x of the depth
        camera; None: time of flight (:class:`workcell.camera.DepthNoiseParams`).
    subpixel_sigma_px : float
        A stereo camera's disparity noise (px).
    renders_registered_color : bool
        The depth camera has a colour image of its own place (the Kinect-like simulator's
        registered image); else it is the colour camera's reprojected through the depth.
    color_offset_m : tuple of 3 float or None
        The colour camera's origin in the depth camera's optical frame (m; x right, y
        down, z along the view; both cameras look the same way): a fact of the camera,
        which wins over the directives' ``color_optical``. None: the directives'
        ``color_optical``.
    """

    name: str
    width: int
    height: int
    focal_px: float
    near_m: float
    far_m: float
    color_width: int
    color_height: int
    color_focal_px: float
    color_distortion: LensDistortion | None = None
    stereo_baseline_m: float | None = None
    subpixel_sigma_px: float = 0.0
    renders_registered_color: bool = True
    color_offset_m: tuple[float, float, float] | None = None

    def depth_noise(self, focal_px: float) -> DepthNoiseParams | StereoDepthNoise:
        """The noise model of this camera's depth image at focal length ``focal_px``."""
        if self.stereo_baseline_m is None:
            return DepthNoiseParams()
        return StereoDepthNoise(focal_px=focal_px, baseline_m=self.stereo_baseline_m,
                                subpixel_sigma_px=self.subpixel_sigma_px)


KINECT_V2 = CameraProfile(name="kinect_v2", width=512, height=424, focal_px=365.0, near_m=0.5, far_m=4.5,
                          color_width=1920, color_height=1080, color_focal_px=1066.0)

# A D435's depth at 848 x 480 sees 87 x 58 degrees (Intel's datasheet: 87 +- 3 by 58 +- 1),
# its colour at 1280 x 720 69 x 42; both square pixels. Its minimum depth at 848 x 480 is
# about 0.28 m; past 4.5 m a frame's depth error passes 7 cm (this profile reports +inf).
# The colour lens: a small barrel distortion, about 11 px at the image's corners, of the
# size a D435's factory calibration states.
# The colour camera: librealsense's depth-to-colour extrinsic translates a point by about
# +14.7 mm along x, so the colour origin lies about 15 mm along -x of the depth optical
# frame, away from the second imager (+x in workcell.stereo_depth).
REALSENSE_D435 = CameraProfile(
    name="realsense_d435", width=848, height=480, focal_px=440.0, near_m=0.28, far_m=4.5,
    color_width=1280, color_height=720, color_focal_px=920.0,
    color_distortion=LensDistortion("plumb_bob", (-0.055, 0.065, 0.0006, -0.0004, -0.021)),
    stereo_baseline_m=0.050, subpixel_sigma_px=0.08, renders_registered_color=False,
    color_offset_m=(-0.015, 0.0, 0.0))

PROFILES = {profile.name: profile for profile in (KINECT_V2, REALSENSE_D435)}
DEFAULT_PROFILE = KINECT_V2
