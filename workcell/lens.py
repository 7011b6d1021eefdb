"""Lens distortion: a camera's images bent as its lens bends them, and straightened again.

A :class:`LensDistortion` is a CameraInfo's ``distortion_model`` and ``D``, in ROS's
names and order: ``plumb_bob`` (Brown-Conrady: k1, k2, p1, p2, k3) and
``rational_polynomial`` (k1, k2, p1, p2, k3, k4, k5, k6), which are OpenCV's
distortion coefficients as they stand. OpenCV does the work (``cv2.undistortPointsIter``,
``cv2.initUndistortRectifyMap``, ``cv2.remap``): the standard implementation every
camera driver's rectification uses.

- :func:`undistorted`: a distorted image as the pinhole camera of the same intrinsics
  sees it (what perception takes, from the simulator and from a bag alike);
- :func:`distortion_map`: where each pixel of a distorted image lies in a pinhole
  rendering, for the simulator to make the distorted image (:class:`Distort`).

Pixel coordinates here are OpenCV's and ROS's (pixel (u, v)'s centre at (u, v)); a
:class:`workcell.camera.CameraModel`'s principal point is half a pixel further (Drake's).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

if TYPE_CHECKING:
    from workcell.camera import CameraModel

__all__ = ["LensDistortion", "DISTORTION_MODELS", "camera_matrix", "undistorted", "distortion_map", "render_margin",
           "Distort"]

# distortion_model -> how many coefficients D holds, in OpenCV's order
DISTORTION_MODELS = {"plumb_bob": 5, "rational_polynomial": 8}
# Undistorting a point is iterative: this many steps or a change below a thousandth of a
# pixel (at the focal lengths here), far below what the remap's interpolation resolves.
_POINT_ITERATIONS = 50
_POINT_EPSILON = 1e-6


@dataclass(frozen=True)
class LensDistortion:
    """A lens's distortion as a CameraInfo states it.

    Attributes
    ----------
    model : str
        ``plumb_bob`` or ``rational_polynomial`` (:data:`DISTORTION_MODELS`).
    coefficients : tuple of float
        ``D``: k1, k2, p1, p2, k3 (plumb_bob), then k4, k5, k6 (rational_polynomial).
    """

    model: str
    coefficients: tuple

    def __post_init__(self) -> None:
        if DISTORTION_MODELS.get(self.model) != len(self.coefficients):
            raise ValueError(f"distortion {self.model!r} with {len(self.coefficients)} coefficients; "
                             f"known: {DISTORTION_MODELS}")


def camera_matrix(camera: CameraModel) -> np.ndarray:
    """OpenCV's camera matrix K, shape (3, 3), of a :class:`CameraModel` (its principal
    point half a pixel less: pixel centres at whole coordinates)."""
    return _matrix(camera.fx, camera.fy, camera.cx, camera.cy)


def _matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """OpenCV's K, shape (3, 3), of focal lengths and a principal point in Drake's convention."""
    return np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])


@functools.lru_cache(maxsize=8)
def _undistortion_maps(fx: float, fy: float, cx: float, cy: float, coefficients: tuple, *, width: int,
                       height: int) -> tuple:
    """cv2.initUndistortRectifyMap's (map_x, map_y), each shape (height, width), float32."""
    K = _matrix(fx, fy, cx, cy)
    return cv2.initUndistortRectifyMap(K, np.asarray(coefficients, dtype=float), None, K, (width, height),
                                       cv2.CV_32FC1)


def undistorted(image: np.ndarray, camera: CameraModel, distortion: LensDistortion, *,
                nearest: bool = False) -> np.ndarray:
    """The image the pinhole ``camera`` sees, of an image taken through ``distortion``.

    Parameters
    ----------
    image : array, shape (h, w) or (h, w, channels)
        The distorted image (uint8 colour, or float32 depth in metres).
    camera : CameraModel
        The camera's intrinsics (its pose is not used): of the image and of the result.
    distortion : LensDistortion
        The lens's.
    nearest : bool
        Take each pixel from the nearest distorted one (depth: never a mix of two
        surfaces) instead of interpolating bilinearly (colour).

    Returns
    -------
    array, the shape and type of ``image``
        Black (zero) where the pinhole sees past the distorted image's edge.
    """
    height, width = image.shape[:2]
    map_x, map_y = _undistortion_maps(camera.fx, camera.fy, camera.cx, camera.cy,
                                      tuple(float(c) for c in distortion.coefficients), width=width, height=height)
    return cv2.remap(image, map_x, map_y, cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def distortion_map(camera: CameraModel, distortion: LensDistortion, width: int, height: int) -> tuple:
    """Where each pixel of the distorted image lies in the pinhole image of ``camera``.

    Returns
    -------
    map_x, map_y : array, shape (height, width), float32
        The pinhole image's (OpenCV) coordinates of each distorted pixel's centre.
    """
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    points = np.stack([u.ravel(), v.ravel()], axis=-1)[:, None, :]
    K = camera_matrix(camera)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, _POINT_ITERATIONS, _POINT_EPSILON)
    # R and P the identity: the undistorted points in normalised image coordinates.
    normal = cv2.undistortPointsIter(points, K, np.asarray(distortion.coefficients, dtype=float), np.eye(3),
                                     np.eye(3), criteria)[:, 0, :]
    map_x = normal[:, 0] * camera.fx + (camera.cx - 0.5)
    map_y = normal[:, 1] * camera.fy + (camera.cy - 0.5)
    return map_x.reshape(height, width).astype(np.float32), map_y.reshape(height, width).astype(np.float32)


def render_margin(camera: CameraModel, distortion: LensDistortion, width: int, height: int) -> int:
    """Pixels to render beyond each side of a ``width`` x ``height`` pinhole image so
    that every pixel of the distorted image (and its bilinear neighbours) lies inside."""
    map_x, map_y = distortion_map(camera, distortion, width, height)
    beyond = max(float(-map_x.min()), float(map_x.max() - (width - 1)), float(-map_y.min()),
                 float(map_y.max() - (height - 1)), 0.0)
    return int(math.ceil(beyond)) + 2


class Distort(LeafSystem):
    """A colour camera's lens: takes a pinhole rendering ``margin`` pixels larger on every
    side than the camera's image and gives the ``width`` x ``height`` image its lens
    makes of it (bilinear, ``cv2.remap``)."""

    def __init__(self, camera: CameraModel, distortion: LensDistortion, *, width: int, height: int, margin: int):
        super().__init__()
        map_x, map_y = distortion_map(camera, distortion, width, height)
        self._map_x, self._map_y = map_x + np.float32(margin), map_y + np.float32(margin)
        self._input = self.DeclareAbstractInputPort(
            "pinhole_image", AbstractValue.Make(ImageRgba8U(width + 2 * margin, height + 2 * margin)))
        self.DeclareAbstractOutputPort("color_image", lambda: AbstractValue.Make(ImageRgba8U(width, height)),
                                       self._calc)

    def _calc(self, context, output):
        pinhole = np.array(self._input.Eval(context).data, copy=False)
        out = np.array(output.get_mutable_value().mutable_data, copy=False)
        out[:] = cv2.remap(np.ascontiguousarray(pinhole), self._map_x, self._map_y, cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
