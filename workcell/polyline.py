"""Polylines: which points of a path matter most, by Ramer-Douglas-Peucker.

The selection of similar demos resamples sub-paths to a fixed number of points with it
(:mod:`lfd.selection`), and planning keeps the waypoints where an adapted path bends
(:mod:`verify.trajectory`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["rdp_importance"]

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
    n = len(points)
    importance = np.full(n, np.inf)
    depth = np.zeros(n, dtype=int)
    lo, hi, cap = np.array([0]), np.array([n - 1]), np.array([np.inf])
    level = 0
    while len(lo):
        level += 1
        inner = hi - lo - 1
        keep = inner > 0
        if not keep.all():
            lo, hi, cap, inner = lo[keep], hi[keep], cap[keep], inner[keep]
        if not len(lo):
            break
        segment = np.repeat(np.arange(len(lo)), inner)
        first = np.cumsum(inner) - inner
        index = np.arange(len(segment)) - first[segment] + lo[segment] + 1
        a = points[lo][segment]
        chord = points[hi][segment] - a
        offset = points[index] - a
        length2 = np.einsum("ij,ij->i", chord, chord)
        s = np.clip(np.einsum("ij,ij->i", offset, chord) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        residual = offset - s[:, None] * chord
        distance = np.sqrt(np.einsum("ij,ij->i", residual, residual))
        farthest = np.maximum.reduceat(distance, first)
        split = np.minimum.reduceat(np.where(distance >= farthest[segment], index, n), first)
        flat = farthest <= _FLAT
        split[flat] = (lo[flat] + hi[flat]) // 2
        value = np.minimum(farthest, cap)
        importance[split] = value
        depth[split] = level
        lo, hi, cap = np.concatenate((lo, split)), np.concatenate((split, hi)), np.concatenate((value, value))
    return importance, depth
