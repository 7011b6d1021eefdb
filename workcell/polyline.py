"""Polylines: which points of a path matter most, by Ramer-Douglas-Peucker.

The selection of similar demos resamples sub-paths to a fixed number of points with it
(:mod:`lfd.selection`), and planning keeps the waypoints where an adapted path bends
(:mod:`verify.trajectory`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rdp_importance", "rdp_importances"]

_FLAT = 1e-12  # a segment this close to its chord is split in the middle


def rdp_importance(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every point's RDP importance: the largest tolerance at which RDP still keeps it.

    RDP splits a segment at its point farthest from the chord (distance to the chord
    segment, in the space of ``points``); a point is kept at tolerance ``eps`` when it
    and every split above it are farther than ``eps``. Its importance is therefore the
    smallest split distance on its way down the tree (ends: infinite). The tree is
    built level by level, all segments of a level in one vectorised pass; a segment
    that lies on its chord is split in its middle, which keeps the tree shallow.

    Parameters
    ----------
    points : array, shape (n, dim)

    Returns
    -------
    importance : array, shape (n,)
    depth : array of int, shape (n,)
        The level at which each point was split off (ends: 0).
    """
    points = np.asarray(points, dtype=float)
    return _rdp_tree(points, np.array([0]), np.array([len(points) - 1]))


def rdp_importances(polylines: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`rdp_importance` of several polylines at once, their points concatenated.

    One tree per polyline, all of them built together, a level of every tree in one
    vectorised pass: the same values as one call per polyline, in far fewer passes.

    Parameters
    ----------
    polylines : list of array, shape (n_i, dim)
        At least one; the same ``dim`` for all.

    Returns
    -------
    importance : array, shape (sum n_i,)
        Polyline after polyline, in their order.
    depth : array of int, shape (sum n_i,)
    starts : array of int, shape (len(polylines),)
        Where each polyline's points begin in ``importance`` and ``depth``.
    """
    lengths = np.array([len(p) for p in polylines])
    starts = np.cumsum(lengths) - lengths
    points = np.concatenate([np.asarray(p, dtype=float) for p in polylines])
    importance, depth = _rdp_tree(points, starts, starts + lengths - 1)
    return importance, depth, starts


def _rdp_tree(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Importance and depth of every point, shapes (n,), for the trees over segments
    ``points[lo[k]: hi[k] + 1]`` (disjoint; the points outside them stay infinite, 0)."""
    n = len(points)
    importance = np.full(n, np.inf)
    depth = np.zeros(n, dtype=int)
    cap = np.full(len(lo), np.inf)
    # Work space for every level's (inner points, dim) arrays: made once, because fresh
    # arrays of this size per level cost more in page faults than the arithmetic.
    offset, scratch = np.empty_like(points), np.empty_like(points)
    level = 0
    while len(lo):
        level += 1
        inner = hi - lo - 1
        keep = inner > 0
        if not keep.all():
            lo, hi, cap, inner = lo[keep], hi[keep], cap[keep], inner[keep]
        if not len(lo):
            break
        split, farthest = _split_points(points, lo, hi, inner=inner, offset=offset, scratch=scratch)
        value = np.minimum(farthest, cap)
        importance[split] = value
        depth[split] = level
        lo, hi, cap = np.concatenate((lo, split)), np.concatenate((split, hi)), np.concatenate((value, value))
    return importance, depth


def _split_points(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, inner: np.ndarray,
                  offset: np.ndarray, scratch: np.ndarray) -> tuple:
    """Where RDP splits each segment and its distance there, shapes (n_segments,).

    The first of the inner points farthest from the chord segment; the middle when all
    lie on it. The per-segment start, chord and chord length are made once and
    repeated to the segment's points; ``offset`` and ``scratch``, shape (n, dim), are
    overwritten (their first ``inner.sum()`` rows).
    """
    first = np.cumsum(inner) - inner
    segment = np.repeat(np.arange(len(lo)), inner)
    index = np.arange(len(segment)) + np.repeat(lo + 1 - first, inner)
    offset, chord = offset[:len(index)], scratch[:len(index)]
    start = points.take(lo, axis=0)
    segment_chord = points.take(hi, axis=0) - start
    length2 = np.einsum("ij,ij->i", segment_chord, segment_chord)
    length2 = np.where(length2 > 0, length2, 1.0)
    # mode="clip" (the indices are valid): take into out= without an extra buffered copy
    points.take(index, axis=0, out=offset, mode="clip")
    offset -= start.take(segment, axis=0, out=chord, mode="clip")  # chord's rows lent to the starts
    segment_chord.take(segment, axis=0, out=chord, mode="clip")
    s = np.einsum("ij,ij->i", offset, chord)
    s /= length2.take(segment)
    np.clip(s, 0.0, 1.0, out=s)
    chord *= s[:, None]
    offset -= chord  # the residual: offset from the nearest point of the chord segment
    distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    farthest = np.maximum.reduceat(distance, first)
    split = np.minimum.reduceat(np.where(distance >= farthest.take(segment), index, len(points)), first)
    flat = farthest <= _FLAT
    split[flat] = (lo[flat] + hi[flat]) // 2
    return split, farthest
