"""The head RGB-D camera: Drake's RgbdSensor (VTK renderer) plus a depth-noise model.

Which camera (its sizes, noise and lens) is the scenario's profile
(:mod:`workcell.camera_profiles`); this module has the Kinect-like one's noise, the
sensors and the capture every profile shares. A stereo profile's noise is
:mod:`workcell.stereo_depth`'s, a lens's distortion :mod:`workcell.lens`'s: the colour
camera's image is distorted in the simulator and undistorted in :func:`capture`, so
perception always sees a pinhole. Which library does what: the undistortion is OpenCV's
(``initUndistortRectifyMap`` and ``remap``, in :mod:`workcell.lens`); the registration
of the colour to the depth image is OpenCV's too (``projectPoints`` through the colour
lens, ``remap``: :func:`registered_color`); rendering and the noise are Drake's and ours.

Noise model (Kinect for Xbox One, time of flight): Gaussian depth noise with standard
deviation ``sigma(z) = noise_at_1m * z**2`` (1.5 mm at 1 m, 6 mm at 2 m), and unreliable
edge pixels: where the depth jumps by more than ``edge_jump`` between neighbours, a pixel
is either dropped (reported 0, as the sensor does) or becomes a "flying pixel" somewhere
between the two surfaces. Out of range follows Drake: 0 too near, +inf too far. The colour
image gets Gaussian noise of ``color_noise`` levels (of 255) per channel. The noise of each
frame is drawn from a generator seeded by the scenario seed and the frame time, so a
simulation replays bit for bit.

Camera geometry: a camera is a pinhole (:class:`CameraModel`, Drake's convention: pixel
(row, col) has its centre at (col + 0.5, row + 0.5)) at a known pose; :func:`project`
takes world points into its image, :func:`image_rays` and :func:`pixel_rays` take image
points and pixels back to world rays.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    RenderCameraCore,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U

from workcell.lens import LensDistortion, camera_matrix, undistorted

__all__ = ["CameraModel", "project", "image_rays", "pixel_rays",
           "DepthNoiseParams", "DepthNoise", "ColorNoise", "make_cameras", "make_color_camera",
           "RENDERER_NAME", "Frame",
           "capture", "camera_models", "registered_color", "DepthNoiseModel", "depth_frames", "frame_times",
           "median_depth", "add_depth_noise", "add_color_noise",
           "FRAME_RATE_HZ", "DEFAULT_FRAMES"]

# Depth frames the online phase filters (median): 9 at 30 Hz is 0.3 s of a still scene.
# Over randomised scenes, 5 frames left a small side part's yaw up to 2.5 degrees off,
# 9 up to about 1.5 (a 4 x 5 cm top face is nearly square: its yaw is the hardest).
DEFAULT_FRAMES = 9

RENDERER_NAME = "vtk"
# A depth pixel whose point is off the colour image samples here: far outside it, so
# cv2.remap's bilinear neighbours are all its border (black).
_OFF_IMAGE = -16.0
_PROJECT_BLOCK = 8192  # points a cv2.projectPoints call takes


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics (Drake's convention: pixel (u, v) centred at (u + .5, v + .5))
    and the camera pose in the world, a 4x4 matrix."""

    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: np.ndarray  # shape (4, 4)


def project(camera: CameraModel, points_W: np.ndarray) -> np.ndarray:
    """Image coordinates (u, v), shape (n, 2), of world points, shape (n, 3); pixel
    (row, col) has its centre at (col + 0.5, row + 0.5), as in Drake's renderer."""
    X_WC = np.asarray(camera.X_WC)
    p_C = (points_W - X_WC[:3, 3]) @ X_WC[:3, :3]
    return np.stack([camera.fx * p_C[:, 0] / p_C[:, 2] + camera.cx,
                     camera.fy * p_C[:, 1] / p_C[:, 2] + camera.cy], axis=1)


def image_rays(camera: CameraModel, uv: np.ndarray) -> np.ndarray:
    """World directions, shape (..., 3), of the rays through image points ``uv``
    (..., 2) (pixel (row, col) has its centre at (col + 0.5, row + 0.5)), scaled to unit
    camera depth."""
    uv = np.asarray(uv, dtype=float)
    d_C = np.stack([(uv[..., 0] - camera.cx) / camera.fx, (uv[..., 1] - camera.cy) / camera.fy,
                    np.ones(uv.shape[:-1])], axis=-1)
    return d_C @ np.asarray(camera.X_WC)[:3, :3].T


def pixel_rays(camera: CameraModel, rows, cols) -> np.ndarray:
    """World directions, shape (..., 3), of the rays through (sub-)pixels (row, col),
    scaled to unit camera depth.

    Parameters
    ----------
    rows, cols : array_like, broadcastable to one shape (...)
        Pixel coordinates; whole numbers are pixel centres.
    """
    u, v = np.broadcast_arrays(np.asarray(cols) + 0.5, np.asarray(rows) + 0.5)
    return image_rays(camera, np.stack([u, v], axis=-1))


class DepthNoiseModel(Protocol):
    """A camera's noise: what it makes of an exact depth image, and its colour noise."""

    @property
    def color_noise(self) -> float:
        """Levels of 255, standard deviation per colour channel."""
        ...

    def noisy(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The noisy depth image, shape (h, w), float32, of the exact ``depth`` (m)."""
        ...


@dataclass(frozen=True)
class DepthNoiseParams:
    """The Kinect-like (time of flight) noise of :func:`add_depth_noise`."""

    noise_at_1m: float = 0.0015  # m; sigma grows with depth squared
    edge_jump: float = 0.02  # m; a depth step this large marks both sides unreliable
    edge_dropout: float = 0.5  # probability that an edge pixel reads 0 (else it flies)
    color_noise: float = 3.0  # levels of 255, standard deviation per colour channel

    def noisy(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """:func:`add_depth_noise` with these parameters."""
        return add_depth_noise(depth, rng, self)


def make_color_camera(camera_config, margin: int = 0):
    """The render camera of the full-resolution colour camera (its own intrinsics; it
    sits at the ``color_optical`` frame), rendering ``margin`` pixels more on every side
    (for a lens to bend the image: :class:`workcell.lens.Distort`)."""
    width, height, focal = camera_config.color_width, camera_config.color_height, camera_config.color_focal_px
    info = CameraInfo(width=width + 2 * margin, height=height + 2 * margin, focal_x=focal, focal_y=focal,
                      center_x=width / 2 + margin, center_y=height / 2 + margin)
    core = RenderCameraCore(RENDERER_NAME, info, ClippingRange(0.05, 10.0), RigidTransform())
    return ColorRenderCamera(core, show_window=False), DepthRenderCamera(
        core, DepthRange(camera_config.near_m, camera_config.far_m))


def make_cameras(camera_config):
    """Colour and depth render cameras of the scenario's camera settings."""
    info = CameraInfo(
        width=camera_config.width,
        height=camera_config.height,
        focal_x=camera_config.focal_px,
        focal_y=camera_config.focal_px,
        # Drake puts the centre of pixel (u, v) at (u + 0.5, v + 0.5).
        center_x=camera_config.width / 2,
        center_y=camera_config.height / 2,
    )
    core = RenderCameraCore(RENDERER_NAME, info, ClippingRange(0.05, 10.0), RigidTransform())
    color = ColorRenderCamera(core, show_window=False)
    depth = DepthRenderCamera(core, DepthRange(camera_config.near_m, camera_config.far_m))
    return color, depth


@dataclass
class Frame:
    """One picture of the head camera, with what perception needs to use it.

    Attributes
    ----------
    depth : array, shape (h, w)
        Metres along the optical axis (0: no return, inf: too far).
    color : array, shape (h, w, 3), uint8
        The colour registered to the depth image (for pictures): the Kinect-like
        simulator's own, or the colour camera's sampled where each depth pixel's point
        falls in it (:func:`registered_color`).
    camera : CameraModel
        The depth camera's.
    robot_mask : array, shape (h, w), bool
        The robot's own pixels, from its model at its current joints (self-filter).
    color_hd : array, shape (H, W, 3), uint8, optional
        The colour camera's own full-resolution image, undistorted (a pinhole's), and
        ``color_camera`` its model.
    """

    depth: np.ndarray
    color: np.ndarray
    camera: CameraModel
    robot_mask: np.ndarray
    color_hd: np.ndarray | None = None
    color_camera: CameraModel | None = None


FRAME_RATE_HZ = 30.0  # the Kinect's


def capture(station, context, frames: int = 1) -> Frame:
    """Take a picture with the station's head camera at the context's state.

    With ``frames`` > 1 the depth is the per-pixel median of that many consecutive frames
    (at 30 Hz, the scene standing still): temporal filtering as depth pipelines do, which
    divides the noise by about the square root of ``frames`` and removes most flying
    pixels. A pixel missing in half the frames or more stays missing. Each colour image
    is one frame (the registered one is for pictures; perception fits the full-resolution
    one, whose noise the fit averages over its many edge pixels). A colour lens's
    distortion (the profile's) is taken out of the colour camera's image
    (:func:`workcell.lens.undistorted`, OpenCV's undistortion maps); a depth camera
    without a colour image of its own (a stereo camera's) gets the colour camera's raw
    image registered to it through the lens (:func:`registered_color`, OpenCV's
    ``projectPoints`` and ``remap``). The Kinect-like simulator renders its registered
    colour itself.
    """
    diagram = station.diagram
    depth = median_depth(depth_frames(station, context, frames))
    profile = station.scenario.camera.profile
    def color(name):
        return np.array(diagram.GetOutputPort(name).Eval(context).data)[:, :, :3].copy()

    labels = np.array(diagram.GetOutputPort("label_image").Eval(context).data)[:, :, 0]
    plant = station.plant
    robot = [int(i) for h in station.arms.values() for instance in (h.arm, h.gripper)
             for i in plant.GetBodyIndices(instance)]
    robot.append(int(plant.GetFrameByName("camera_optical").body().index()))
    camera, color_camera = camera_models(station, context)
    lens = profile.color_distortion
    raw = color("color_image_hd")
    color_hd = raw if lens is None else undistorted(raw, color_camera, lens)
    registered = color("color_image") if profile.renders_registered_color else \
        registered_color(depth, camera, raw, color_camera, distortion=lens)
    return Frame(depth=depth, color=registered, camera=camera, robot_mask=np.isin(labels, robot),
                 color_hd=color_hd, color_camera=color_camera)


def registered_color(depth: np.ndarray, camera: CameraModel, color: np.ndarray, color_camera: CameraModel, *,
                     distortion: LensDistortion | None = None) -> np.ndarray:
    """The colour image registered to the depth image: each depth pixel's point seen in
    the colour image, as a driver's ``align_depth`` makes it.

    OpenCV does both steps: ``cv2.projectPoints`` takes each depth pixel's point (back-
    projected along its ray, :func:`pixel_rays`) into the colour image through the colour
    camera's K and, when given, its lens's distortion, so a distorted (raw) colour image
    is sampled where the lens put the point: one resampling, not undistortion then a
    second one; ``cv2.remap`` samples the colour image there, bilinearly.

    Parameters
    ----------
    depth : array, shape (h, w)
        Metres along the optical axis (0: no return, inf: too far).
    camera : CameraModel
        The depth camera's intrinsics and pose.
    color : array, shape (H, W, 3), uint8
        The colour camera's image: as its lens bends it when ``distortion`` is given,
        else a pinhole's.
    color_camera : CameraModel
        The colour camera's intrinsics and pose.
    distortion : LensDistortion, optional
        The colour lens's (None: ``color`` is a pinhole's image).

    Returns
    -------
    array, shape (h, w, 3), uint8
        Black where the depth has no return or the point falls outside the colour image
        (more than half a pixel past its edge pixels' centres) or behind the camera.
    """
    height, width = depth.shape
    rows, cols = np.nonzero(np.isfinite(depth) & (depth > 0))
    X_WC = np.asarray(camera.X_WC)
    points_W = X_WC[:3, 3] + pixel_rays(camera, rows, cols) * depth[rows, cols, None]
    X_WK = np.asarray(color_camera.X_WC)
    points_K = (points_W - X_WK[:3, 3]) @ X_WK[:3, :3]
    ahead = points_K[:, 2] > 0
    rows, cols, points_K = rows[ahead], cols[ahead], points_K[ahead]
    coefficients = None if distortion is None else np.asarray(distortion.coefficients, dtype=float)
    K = camera_matrix(color_camera)
    # The points are in the colour camera's frame: no rotation, no translation. In blocks:
    # projectPoints also computes its Jacobian (2n x 15), which for a whole image
    # outgrows the cache (three times slower).
    blocks = [cv2.projectPoints(points_K[k:k + _PROJECT_BLOCK].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K,
                                coefficients)[0].reshape(-1, 2) for k in range(0, len(points_K), _PROJECT_BLOCK)]
    uv = np.concatenate(blocks) if blocks else np.empty((0, 2))
    # OpenCV's coordinates (pixel centres at whole numbers): a point within half a pixel
    # of the edge pixels' centres is on the image, and takes the edge pixel.
    color_height, color_width = color.shape[:2]
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < color_width - 0.5) & (uv[:, 1] >= -0.5) & \
        (uv[:, 1] < color_height - 0.5)
    map_x = np.full((height, width), _OFF_IMAGE, dtype=np.float32)
    map_y = np.full((height, width), _OFF_IMAGE, dtype=np.float32)
    map_x[rows[inside], cols[inside]] = np.clip(uv[inside, 0], 0.0, color_width - 1)
    map_y[rows[inside], cols[inside]] = np.clip(uv[inside, 1], 0.0, color_height - 1)
    return cv2.remap(np.ascontiguousarray(color), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0)


def camera_models(station, context) -> tuple:
    """The :class:`CameraModel` of the station's depth camera and of its colour camera
    at the context's state."""
    plant, config = station.plant, station.scenario.camera
    return (_camera_model(plant, context, frame_name="camera_optical", focal_px=config.focal_px, width=config.width,
                          height=config.height),
            _camera_model(plant, context, frame_name="color_optical", focal_px=config.color_focal_px,
                          width=config.color_width, height=config.color_height))


def frame_times(context, frames: int) -> list:
    """The times (s) of ``frames`` consecutive frames of the camera from the context's, at
    :data:`FRAME_RATE_HZ`."""
    return [context.get_time() + k / FRAME_RATE_HZ for k in range(frames)]


def depth_frames(station, context, frames: int = 1) -> list:
    """The station's noisy depth images, each array shape (h, w), float32 metres, of
    ``frames`` consecutive frames from the context's time (the scene standing still)."""
    port = station.diagram.GetOutputPort("depth_image")
    if frames <= 1:
        return [np.array(port.Eval(context).data)[:, :, 0].copy()]
    later = context.Clone()
    images = []
    for t in frame_times(context, frames):
        later.SetTime(t)
        images.append(np.array(port.Eval(later).data)[:, :, 0].copy())
    return images


def median_depth(images: list) -> np.ndarray:
    """The per-pixel median of depth images (each shape (h, w), metres; 0 no return,
    +inf too far), shape (h, w), float32: a pixel without a return in half the images
    or more has none (+inf when half or more were too far). One image is itself."""
    if len(images) == 1:
        return images[0]
    stack = np.array(images, dtype=np.float64)
    seen = np.isfinite(stack) & (stack > 0)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(np.where(seen, stack, np.nan), axis=0)
    too_far = np.isinf(stack).sum(axis=0) * 2 >= len(images)
    depth = np.where(seen.sum(axis=0) * 2 > len(images), median, np.where(too_far, np.inf, 0.0))
    return depth.astype(np.float32)


def _camera_model(plant, context, *, frame_name: str, focal_px: float, width: int,
                  height: int) -> CameraModel:
    """The :class:`CameraModel` of a camera at the plant frame ``frame_name``."""
    X_WC = plant.GetFrameByName(frame_name).CalcPoseInWorld(plant.GetMyContextFromRoot(context))
    return CameraModel(focal_px, focal_px, width / 2, height / 2, X_WC.GetAsMatrix4())


def add_depth_noise(depth: np.ndarray, rng: np.random.Generator,
                    params: DepthNoiseParams = DepthNoiseParams()) -> np.ndarray:
    """Kinect-like noise on a depth image, array shape (height, width), metres."""
    out = depth.astype(np.float32, copy=True)
    valid = np.isfinite(out) & (out > 0)
    z = np.where(valid, out, 0.0)
    out[valid] += (rng.standard_normal(np.count_nonzero(valid)) * params.noise_at_1m
                   * z[valid] ** 2).astype(np.float32)
    # A pixel whose 4-neighbourhood spans a depth step is unreliable.
    finite = np.pad(np.where(valid, depth, np.nan), 1, constant_values=np.nan)
    around = np.stack([finite[1:-1, 1:-1], finite[:-2, 1:-1], finite[2:, 1:-1],
                       finite[1:-1, :-2], finite[1:-1, 2:]])
    hi, lo = np.fmax.reduce(around), np.fmin.reduce(around)
    edge = valid & (hi - lo > params.edge_jump)
    n_edge = int(np.count_nonzero(edge))
    if n_edge:
        drop = rng.random(n_edge) < params.edge_dropout
        fly = lo[edge] + rng.random(n_edge) * (hi[edge] - lo[edge])
        out[edge] = np.where(drop, 0.0, fly).astype(np.float32)
    return out


class DepthNoise(LeafSystem):
    """Adds a camera's depth noise (``params``: :func:`add_depth_noise` by default) to a
    depth image; seeded by ``seed`` and frame time."""

    def __init__(self, width: int, height: int, seed: int,
                 params: DepthNoiseModel = DepthNoiseParams()):
        super().__init__()
        self._seed = seed
        self._params = params
        template = AbstractValue.Make(ImageDepth32F(width, height))
        self._input = self.DeclareAbstractInputPort("depth_image", template)
        self.DeclareAbstractOutputPort(
            "depth_image", lambda: AbstractValue.Make(ImageDepth32F(width, height)), self._calc
        )

    def _calc(self, context, output):
        image = self._input.Eval(context)
        depth = np.array(image.data, copy=False)[:, :, 0]
        frame = int(round(context.get_time() * 1e6))
        rng = np.random.default_rng([self._seed, frame])
        noisy = self._params.noisy(depth, rng)
        result = output.get_mutable_value()
        np.array(result.mutable_data, copy=False)[:, :, 0] = noisy


def add_color_noise(color: np.ndarray, rng: np.random.Generator,
                    params: DepthNoiseModel = DepthNoiseParams()) -> np.ndarray:
    """Sensor noise on a colour image, array shape (height, width, channels), uint8."""
    noisy = color.astype(np.float32) + rng.standard_normal(color.shape, dtype=np.float32) * params.color_noise
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


class ColorNoise(LeafSystem):
    """Adds :func:`add_color_noise` to the RGB channels of a colour image; seeded by
    ``seed``, frame time and ``stream`` (one per camera, independent of the depth noise)."""

    def __init__(self, width: int, height: int, seed: int,
                 params: DepthNoiseModel = DepthNoiseParams(), stream: int = 1):
        super().__init__()
        self._seed = seed
        self._stream = stream
        self._params = params
        template = AbstractValue.Make(ImageRgba8U(width, height))
        self._input = self.DeclareAbstractInputPort("color_image", template)
        self.DeclareAbstractOutputPort(
            "color_image", lambda: AbstractValue.Make(ImageRgba8U(width, height)), self._calc
        )

    def _calc(self, context, output):
        image = np.array(self._input.Eval(context).data, copy=False)
        frame = int(round(context.get_time() * 1e6))
        rng = np.random.default_rng([self._seed, frame, self._stream])
        out = np.array(output.get_mutable_value().mutable_data, copy=False)
        out[:, :, :3] = add_color_noise(image[:, :, :3], rng, self._params)
        out[:, :, 3] = image[:, :, 3]
