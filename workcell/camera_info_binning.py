"""A CameraInfo's binning and region of interest (REP 104) folded into the intrinsics of
the image as it was published.

A driver that bins (``binning_x``, ``binning_y`` > 1) or crops (``roi``) keeps its
CameraInfo's ``K`` and ``width`` x ``height`` those of the full sensor; the image it
publishes is the region of interest, binned: ``roi.width // binning_x`` by
``roi.height // binning_y`` pixels (the full sensor's when the ROI is all zero). In
pixel-edge coordinates (Drake's: pixel (u, v) spans u to u + 1) the published image's
principal point is the full one less the ROI's offset, divided by the binning, and each
focal length is divided by its binning: a binned pixel is the block it averages. (ROS's
image_geometry shifts and divides the pixel-centre coordinates instead, which differs by
``(b - 1) / (2 b)`` of a binned pixel.)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from workcell.errors import UserError

__all__ = ["BinningError", "published_info", "MAX_BINNING"]

MAX_BINNING = 16  # the most a camera driver bins by


class BinningError(UserError):
    """A CameraInfo's binning or region of interest that does not describe its image."""


def _binning(value: int, axis: str) -> int:
    value = int(value)
    if not 0 <= value <= MAX_BINNING:
        raise BinningError(f"a CameraInfo whose binning_{axis} is {value} (lfd reads 0 or 1 for none, up to "
                           f"{MAX_BINNING}): record the driver's camera_info as it publishes it")
    return max(value, 1)


def published_info(info):
    """The CameraInfo ``info`` for the image as published: its binning and ROI folded into
    ``K`` and ``P``, ``width`` x ``height`` the published image's, binning 1 and no ROI.
    ``info`` itself when it bins and crops nothing.

    Raises
    ------
    BinningError
        A binning above :data:`MAX_BINNING`; a region of interest outside the sensor,
        or one with a width and no height (or the reverse); one that bins to nothing.
    """
    bx, by = _binning(info.binning_x, "x"), _binning(info.binning_y, "y")
    roi = info.roi
    full_w, full_h = int(info.width), int(info.height)
    x0, y0, w, h = int(roi.x_offset), int(roi.y_offset), int(roi.width), int(roi.height)
    if bx == by == 1 and w == h == x0 == y0 == 0:
        return info
    if (w == 0) != (h == 0):
        raise BinningError(f"a CameraInfo whose region of interest is {w} x {h} pixels: a region has a width and a "
                           f"height (both 0: the full image); record the driver's camera_info again")
    if w == 0:
        x0 = y0 = 0
        w, h = full_w, full_h
    if x0 + w > full_w or y0 + h > full_h:
        raise BinningError(f"a CameraInfo whose region of interest ({w} x {h} pixels at {x0}, {y0}) reaches outside "
                           f"its {full_w} x {full_h} sensor: record the driver's camera_info as it publishes it")
    width, height = w // bx, h // by
    if width == 0 or height == 0:
        raise BinningError(f"a CameraInfo whose {w} x {h} region of interest binned {bx} x {by} leaves no pixel")
    k = np.asarray(info.k, dtype=float).copy()
    p = np.asarray(info.p, dtype=float).copy()
    # Pixel-edge coordinates are ROS's pixel-centre ones plus a half pixel.
    k[0], k[2] = k[0] / bx, (k[2] + 0.5 - x0) / bx - 0.5
    k[4], k[5] = k[4] / by, (k[5] + 0.5 - y0) / by - 0.5
    if p.shape == (12,):
        p[0], p[2], p[3] = p[0] / bx, (p[2] + 0.5 - x0) / bx - 0.5, p[3] / bx
        p[5], p[6], p[7] = p[5] / by, (p[6] + 0.5 - y0) / by - 0.5, p[7] / by
    return replace(info, width=width, height=height, k=k, p=p, binning_x=0, binning_y=0,
                   roi=replace(roi, x_offset=0, y_offset=0, width=0, height=0))
