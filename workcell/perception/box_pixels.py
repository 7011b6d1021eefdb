"""Which pixels about a box a fit to the images may use, and points in a box's frame.

:func:`own_pixels`: those that can be the box's own; :func:`fit_pixels`: those that tell
where the box is (near its outline, on its side faces, the table's around it);
:func:`dropped_pixels`: those the sensor dropped on its depth steps;
:func:`inside_box`, :func:`to_box_frame`: points against a rectangle on the table.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from workcell.perception._morphology import dilate_cross, erode_cross
from workcell.poses import FloatVector

__all__ = ["PixelIndices", "own_pixels", "fit_pixels", "dropped_pixels", "inside_box", "to_box_frame"]

# Pixels of an image as (rows, cols), each shape (n,), as numpy.nonzero gives them.
PixelIndices = tuple[NDArray[np.intp], NDArray[np.intp]]


def own_pixels(component: NDArray[np.bool_], top: NDArray[np.bool_], *, xy: NDArray[np.float64], centre: FloatVector,
               yaw: float, size_lw: FloatVector, camera_xy: NDArray[np.float64],
               margin: float = 0.012, inside: float = 0.003) -> NDArray[np.bool_]:
    """Which pixels of ``component`` (h, w) can be the box's own: within ``margin`` (m)
    of its rectangle (``xy``, shape (h, w, 2), world points), and, unless on the top
    face (``top``), not beyond (less ``inside``) a side that faces away from the camera:
    a box shows no face there, what is seen past the top's far edge is another surface.
    """
    local = to_box_frame(xy, centre, yaw)
    camera_local = to_box_frame(camera_xy, centre, yaw)
    half = np.asarray(size_lw) / 2
    own = component & np.all(np.abs(local) <= half + margin, axis=-1)
    for axis in (0, 1):
        for sign in (1.0, -1.0):
            if sign * camera_local[axis] < half[axis]:  # this side faces away
                own &= top | (sign * local[..., axis] < half[axis] - inside)
    return own


def fit_pixels(component: NDArray[np.bool_], height: NDArray[np.float64], *, unreliable: NDArray[np.bool_],
               labels: NDArray[np.int32], r0: int, c0: int, margin: int = 7,
               beyond: NDArray[np.bool_] | None = None) -> PixelIndices:
    """The reliable pixels that tell where the box is: the object's near its outline and
    on its side faces, and the table's within ``margin`` (a top face's interior says
    nothing about the pose); and, where ``beyond`` (h, w), bool, marks the pixels beyond
    the sensor's range, those within ``margin``: their rays missed the object too."""
    grown = dilate_cross(component, margin)
    table = grown & ~component & (labels == 0) & (np.abs(height) < 0.004)
    interior = erode_cross(component, 3)
    use = ((component & ~interior) | table) & ~unreliable
    if beyond is not None:
        use |= grown & ~component & beyond
    rows, cols = np.nonzero(use)
    return rows + r0, cols + c0


def dropped_pixels(mine: NDArray[np.bool_], dropped: NDArray[np.bool_], others: NDArray[np.bool_], *, r0: int, c0: int,
                   margin: int = 3) -> PixelIndices:
    """Pixels without depth, (rows, cols), within ``margin`` of the object's pixels
    ``mine`` and not of ``others``: the sensor drops pixels on depth steps, its
    silhouette."""
    near = dilate_cross(mine, margin)
    others = dilate_cross(others, margin)
    rows, cols = np.nonzero(dropped & near & ~others)
    return rows + r0, cols + c0


def to_box_frame(xy: NDArray[np.float64], centre, yaw: float) -> NDArray[np.float64]:
    """World (x, y) points, shape (..., 2), in the frame of a rectangle at centre, yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (xy - np.asarray(centre)) @ np.array([[c, -s], [s, c]])


def inside_box(xy: NDArray[np.float64], centre, yaw: float, size_lw, margin: float) -> NDArray[np.bool_]:
    """Which points (..., 2) lie inside the rectangle grown by ``margin``."""
    local = to_box_frame(xy, centre, yaw)
    half = np.asarray(size_lw) / 2 + margin
    return np.all(np.abs(local) <= half, axis=-1)
