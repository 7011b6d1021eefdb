"""A top face's boundary in the depth image, at sub-pixel accuracy.

The boundary is found as the midpoint between the last reliable top-face pixel and the
first reliable pixel of another surface (unreliable pixels: no depth, or on a depth
step, as time-of-flight sensors give there), intersected with the top-face plane
(:func:`top_face_boundary`). A boundary where the neighbouring surface is nearer the
camera than the top face is an occlusion: its run ends are kept apart as blind, for
:mod:`workcell.perception.footprint` to tell a side hidden more than seen. A pixel
beyond the sensor's range is a farther surface: a top face seen against the void past
the table's far edge is seen there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from workcell.perception.table import DepthImage, pixels_on_plane, ray_plane_depth

__all__ = ["MIN_CROSSINGS", "Boundary", "top_face_boundary"]

MIN_CROSSINGS = 8  # boundary crossings to fit a footprint to, at least


@dataclass(frozen=True)
class Boundary:
    """Where a top face's boundary was seen, and where it was not.

    Attributes
    ----------
    xy : array, shape (n, 2)
        World (x, y) of the sub-pixel boundary crossings, on the top-face plane.
    scan : array, shape (n, 2)
        Unit direction, on that plane, of the image row or column each crossing was found
        along.
    blind_xy : array, shape (m, 2)
        World (x, y) of the ends of top-face runs whose boundary could not be seen (an
        occluder, or no data beyond).
    occluded : int
        How many of those were occluders.
    """

    xy: NDArray[np.float64]
    scan: NDArray[np.float64]
    blind_xy: NDArray[np.float64]
    occluded: int

    @property
    def occluded_fraction(self) -> float:
        """Share of the boundary hidden by something nearer the camera."""
        return self.occluded / max(1, self.occluded + len(self.xy))


def top_face_boundary(image: DepthImage, top: NDArray[np.bool_], *, top_plane: float, slope: tuple[float, float],
                      max_gap: int, offset: tuple[int, int]) -> Boundary:
    """The :class:`Boundary` of a top face.

    Parameters
    ----------
    image : DepthImage
        The window of the image about the object.
    top : array, shape (h, w), bool
        The top face's pixels in the window.
    top_plane, slope : float, (float, float)
        The top face's plane z = a x + b y + ``top_plane``, (a, b) = ``slope``.
    max_gap : int
        Unreliable pixels allowed between the top face and a neighbouring surface.
    offset : (int, int)
        (row, col) of the window in the image.
    """
    a, b = slope
    # Neighbour surfaces, and which of them are nearer the camera than the top face
    # at that pixel (occluders: another object in front, or the robot).
    plane_depth = ray_plane_depth(image.rays, image.camera, top_plane, a, b)
    # A neighbour of a dropped pixel may be a smeared ("flying") one that the step
    # test missed: it may not stand for another surface at a boundary.
    other = ~image.unreliable & ~top & ~image.near_hole
    nearer = other & (image.depth < plane_depth - 0.01)
    # A ray beyond the sensor's range passed the top face by: a farther surface (a top
    # face seen against the void past the table's far edge is seen whole).
    other |= np.isinf(image.depth)
    if image.robot_mask is not None:
        # Robot pixels are occluders when they are in front of the object.
        robot_near = image.robot_mask & image.valid & (image.depth < plane_depth - 0.01)
        other |= robot_near
        nearer |= robot_near
    # ... and symmetrically, nor may a top pixel beside a dropped one.
    crossings, smeared, blind, occluded = _boundary_points(top & ~image.near_hole, other, nearer, max_gap)
    if len(crossings) < MIN_CROSSINGS:
        # A small top face whose boundary is mostly depth steps, its camera-facing side
        # hidden: the smeared stretches' middles, rougher, locate it rather than nothing.
        crossings = np.vstack([crossings, smeared])
    pixels = crossings[:, :2] + offset
    xy = pixels_on_plane(pixels, image.camera, top_plane, a, b)
    # The direction each scan ran in, on the top plane: a crossing says little about
    # a side that the scan ran along.
    step = np.where(crossings[:, 2:] == 1, [[0.0, 0.5]], [[0.5, 0.0]])
    scan = (pixels_on_plane(pixels + step, image.camera, top_plane, a, b)
            - pixels_on_plane(pixels - step, image.camera, top_plane, a, b))
    scan /= np.linalg.norm(scan, axis=1, keepdims=True)
    blind_xy = pixels_on_plane(blind + offset, image.camera, top_plane, a, b)
    return Boundary(xy=xy, scan=scan, blind_xy=blind_xy, occluded=occluded)


def _boundary_points(top, other, nearer, max_gap: int):
    """Sub-pixel top-face boundary crossings along rows and columns of a window.

    ``top``: top-face pixels; ``other``: reliable pixels of other surfaces; ``nearer``:
    of those, the ones nearer the camera than the top face (occluders). Returns crossing
    pixel coordinates, shape (n, 3), as (row, col, scan axis: 1 along rows, 0 along
    columns), where at most ``max_gap`` unreliable pixels separate the top face from a
    surface beyond; the same, shape (s, 3), of the smeared stretches, where up to twice
    that many separate it from a surface that is not nearer; the ends of top runs whose
    boundary could not be seen (an occluder, or no data beyond), shape (m, 2), as
    (row, col); and how many of those were occluders.
    """
    crossings, smeared, blind, occluded = [], [], [], 0
    for axis in (0, 1):
        ends = _run_ends(top if axis == 1 else top.T, other if axis == 1 else other.T,
                         nearer if axis == 1 else nearer.T, max_gap)
        occluded += ends.occluded
        # As (row, col, scan axis) of the window, each scan line's two ends in turn.
        if axis == 1:
            crossings.append(np.c_[ends.crossings, np.ones(len(ends.crossings))])
            smeared.append(np.c_[ends.smeared, np.ones(len(ends.smeared))])
            blind.append(ends.blind)
        else:
            crossings.append(np.c_[ends.crossings[:, ::-1], np.zeros(len(ends.crossings))])
            smeared.append(np.c_[ends.smeared[:, ::-1], np.zeros(len(ends.smeared))])
            blind.append(ends.blind[:, ::-1])
    return np.vstack(crossings), np.vstack(smeared), np.vstack(blind), occluded


@dataclass(frozen=True)
class _RunEnds:
    """What the ends of the top face's runs along the lines of a window saw, each
    line's first end then its last, line by line: (line, sub-pixel position) of the
    crossings (n, 2) and of the smeared stretches (s, 2), (line, end) of the blind
    ends (m, 2), and how many of those were occluders."""

    crossings: np.ndarray
    smeared: np.ndarray
    blind: np.ndarray
    occluded: int


def _run_ends(top: np.ndarray, other: np.ndarray, nearer: np.ndarray, max_gap: int) -> _RunEnds:
    """:func:`_boundary_points` along the lines (rows) of ``top``, ``other``, ``nearer``
    (h, w), bool, all lines at once: from each end of a line's top run, the nearest
    other pixel beyond it and the gap between."""
    lines = np.flatnonzero(top.any(axis=1))
    width = top.shape[1]
    run = top[lines]
    first = np.argmax(run, axis=1)
    last = width - 1 - np.argmax(run[:, ::-1], axis=1)
    columns = np.arange(width)
    # The nearest other pixel before each column, and after it (-1, width: none).
    before = np.maximum.accumulate(np.where(other[lines], columns, -1), axis=1)
    after = np.minimum.accumulate(np.where(other[lines], columns, width)[:, ::-1], axis=1)[:, ::-1]
    beyond_first = np.where(first > 0, before[np.arange(len(lines)), np.maximum(first - 1, 0)], -1)
    beyond_last = np.where(last < width - 1, after[np.arange(len(lines)), np.minimum(last + 1, width - 1)], width)
    end = np.stack([first, last], axis=1).ravel()  # each line's first end, then its last
    line = np.repeat(lines, 2)
    k = np.stack([beyond_first, beyond_last], axis=1).ravel()
    seen = (k >= 0) & (k < width)
    gap = np.where(seen, np.abs(k - end) - 1, np.inf)
    occluder = np.zeros(len(k), dtype=bool)
    occluder[seen] = nearer[line[seen], k[seen]]
    is_blind = (gap > 2 * max_gap) | ((gap <= max_gap) & occluder)
    # Smeared before an occluder: neither a measurement nor hidden.
    measured = ~is_blind & ~((gap > max_gap) & occluder)
    middle = 0.5 * (end + np.where(seen, k, 0))
    is_smeared = measured & (gap > max_gap)
    is_crossing = measured & (gap <= max_gap)
    return _RunEnds(crossings=np.stack([line[is_crossing], middle[is_crossing]], axis=1).astype(float),
                    smeared=np.stack([line[is_smeared], middle[is_smeared]], axis=1).astype(float),
                    blind=np.stack([line[is_blind], end[is_blind]], axis=1).astype(float),
                    occluded=int(np.count_nonzero(is_blind & (gap <= max_gap))))
