"""How far a tool's hidden sides may reach: pushed out until the depth image sees past.

A side of a box that something nearer the camera hides is reported uncertain and put
where its top face was last seen: a lower bound (:mod:`workcell.perception.footprint`).
A taller tool's camera shadow can cut a shorter tool's top face in two, and the far
piece, a few pixels, be dropped: the tool was then measured centimetres short on that
side. Verification keeps an arm a few millimetres clear of what was reported, so a
reported tool must cover the tool.

What the depth image says settles it. A box's top face, continued a strip farther,
would be seen at its height wherever the camera sees that strip; where the camera sees
farther than that height along a ray (the table, the tool's own far side), the top face
does not go on. So an uncertain side is pushed out strip by strip while nothing of the
strip is seen past: its pixels show the top face, or something nearer, or no reliable
depth; in the strip where the camera first sees past, on in millimetre strips. It stops
where the camera sees past it, at :data:`MAX_REACH_M`, or at another object's footprint
(objects on the table do not overlap).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from workcell.camera import CameraModel, project
from workcell.objects import PlacedBox, footprint_corners, footprints_overlap
from workcell.perception.detect import DetectedObject
from workcell.perception.table import DepthImage

__all__ = ["ReachedSide", "reach_hidden_sides", "STRIP_M", "FINE_STRIP_M", "MAX_REACH_M"]

STRIP_M = 0.005  # m: how far a hidden side is pushed out per step
FINE_STRIP_M = 0.001  # m: the steps within the strip where the camera first sees past
MAX_REACH_M = 0.25  # m: the most a hidden side is pushed out (the cell's tools are at most 35 cm long)
_SAMPLE_SPACING_M = 0.002  # m: about a depth pixel's width on the table
_SEEN_PAST_PIXELS = 2  # seen past in this many pixels of a strip, the top face ends before it
# m: the depth beyond the top face's that counts as seen past (the 9-frame median's noise
# is about 2.5 mm at the table's 1.9 m; a strip 5 mm beyond a camera-facing top edge
# shows the side face about 10 mm lower, which must count as the face's end).
_SEEN_PAST_M = 0.008
# m: what is left out at either end of a side's strip (a quarter at most), the most a
# neighbouring side measured too far out was seen to be.
_SIDE_INSET_M = 0.008
_OVERLAP_TOLERANCE_M = 0.002  # m: perceived neighbours may overlap by their measurement error

_SIDES = ("+x", "-x", "+y", "-y")


@dataclass(frozen=True)
class ReachedSide:
    """A side of a tool that the camera could not see, pushed out as far as it may reach.

    Attributes
    ----------
    side : str
        "+x", "-x", "+y" or "-y" of the tool's frame (x along its length).
    pushed_m : float
        How far it was pushed out (m).
    stopped_by : str
        What stopped it: "seen past" (the camera sees beyond it), "another object"
        (the next push would overlap another one's footprint) or "reach" (at
        :data:`MAX_REACH_M`).
    """

    side: str
    pushed_m: float
    stopped_by: str


def reach_hidden_sides(tool: DetectedObject, image: DepthImage, *,
                       others: Sequence[PlacedBox] = ()) -> tuple[DetectedObject, list[ReachedSide]]:
    """``tool`` with each side along an axis it names uncertain ("length": its +x and -x,
    "width": +y and -y) pushed out while the depth image ``image`` does not see past the
    top face continued there (see the module docstring); ``others``: the objects on the
    table beside it, whose footprints a side does not push into.

    Returns the tool (a copy, its position and size changed, yaw kept, still flagged
    uncertain) and the sides pushed out by at least one strip.
    """
    axes = [axis for axis, name in ((0, "length"), (1, "width")) if name in tool.uncertain]
    if not axes or not (np.all(np.isfinite(tool.position)) and np.all(np.isfinite(tool.size))):
        return tool, []  # a size not measured at all (NaN) has no side to push
    footprints = [footprint_corners(np.asarray(o.position)[:2], math.degrees(o.yaw), o.size)
                  for o in others if o is not tool]
    position, size = np.asarray(tool.position, dtype=float), np.asarray(tool.size, dtype=float)
    top_z = position[2] + size[2] / 2
    c, s = math.cos(tool.yaw), math.sin(tool.yaw)
    axes_w = np.array([[c, -s], [s, c]])  # columns: the tool's x and y axes in the world
    offsets = np.array([size[0], -size[0], size[1], -size[1]]) / 2  # +x, -x, +y, -y
    reached = []
    for axis in axes:
        for index in (2 * axis, 2 * axis + 1):
            sign = 1.0 if index % 2 == 0 else -1.0
            pushed, stopped_by, step = 0.0, "reach", STRIP_M
            while pushed < MAX_REACH_M - 1e-9:
                start, end = offsets[index] + sign * pushed, offsets[index] + sign * (pushed + step)
                strip = _strip(offsets, axis, start, end, axes_w=axes_w, centre=position[:2])
                if any(footprints_overlap(strip, f, _OVERLAP_TOLERANCE_M) for f in footprints):
                    stopped_by = "another object"
                    break
                if _seen_past(_strip_points(offsets, axis, start, end, axes_w=axes_w, centre=position[:2], top_z=top_z),
                              image):
                    stopped_by = "seen past"
                    if step == STRIP_M:  # the face may end inside the strip: on in finer ones
                        step = FINE_STRIP_M
                        continue
                    break
                pushed += step
                if step == FINE_STRIP_M and round(pushed / FINE_STRIP_M) % round(STRIP_M / FINE_STRIP_M) == 0:
                    break  # a whole coarse strip's worth of fine ones: it was seen past beyond
            if stopped_by == "seen past" and pushed > 0:
                # A point maps to the pixel it falls in, whose ray through its centre may
                # pass up to half a pixel beyond it: the face may reach that much farther.
                # (A side seen in its first millimetre was measured: it stays.)
                at = offsets[index] + sign * pushed
                pushed += _half_pixel(image.camera, _strip_points(offsets, axis, at, at, axes_w=axes_w,
                                                                  centre=position[:2], top_z=top_z))
            if pushed > 1e-9:
                offsets[index] += sign * pushed
                reached.append(ReachedSide(_SIDES[index], pushed, stopped_by))
    if not reached:
        return tool, []
    centre = position[:2] + axes_w @ np.array([(offsets[0] + offsets[1]) / 2, (offsets[2] + offsets[3]) / 2])
    grown = np.array([offsets[0] - offsets[1], offsets[2] - offsets[3], size[2]])
    return replace(tool, position=np.array([centre[0], centre[1], position[2]]), size=grown), reached


def _strip(offsets: NDArray[np.float64], axis: int, start: float, end: float, *, axes_w: NDArray[np.float64],
           centre: NDArray[np.float64]) -> NDArray[np.float64]:
    """The footprint (4, 2), world, that the side of ``axis`` sweeps moving from ``start``
    to ``end`` (tool frame) on the rectangle ``offsets`` (+x, -x, +y, -y) about ``centre``."""
    other = 1 - axis
    local = np.zeros((4, 2))
    local[:, axis] = [start, start, end, end]
    local[:, other] = [offsets[2 * other + 1], offsets[2 * other], offsets[2 * other], offsets[2 * other + 1]]
    return centre + local @ axes_w.T


def _strip_points(offsets: NDArray[np.float64], axis: int, start: float, end: float, *, axes_w: NDArray[np.float64],
                  centre: NDArray[np.float64], top_z: float) -> NDArray[np.float64]:
    """World points (n, 3) over that strip at the top face's height ``top_z``: two lines
    across it, a sample every :data:`_SAMPLE_SPACING_M` along the side but
    :data:`_SIDE_INSET_M` at either end (a neighbouring side measured a few millimetres
    too far out would show the table past its corner)."""
    other = 1 - axis
    low, high = offsets[2 * other + 1], offsets[2 * other]
    inset = min(_SIDE_INSET_M, 0.25 * (high - low))
    low, high = low + inset, high - inset
    along = np.linspace(low, high, max(2, int(math.ceil((high - low) / _SAMPLE_SPACING_M)) + 1))
    across = start + (end - start) * np.array([0.5, 1.0])
    a, b = np.meshgrid(across, along, indexing="ij")
    local = np.zeros((a.size, 2))
    local[:, axis], local[:, other] = a.ravel(), b.ravel()
    return np.column_stack([centre + local @ axes_w.T, np.full(a.size, top_z)])


def _half_pixel(camera: CameraModel, points_w: NDArray[np.float64]) -> float:
    """Half a pixel's width (m) at the farthest of ``points_w`` (n, 3)."""
    X_WC = np.asarray(camera.X_WC)
    depth = float(np.max((points_w - X_WC[:3, 3]) @ X_WC[:3, 2]))
    return 0.5 * depth / min(camera.fx, camera.fy)


def _seen_past(points_w: NDArray[np.float64], image: DepthImage) -> bool:
    """Whether the camera sees farther than ``points_w`` (n, 3) along their rays in at
    least :data:`_SEEN_PAST_PIXELS` pixels: reliable ones, or beyond its range."""
    camera: CameraModel = image.camera
    uv = project(camera, points_w)
    rows, cols = np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)
    h, w = image.depth.shape
    keep = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    rows, cols, points_w = rows[keep], cols[keep], points_w[keep]
    X_WC = np.asarray(camera.X_WC)
    expected = (points_w - X_WC[:3, 3]) @ X_WC[:3, 2]  # depth along the optical axis
    depth = image.depth[rows, cols]
    reliable = image.valid[rows, cols] & ~image.unreliable[rows, cols]
    # A ray beyond the sensor's range (inf) passed everything by.
    past = (reliable & (depth > expected + _SEEN_PAST_M)) | np.isinf(depth)
    return int(np.unique(rows[past] * w + cols[past]).size) >= _SEEN_PAST_PIXELS
