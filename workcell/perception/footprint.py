"""A box's footprint (centre, yaw, length, width) from its top face and side faces.

The top face's boundary is found at sub-pixel accuracy as the midpoint between the last
reliable top-face pixel and the first reliable pixel of another surface (unreliable
pixels: no depth, or on a depth step, as time-of-flight sensors give there), intersected
with the top-face plane, and a rectangle is fitted to those points by least squares with
its yaw refined; sides that face the camera are then located by the points of their
vertical faces. A boundary where the neighbouring surface is nearer the camera than the
top face is an occlusion: a side hidden more than seen is reported as uncertain, never
silently measured short, and put as far out as the top face reaches (a lower bound).
A pixel beyond the sensor's range is a farther surface: a top face seen against the
void past the table's far edge is seen there.

Also here: which pixels around an object a fit to the images may use (its own, the
table's around it, the dropped ones on its depth steps), and the fit of a rectangle of
known size to the boundary evidence (:func:`fit_known_box`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, spatial

from workcell.perception._morphology import dilate_cross, erode_cross
from workcell.perception.table import DepthImage, pixels_on_plane, ray_plane_depth

MIN_CROSSINGS = 8  # boundary crossings to fit a footprint to, at least

__all__ = ["MIN_CROSSINGS", "Boundary", "Footprint", "top_face_boundary", "fit_footprint", "uncertain_sides",
           "own_pixels", "fit_pixels", "dropped_pixels", "inside_box", "fit_known_box"]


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

    xy: np.ndarray
    scan: np.ndarray
    blind_xy: np.ndarray
    occluded: int

    @property
    def occluded_fraction(self) -> float:
        """Share of the boundary hidden by something nearer the camera."""
        return self.occluded / max(1, self.occluded + len(self.xy))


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

    centre: np.ndarray
    yaw: float
    length: float
    width: float
    offsets: np.ndarray
    evidence: list
    unmeasured: np.ndarray


def top_face_boundary(image: DepthImage, top: np.ndarray, top_plane: float, slope: tuple,
                      max_gap: int, offset: tuple) -> Boundary:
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
        T = top if axis == 1 else top.T
        O = other if axis == 1 else other.T
        N = nearer if axis == 1 else nearer.T
        ends = _run_ends(T, O, N, max_gap)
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


def fit_footprint(boundary: Boundary, face_xy: np.ndarray, top_xy: np.ndarray,
                  camera_xy: np.ndarray) -> Footprint:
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
    yaw, offsets, evidence = _refit_with_side_faces(boundary.xy, side, boundary.scan, yaw, offsets,
                                                    face_xy, camera_xy)
    unmeasured = _unmeasured_sides(evidence, boundary.blind_xy, yaw, offsets)
    # What little was seen of a hidden side may be its corners, or points of its
    # neighbours: the top face itself reaches at least as far.
    offsets = _bound_unseen_sides(offsets, yaw, top_xy, unmeasured)
    c, s_ = math.cos(yaw), math.sin(yaw)
    centre = np.array([[c, -s_], [s_, c]]) @ [(offsets[0] + offsets[1]) / 2, (offsets[2] + offsets[3]) / 2]
    length, width = offsets[0] - offsets[1], offsets[2] - offsets[3]
    return Footprint(centre=centre, yaw=yaw, length=length, width=width, offsets=offsets,
                     evidence=evidence, unmeasured=unmeasured)


def uncertain_sides(footprint: Footprint) -> list:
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
        return _spread_about_medians(*side_values(yaw), 4)

    yaw = _bounded_minimum(cost, yaw0 - math.radians(3), yaw0 + math.radians(3), xatol=1e-3)
    values, side = side_values(yaw)
    offsets = _group_medians(values, side, 4)[0]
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


def _bounded_minimum(cost, lower: float, upper: float, xatol: float, max_evaluations: int = 500) -> float:
    """The minimum in [``lower``, ``upper``] of a function of one float, ``cost``, by
    Brent's bounded method: scipy's ``minimize_scalar(method="bounded")`` step by step,
    its arithmetic in Python's floats (the same), without its numpy calls on scalars and
    its result object, which cost as much as the evaluations of a footprint's cost."""
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lower, upper
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    fx = cost(xf)
    evaluations = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # try a parabolic step
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (_sign(xm - xf) + ((xm - xf) == 0))
            else:
                golden = True
        if golden:  # a golden-section step
            e = a - xf if xf >= xm else b - xf
            rat = golden_mean * e
        x = xf + (_sign(rat) + (rat == 0)) * max(abs(rat), tol1)
        fu = cost(x)
        evaluations += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if evaluations >= max_evaluations:
            break
    return xf


def _sign(value: float) -> float:
    """-1.0, 0.0 or 1.0 as ``value``'s sign (numpy.sign of a float)."""
    return float((value > 0) - (value < 0))


def _group_medians(values: np.ndarray, groups: np.ndarray, n_groups: int) -> tuple:
    """The median of ``values`` (n,) in each group, shape (n_groups,) (NaN for an empty
    one); the values sorted by group then value, and their groups, shapes (n,); and
    each group's count, shape (n_groups,).

    ``groups`` (n,): each value's group, 0..n_groups - 1. One sort for all the groups
    (as np.median per group gives them: the mean of the two middle values when even).
    """
    order = np.lexsort((values, groups))
    ordered = values[order]
    counts = np.bincount(groups, minlength=n_groups)
    # Where each group's middle values lie, in Python's ints: a few groups, many calls.
    low, high, seen, start = [], [], [], 0
    for group, count in enumerate(counts.tolist()):
        if count:
            low.append(start + (count - 1) // 2)
            high.append(start + count // 2)
            seen.append(group)
        start += count
    medians = np.full(n_groups, np.nan)
    medians[seen] = 0.5 * (ordered[low] + ordered[high])
    return medians, ordered, groups[order], counts


def _median(values: np.ndarray) -> float:
    """``np.median(values)`` of ``values`` (n,), n > 0 (the mean of the two middle
    values when n is even), by one partition without its generality's overhead."""
    middle = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, middle)[middle])
    low, high = np.partition(values, (middle - 1, middle))[middle - 1:middle + 1]
    return float((low + high) / 2)


def _spread_about_medians(values: np.ndarray, groups: np.ndarray, n_groups: int) -> float:
    """Sum of squared deviations of ``values`` (n,) from their group's median, over the
    groups of two values or more (``groups`` (n,): 0..n_groups - 1)."""
    medians, ordered, ordered_groups, counts = _group_medians(values, groups, n_groups)
    if counts.min() > 1:
        deviation = ordered - medians[ordered_groups]
    else:
        counted = counts[ordered_groups] > 1
        deviation = ordered[counted] - medians[ordered_groups[counted]]
    return float(np.add.reduce(deviation * deviation))


def _dominant_yaw(points_2d: np.ndarray, bin_size: float = 0.0025) -> float:
    """Yaw in [0, 90) deg at which the points pile up most on lines along both axes.

    The boundary and side-face points of a box lie on four lines, two per axis: turned
    to the box's yaw, their projections on each axis bunch into two sharp peaks. The sum
    of squared histogram counts measures that, without assigning points to sides.
    """
    def sharpness(yaws: np.ndarray) -> np.ndarray:
        # Both axes of every yaw in one projection, (n, 2 angles), and each phase's
        # histograms in one count; squared counts summed in integers (exact, as before).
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


def _refit_with_side_faces(crossings_xy, crossing_side, scan, yaw, offsets, face_points,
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
                out[k] = _median(local[mine, k // 2])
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
        return _spread_about_medians(local_values(yaw_), side, 4)

    yaw = _bounded_minimum(cost, yaw - math.radians(2), yaw + math.radians(2), xatol=1e-3)
    # A side that nothing located stays NaN: bounded at the final yaw, not this start's.
    medians = _group_medians(local_values(yaw), side, 4)[0]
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


def _side_counts(xy: np.ndarray, centre, yaw: float, offsets) -> np.ndarray:
    """How many points lie nearest each side (+x, -x, +y, -y) of the fitted rectangle."""
    if len(xy) == 0:
        return np.zeros(4, dtype=int)
    local = _to_box_frame(xy, centre, yaw)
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


def own_pixels(component, top, xy, centre, yaw: float, size_lw, camera_xy,
               margin: float = 0.012, inside: float = 0.003) -> np.ndarray:
    """Which pixels of ``component`` (h, w) can be the box's own: within ``margin`` (m)
    of its rectangle (``xy``, shape (h, w, 2), world points), and, unless on the top
    face (``top``), not beyond (less ``inside``) a side that faces away from the camera:
    a box shows no face there, what is seen past the top's far edge is another surface.
    """
    local = _to_box_frame(xy, centre, yaw)
    camera_local = _to_box_frame(camera_xy, centre, yaw)
    half = np.asarray(size_lw) / 2
    own = component & np.all(np.abs(local) <= half + margin, axis=-1)
    for axis in (0, 1):
        for sign in (1.0, -1.0):
            if sign * camera_local[axis] < half[axis]:  # this side faces away
                own &= top | (sign * local[..., axis] < half[axis] - inside)
    return own


def fit_pixels(component, height, unreliable, labels, r0, c0, margin: int = 7, beyond=None):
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


def dropped_pixels(mine, dropped, others, r0, c0, margin: int = 3):
    """Pixels without depth, (rows, cols), within ``margin`` of the object's pixels
    ``mine`` and not of ``others``: the sensor drops pixels on depth steps, its
    silhouette."""
    near = dilate_cross(mine, margin)
    others = dilate_cross(others, margin)
    rows, cols = np.nonzero(dropped & near & ~others)
    return rows + r0, cols + c0


def _to_box_frame(xy: np.ndarray, centre, yaw: float) -> np.ndarray:
    """World (x, y) points, shape (..., 2), in the frame of a rectangle at centre, yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (xy - np.asarray(centre)) @ np.array([[c, -s], [s, c]])


def inside_box(xy: np.ndarray, centre, yaw: float, size_lw, margin: float) -> np.ndarray:
    """Which points (..., 2) lie inside the rectangle grown by ``margin``."""
    local = _to_box_frame(xy, centre, yaw)
    half = np.asarray(size_lw) / 2 + margin
    return np.all(np.abs(local) <= half, axis=-1)


def fit_known_box(evidence_xy: np.ndarray, size_lw, centre0, yaw0: float):
    """Centre (2,) and yaw of a rectangle of known size that best fits boundary points.

    Robust least squares (scipy, soft-L1 loss at 2 mm) on each point's distance to the
    rectangle's outline, from the measured pose and from it turned by 90 degrees (a
    near-square footprint may have been measured with length and width swapped).
    """
    half = np.asarray(size_lw, dtype=float) / 2

    def residuals(p):
        local = _to_box_frame(evidence_xy, p[:2], p[2])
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
