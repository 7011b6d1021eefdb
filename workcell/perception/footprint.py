"""A box's footprint (centre, yaw, length, width) from its top face and side faces.

A rectangle is fitted by least squares, its yaw refined, to the top face's boundary
crossings (:mod:`workcell.perception.top_face_boundary`: sub-pixel, on the top-face
plane); sides that face the camera are then located by the points of their vertical
faces. A side hidden more than seen (an occluder nearer the camera than the top face)
is reported as uncertain, never silently measured short, and put as far out as the top
face reaches (a lower bound).

The steps: the yaw search (:func:`_dominant_yaw`, then refined), the assignment of the
boundary points to the sides (:func:`_rectangle_fit`), the refit on the side faces'
points (:func:`_refit_with_side_faces`), which sides stay unmeasured; and the fit of a
rectangle of known size to the boundary evidence (:func:`fit_known_box`). Which pixels
a fit to the images may use is :mod:`workcell.perception.box_pixels`'s job.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, spatial

from workcell.perception._brent import bounded_minimum
from workcell.perception._medians import group_medians, median, spread_about_medians
from workcell.perception.box_pixels import to_box_frame
from workcell.perception.top_face_boundary import Boundary
from workcell.poses import FloatVector

__all__ = ["Footprint", "fit_footprint", "uncertain_sides", "fit_known_box"]


@dataclass(frozen=True)
class Footprint:
    """A rectangle fitted to a box's boundary and side-face points.

    Attributes
    ----------
    centre : array, shape (2,)
        World (x, y).
    yaw : float
        Rad, of the box frame's x axis (not canonical).
    length, width : float
        Along the box frame's x and y (m); not ordered.
    offsets : array, shape (4,)
        The sides +x, -x, +y, -y, along the axes of the box frame turned by ``yaw`` about
        the world origin.
    evidence : list of array
        Per side, shape (n_k, 2): the world (x, y) points that located it.
    unmeasured : array, shape (4,), bool
        The sides that more of their boundary hid than showed (or nothing showed): put
        at least as far out as the top face reaches, a lower bound.
    """

    centre: NDArray[np.float64]
    yaw: float
    length: float
    width: float
    offsets: NDArray[np.float64]
    evidence: list[NDArray[np.float64]]
    unmeasured: NDArray[np.bool_]


def fit_footprint(boundary: Boundary, face_xy: NDArray[np.float64], top_xy: NDArray[np.float64],
                  camera_xy: NDArray[np.float64]) -> Footprint:
    """The rectangle that the boundary crossings and the side faces' points locate.

    Parameters
    ----------
    face_xy : array, shape (n, 2)
        World (x, y) of the object's side-face pixels.
    top_xy : array, shape (m, 2)
        World (x, y) of its top-face pixels: bounds for a side that nothing located.
    camera_xy : array, shape (2,)
        The camera's world (x, y).
    """
    yaw0 = _dominant_yaw(np.vstack([boundary.xy, face_xy]))
    yaw, offsets, side = _rectangle_fit(boundary.xy, yaw0, top_xy)
    # A side that no crossing located is bounded by the top face for the refit too,
    # which needs all four sides to tell a side's points from its neighbours'.
    offsets = _bound_unseen_sides(offsets, yaw, top_xy)
    # Sides that face the camera show their vertical face: its points locate the
    # edge better than the top face's boundary, which the face's top rows blur.
    yaw, offsets, evidence = _refit_with_side_faces(boundary.xy, side, boundary.scan, yaw=yaw, offsets=offsets,
                                                    face_points=face_xy, camera_xy=camera_xy)
    unmeasured = _unmeasured_sides(evidence, boundary.blind_xy, yaw, offsets)
    # What little was seen of a hidden side may be its corners, or points of its
    # neighbours: the top face itself reaches at least as far. So it does where a side
    # that few crossings located (a short end) was put inside the top face seen.
    offsets = _bound_unseen_sides(offsets, yaw, top_xy, unmeasured | _inside_top_face(offsets, yaw, top_xy))
    c, s_ = math.cos(yaw), math.sin(yaw)
    centre = np.array([[c, -s_], [s_, c]]) @ [(offsets[0] + offsets[1]) / 2, (offsets[2] + offsets[3]) / 2]
    length, width = offsets[0] - offsets[1], offsets[2] - offsets[3]
    return Footprint(centre=centre, yaw=yaw, length=length, width=width, offsets=offsets,
                     evidence=evidence, unmeasured=unmeasured)


def uncertain_sides(footprint: Footprint) -> list[str]:
    """What a footprint leaves uncertain (any of "length", "width", "position", "yaw";
    empty when every side was measured)."""
    unmeasured = footprint.unmeasured
    return _uncertain_axes(unmeasured) if np.any(unmeasured) else []


def _unmeasured_sides(evidence: list, blind_xy: np.ndarray, yaw: float, offsets: np.ndarray) -> np.ndarray:
    """Which sides (+x, -x, +y, -y), shape (4,), bool, are unmeasured: nothing located
    them (``evidence``, per side shape (n_k, 2)), or at least as many of the top face's
    blind run ends ``blind_xy`` (m, 2) lie nearest them as points located them (and
    two or more)."""
    counts = np.array([len(e) for e in evidence])
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([[c, -s], [s, c]]) @ [(offsets[0] + offsets[1]) / 2, (offsets[2] + offsets[3]) / 2]
    blind_counts = _side_counts(blind_xy, centre, yaw, offsets)
    return (counts == 0) | (blind_counts >= np.maximum(2, counts))


def _rectangle_fit(points_2d: np.ndarray, yaw0: float, top_xy: np.ndarray):
    """Least-squares rectangle through boundary points, shape (n, 2).

    Each point is given to the side it is nearest, relative to the extent of the
    rectangle, which the top face's points ``top_xy``, shape (m, 2), span as well as
    the boundary points: the top face lies inside the footprint. From the boundary
    points alone, a side seen without its opposite (hidden, or against no data) would
    be split between the two, a rectangle of no width.

    Returns the yaw, the offsets of the four sides (+x, -x, +y, -y of the box frame, along
    its axes; NaN for a side given no point) and the side each point was given to (0..3).
    """
    n = len(points_2d)
    # Only the top face's extent counts, at every yaw tried: its convex hull's corners
    # have it. Those after the boundary points: one product turns both.
    both = np.vstack([points_2d, _hull_corners(top_xy)])

    def side_values(yaw):
        """Each point's value along its side's axis, shape (n,), and its side (0..3)."""
        c, s = math.cos(yaw), math.sin(yaw)
        turned = both @ np.array([[c, -s], [s, c]])
        high, low = turned.max(axis=0), turned.min(axis=0)
        local = turned[:n]
        centre = 0.5 * (high + low)
        rel = local - centre
        half = np.maximum(0.5 * (high - low), 1e-6)
        # Each point belongs to the side it is nearest to, relative to the extent (of
        # two as near, the x side: numpy's argmax).
        score = np.abs(rel) / half
        along_y = score[:, 1] > score[:, 0]
        side = 2 * along_y + (np.where(along_y, rel[:, 1], rel[:, 0]) < 0)
        return np.where(along_y, local[:, 1], local[:, 0]), side

    def cost(yaw):
        return spread_about_medians(*side_values(yaw), 4)

    yaw = bounded_minimum(cost, yaw0 - math.radians(3), yaw0 + math.radians(3), xatol=1e-3)
    values, side = side_values(yaw)
    offsets = group_medians(values, side, 4)[0]
    return yaw, offsets, side


def _hull_corners(xy: np.ndarray) -> np.ndarray:
    """The corners, shape (k, 2), of the convex hull of points ``xy`` (n, 2): where
    their extent along any direction is reached; all the points where they span no area."""
    if len(xy) < 4:
        return xy
    try:
        return xy[spatial.ConvexHull(xy).vertices]
    except spatial.QhullError:  # on one line
        return xy


def _dominant_yaw(points_2d: np.ndarray, bin_size: float = 0.0025) -> float:
    """Yaw in [0, 90) deg at which the points pile up most on lines along both axes.

    The boundary and side-face points of a box lie on four lines, two per axis: turned
    to the box's yaw, their projections on each axis bunch into two sharp peaks. The sum
    of squared histogram counts measures that, without assigning points to sides.
    """
    def sharpness(yaws: np.ndarray) -> np.ndarray:
        # Both axes of every yaw in one projection, (n, 2 angles), and each phase's
        # histograms in one count; squared counts summed in integers (exact).
        angles = np.concatenate([yaws, yaws + math.pi / 2])
        projection = points_2d @ np.stack([np.cos(angles), np.sin(angles)])
        scaled = (projection - projection.min(axis=0)) / bin_size
        total = np.zeros(len(angles), dtype=np.int64)
        for phase in (0.0, 0.5):  # two bin phases, so that a peak split by a bin edge counts
            bins = np.floor(scaled + phase).astype(np.int64)
            width = int(bins.max()) + 1
            bins += np.arange(len(angles)) * width
            counts = np.bincount(bins.ravel(), minlength=len(angles) * width).reshape(len(angles), width)
            total += np.einsum("ij,ij->i", counts, counts)
        return (total[:len(yaws)] + total[len(yaws):]).astype(float)

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    best = coarse[int(np.argmax(sharpness(coarse)))]
    fine = best + np.radians(np.arange(-1.5, 1.51, 0.1))
    return float(fine[int(np.argmax(sharpness(fine)))])


def _refit_with_side_faces(crossings_xy, crossing_side, scan, *, yaw, offsets, face_points,
                           camera_xy):
    """Refit the rectangle on unbiased evidence: side-face points for the sides that face
    the camera, top-face boundary crossings for the sides that face away.

    The top face's boundary on a camera-facing side is blurred outwards by the side
    face's top rows, whose heights lie within noise of the top; the side face itself,
    well below the top, locates that edge exactly. ``face_points``, shape (n, 2): world
    (x, y) of the object's pixels between 20% and 85% of its height.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    camera_local = camera_xy @ R
    facing = [((1.0 if k % 2 == 0 else -1.0) * (camera_local[k // 2] - offsets[k])) > 0 for k in range(4)]
    local = face_points @ R
    out = offsets.copy()
    groups = {}
    for _ in range(3):  # assignment and offsets sharpen each other
        distance = np.full((len(local), 4), np.inf)
        for k in range(4):
            if facing[k]:
                distance[:, k] = np.abs(local[:, k // 2] - out[k])
        nearest = np.argmin(distance, axis=1)
        groups = {}
        for k in range(4):
            other = 1 - k // 2
            lo, hi = out[2 * other + 1], out[2 * other]
            mine = facing[k] & (nearest == k) & (distance[:, k] < 0.025) \
                & (local[:, other] > lo + 0.006) & (local[:, other] < hi - 0.006)
            if np.count_nonzero(mine) >= 12:
                groups[k] = face_points[mine]
                out[k] = median(local[mine, k // 2])
    crossing_local = crossings_xy @ R
    scan_local = scan @ R
    for k in range(4):
        if k in groups:
            continue
        axis, other = k // 2, 1 - k // 2
        lo, hi = out[2 * other + 1], out[2 * other]
        # Crossings away from the corners, from scans that ran across the side.
        usable = (crossing_side == k) & (crossing_local[:, other] > lo + 0.004) \
            & (crossing_local[:, other] < hi - 0.004) & (np.abs(scan_local[:, axis]) > 0.5)
        if np.count_nonzero(usable) < 3:
            usable = crossing_side == k
        groups[k] = crossings_xy[usable]
    points = np.vstack([groups[k] for k in range(4)])  # (n, 2), side by side
    side = np.repeat(np.arange(4), [len(groups[k]) for k in range(4)])
    across_y = side >= 2  # the sides +y, -y are located along the box frame's y axis

    def local_values(yaw_):
        c_, s_ = math.cos(yaw_), math.sin(yaw_)
        return np.where(across_y, points @ np.array([-s_, c_]), points @ np.array([c_, s_]))

    def cost(yaw_):
        return spread_about_medians(local_values(yaw_), side, 4)

    yaw = bounded_minimum(cost, yaw - math.radians(2), yaw + math.radians(2), xatol=1e-3)
    # A side that nothing located stays NaN: bounded at the final yaw, not this start's.
    medians = group_medians(local_values(yaw), side, 4)[0]
    return yaw, medians, [groups[k] for k in range(4)]


def _bound_unseen_sides(offsets, yaw: float, top_xy: np.ndarray, unseen=None) -> np.ndarray:
    """Side offsets (+x, -x, +y, -y of the box frame), shape (4,), with any side that
    no evidence located (NaN), or that ``unseen`` (4,), bool, marks, put at least as
    far out as the farthest top-face point ``top_xy`` (n, 2) that way: a lower bound,
    so that the centre and size stay defined and the footprint covers what was seen."""
    unseen = np.isnan(offsets) if unseen is None else unseen | np.isnan(offsets)
    if not np.any(unseen):
        return offsets
    c, s = math.cos(yaw), math.sin(yaw)
    local = top_xy @ np.array([[c, -s], [s, c]])
    reach = [np.fmax(offsets[0], local[:, 0].max()), np.fmin(offsets[1], local[:, 0].min()),
             np.fmax(offsets[2], local[:, 1].max()), np.fmin(offsets[3], local[:, 1].min())]
    return np.where(unseen, reach, offsets)


# m: a side the top face's pixels reach farther beyond than this was located wrong (the
# top face's boundary blurs outward by about a pixel, 2-3 mm, on a camera-facing side).
_TOP_BEYOND_M = 0.004


def _inside_top_face(offsets, yaw: float, top_xy: np.ndarray) -> np.ndarray:
    """Which sides (+x, -x, +y, -y), shape (4,), bool, the top face's points ``top_xy``
    (n, 2) reach more than :data:`_TOP_BEYOND_M` beyond (by their third farthest point:
    a stray pixel is no face)."""
    if len(top_xy) < 3:
        return np.zeros(4, dtype=bool)
    c, s = math.cos(yaw), math.sin(yaw)
    local = top_xy @ np.array([[c, -s], [s, c]])
    x, y = np.sort(local[:, 0]), np.sort(local[:, 1])
    beyond = np.array([x[-3] - offsets[0], offsets[1] - x[2], y[-3] - offsets[2], offsets[3] - y[2]])
    return np.nan_to_num(beyond, nan=0.0) > _TOP_BEYOND_M


def _side_counts(xy: np.ndarray, centre, yaw: float, offsets) -> np.ndarray:
    """How many points lie nearest each side (+x, -x, +y, -y) of the fitted rectangle."""
    if len(xy) == 0:
        return np.zeros(4, dtype=int)
    local = to_box_frame(xy, centre, yaw)
    half = np.array([offsets[0] - offsets[1], offsets[2] - offsets[3]]) / 2
    distance = np.stack([np.abs(local[:, 0] - half[0]), np.abs(local[:, 0] + half[0]),
                         np.abs(local[:, 1] - half[1]), np.abs(local[:, 1] + half[1])], axis=1)
    return np.bincount(np.argmin(distance, axis=1), minlength=4)


def _uncertain_axes(unmeasured) -> list:
    """What unmeasured sides (+x, -x, +y, -y) leave uncertain."""
    out = {"position"}
    if unmeasured[0] or unmeasured[1]:
        out.add("length")
    if unmeasured[2] or unmeasured[3]:
        out.add("width")
    if unmeasured.sum() >= 3:
        out.add("yaw")
    return sorted(out)


def fit_known_box(evidence_xy: NDArray[np.float64], size_lw: FloatVector, centre0: FloatVector,
                  yaw0: float) -> tuple[NDArray[np.float64], float]:
    """Centre (2,) and yaw of a rectangle of known size that best fits boundary points.

    Robust least squares (scipy, soft-L1 loss at 2 mm) on each point's distance to the
    rectangle's outline, from the measured pose and from it turned by 90 degrees (a
    near-square footprint may have been measured with length and width swapped).
    """
    half = np.asarray(size_lw, dtype=float) / 2

    def residuals(p):
        local = to_box_frame(evidence_xy, p[:2], p[2])
        outside = np.maximum(np.abs(local) - half, 0.0)
        inside = np.min(half - np.abs(local), axis=1)
        return np.where(np.any(outside > 0, axis=1), np.linalg.norm(outside, axis=1), inside)

    def jacobian(p):
        return _forward_differences(residuals, p)

    best = None
    for turn in (0.0, math.pi / 2):
        fit = optimize.least_squares(residuals, [centre0[0], centre0[1], yaw0 + turn], jac=jacobian,
                                     loss="soft_l1", f_scale=0.002)
        if best is None or fit.cost < best.cost:
            best = fit
    assert best is not None  # the loop fits at least once
    return best.x[:2], float(best.x[2])


_FORWARD_STEP = np.finfo(float).eps ** 0.5  # relative


def _forward_differences(residuals, p: np.ndarray) -> np.ndarray:
    """The Jacobian, shape (m, n), of ``residuals`` (m,) at ``p`` (n,) by forward
    differences, exactly as scipy's least_squares takes it by default ('2-point':
    a step of sqrt(eps) relative, at least absolute, the step as represented), without
    the general machinery that cost it more than the differences themselves."""
    f0 = residuals(p)
    step = _FORWARD_STEP * ((p >= 0).astype(float) * 2 - 1) * np.maximum(1.0, np.abs(p))
    columns = []
    for i in range(len(p)):
        probe = p.copy()
        probe[i] = p[i] + step[i]
        columns.append((residuals(probe) - f0) / ((p[i] + step[i]) - p[i]))
    return np.stack(columns, axis=1)
