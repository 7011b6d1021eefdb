"""Which known outline an object on the table is, if any, and roughly where it lies.

An object's top face, its boundary and its side faces (as the box measurement finds
them, :mod:`workcell.perception.footprint`) are compared with each catalogue outline of
about the top face's height. A pose explains them when the boundary crossings and the
side faces' points lie on its outline, the top face's points inside it and the table's
points seen around the object outside it (what tells an L from the same L turned half
round and from its bounding box: the table seen in its inner corner). The pose is
searched from a grid of yaws over the outline's symmetry and from the free box's yaw,
the outline centred on the top face's centroid or on the free box's centre, then
refined by robust least squares (Levenberg-Marquardt, Cauchy loss at 3 mm).

The object is that part when its outline explains the points about as well as the free
box measured from them, or better (:func:`match_outline`): a box explains an L's or a
cylinder's points badly (the corner, the rounded sides), and an L or a cylinder
explains a box's points badly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import spatial

from workcell.objects import symmetry_period
from workcell.perception._levenberg_marquardt import FINITE_DIFFERENCE_STEPS, levenberg_marquardt, probes
from workcell.perception.outline import KnownOutline, box_outline, posed_outline, signed_distance

__all__ = ["OutlineMatch", "match_outline", "outline_score"]

_TRUNCATE = 0.005  # m: a point this far off counts as this far (an outlier)
_YAW_GRID = math.radians(10.0)
_STARTS = 3  # refined from the grid, at most
_MIN_START_GAP = math.radians(20.0)
_LOSS_UNIT = 0.001  # m: residuals in these units for the solver (its Cauchy scale is 3 of them)
_ITERATIONS = 20
_MAX_POINTS = 150  # of the boundary's, the top face's and the table's points, each, at most


@dataclass(frozen=True)
class OutlineMatch:
    """A known outline that explains an object.

    Attributes
    ----------
    shape : KnownOutline
    pose : array, shape (3,)
        World (x, y) of the part frame's origin and the yaw of its x axis (rad).
    score : float
        How far its points lie off the outline (m, see :func:`outline_score`).
    box_score : float
        The same of the free box measured from the points.
    """

    shape: KnownOutline
    pose: NDArray[np.float64]
    score: float
    box_score: float


@dataclass(frozen=True)
class _Points:
    """What an outline must explain: points on its boundary (n, 2), inside it (top face)
    and outside it (the table around), world (x, y)."""

    boundary: np.ndarray
    inside: np.ndarray
    outside: np.ndarray

    def residuals(self, outline: np.ndarray, poses) -> np.ndarray:
        """Signed distances of the boundary points and the violations of the others (m),
        shape (..., m), for the outline at ``poses`` (..., 3)."""
        distance = signed_distance(np.vstack([self.boundary, self.inside, self.outside]),
                                   posed_outline(outline, poses))
        n, m = len(self.boundary), len(self.boundary) + len(self.inside)
        return np.concatenate([distance[..., :n], np.maximum(distance[..., n:m], 0.0),
                               np.maximum(-distance[..., m:], 0.0)], axis=-1)


def outline_score(residuals: NDArray[np.float64], n_boundary: int):
    """Root mean square of ``residuals`` (..., m) truncated at 5 mm, over the boundary
    points: the violations by points that should lie inside or outside add to it."""
    clipped = np.minimum(np.abs(residuals), _TRUNCATE)
    return np.sqrt(np.sum(clipped ** 2, axis=-1) / max(n_boundary, 1))


def _hull_area(points: np.ndarray) -> float:
    """Area (m^2) of the convex hull of points (n, 2) (scipy)."""
    try:
        return float(spatial.ConvexHull(points).volume)
    except spatial.QhullError:  # all on a line
        return 0.0


def _subsample(points: np.ndarray, at_most: int) -> np.ndarray:
    return points[::int(math.ceil(len(points) / at_most))] if len(points) > at_most else points


def _fit(points: _Points, shape: KnownOutline, top_centre: np.ndarray, box_centre: np.ndarray,
         box_yaw: float) -> tuple:
    """The best pose (3,) of ``shape`` and its score.

    Starts: a grid of yaws over the outline's period and the free box's yaw turned by
    multiples of 90 degrees (an outline's edges run along the box's), each with the
    outline's centroid on the top face's ``top_centre`` and with the part's origin (its
    bounding box's centre) on the free box's ``box_centre``; the best few of them at
    least 20 degrees apart, and within half as much again of the best's score, are
    refined (Levenberg-Marquardt, Cauchy loss at 3 mm).
    """
    period = symmetry_period(shape.size, shape.yaw_symmetry)
    yaws = np.r_[np.arange(0.0, period - 1e-9, _YAW_GRID), box_yaw + np.arange(4) * math.pi / 2] if period \
        else np.zeros(1)
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    by_centroid = top_centre - np.hstack([c * shape.centroid[0] - s * shape.centroid[1],
                                          s * shape.centroid[0] + c * shape.centroid[1]])
    starts = np.vstack([np.c_[by_centroid, yaws], np.c_[np.broadcast_to(box_centre, (len(yaws), 2)), yaws]])
    scores = outline_score(points.residuals(shape.outline, starts), len(points.boundary))
    chosen: list[np.ndarray] = []  # each (x, y, yaw)
    for k in np.argsort(scores):
        if scores[k] > 1.5 * scores.min() or len(chosen) == _STARTS:
            break
        if all(abs(_wrapped(starts[k, 2] - other[2], period)) > _MIN_START_GAP for other in chosen):
            chosen.append(starts[k])
    free = np.arange(3 if period else 2)
    steps = FINITE_DIFFERENCE_STEPS[free]
    probe = probes(free, 3)

    def evaluate(pose):
        r = points.residuals(shape.outline, pose + probe) / _LOSS_UNIT
        return r[0], (r[1:] - r[0]) / steps[:, None]

    refined = [levenberg_marquardt(evaluate, start, free=free, steps=steps, iterations=_ITERATIONS) for start in chosen]
    scores = outline_score(points.residuals(shape.outline, np.array(refined)), len(points.boundary))
    best = int(np.argmin(scores))
    return refined[best], float(scores[best])


def _wrapped(angle: float, period: float) -> float:
    return math.remainder(angle, period) if period else 0.0


def match_outline(known, *, top_height: float, boundary_xy: NDArray[np.float64], top_xy: NDArray[np.float64],
                  table_xy: NDArray[np.float64],
                  box, height_tolerance: float = 0.006, area_tolerance: float = 0.25, margin: float = 0.0005,
                  max_score: float = 0.0025) -> OutlineMatch | None:
    """The known outline that explains an object, or None (a box, or nothing known).

    Parameters
    ----------
    known : sequence of KnownOutline
    top_height : float
        The object's top face above the table (m): outlines of parts within
        ``height_tolerance`` of it, whose convex hull's area is within ``area_tolerance``
        (a fraction) of the boundary's, are tried.
    boundary_xy : array, shape (n, 2)
        World (x, y) of its top face's boundary crossings and side faces' points.
    top_xy, table_xy : array, shape (m, 2)
        Of its top face's points, and of the table's seen around it.
    box : (centre (2,), yaw, length, width)
        The free box measured from the same points.
    margin, max_score : float
        An outline is taken when its score is within ``margin`` (m) of the box's, or
        below, and at most ``max_score``.
    """
    if len(boundary_xy) < 8 or len(top_xy) < 8:
        return None
    # The convex hull's area tells parts apart cheaply (a cylinder from a box twice its size).
    area = _hull_area(boundary_xy)
    candidates = [shape for shape in known if abs(shape.height - top_height) <= height_tolerance
                  and abs(area / _hull_area(shape.outline) - 1.0) <= area_tolerance]
    if not candidates:
        return None
    points = _Points(_subsample(boundary_xy, _MAX_POINTS), _subsample(top_xy, _MAX_POINTS),
                     _subsample(table_xy, _MAX_POINTS))
    centre, yaw, length, width = box
    rectangle = box_outline("box", (length, width, top_height)).outline
    box_score = float(outline_score(points.residuals(rectangle, np.array([centre[0], centre[1], yaw])),
                                    len(points.boundary)))
    best = None
    top_centre = top_xy.mean(axis=0)
    for shape in candidates:
        pose, score = _fit(points, shape.rough, top_centre, np.asarray(centre, dtype=float), yaw)
        if score <= max_score and score <= box_score + margin and (best is None or score < best.score):
            best = OutlineMatch(shape=shape, pose=pose, score=score, box_score=box_score)
    return best
