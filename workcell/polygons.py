"""Top-view polygons of the parts on the table: convex pieces, footprints, overlap.

A part seen from above is its outline (:attr:`workcell.assembly.PartSpec.outline`, a
counter-clockwise polygon in the part's frame): a box's four corners, an L-bracket's six.
Two parts overlap only where their outlines do, so an L-bracket's notch is room for
another part. The overlap test is the separating-axis test of convex polygons, applied
piece by piece to the outlines' convex pieces (Hertel-Mehlhorn: ear-clipping triangles
merged across diagonals while convex); a box is one piece, its footprint's four corners
(:func:`workcell.objects.footprint_corners`), as before outlines were used.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from workcell.objects import footprint_corners, footprints_overlap
from workcell.poses import FloatVector

__all__ = ["convex_pieces", "part_footprints", "footprints_intersect", "footprints_gap", "boundary_distance"]


def _cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _convex(polygon: np.ndarray) -> bool:
    """Whether a counter-clockwise polygon (k, 2) turns left (or goes straight) everywhere."""
    k = len(polygon)
    return all(_cross(polygon[i - 1], polygon[i], polygon[(i + 1) % k]) >= -1e-12 for i in range(k))


def _triangles(polygon: np.ndarray) -> list:
    """Ear clipping of a simple counter-clockwise polygon (k, 2): vertex index triples."""
    left = list(range(len(polygon)))
    out = []
    while len(left) > 3:
        for i in range(len(left)):
            a, b, c = left[i - 1], left[i], left[(i + 1) % len(left)]
            if _cross(polygon[a], polygon[b], polygon[c]) <= 1e-15:
                continue  # reflex or straight: no ear
            if any(_cross(polygon[a], polygon[b], polygon[j]) >= 0 and _cross(polygon[b], polygon[c], polygon[j]) >= 0
                   and _cross(polygon[c], polygon[a], polygon[j]) >= 0 for j in left if j not in (a, b, c)):
                continue  # another vertex inside the ear
            out.append([a, b, c])
            del left[i]
            break
        else:
            raise ValueError("the outline is not a simple polygon")
    out.append(left)
    return out


def convex_pieces(polygon: NDArray[np.float64]) -> list[NDArray[np.intp]]:
    """Convex polygons (index arrays into the counter-clockwise ``polygon`` (k, 2), each
    counter-clockwise) whose union is the polygon: the polygon itself when convex, else
    its ear-clipping triangles merged across diagonals while convex (Hertel-Mehlhorn)."""
    if _convex(polygon):
        return [np.arange(len(polygon))]
    pieces = _triangles(polygon)
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                joined = _join(pieces[i], pieces[j])
                if joined is not None and _convex(polygon[joined]):
                    pieces[i] = joined
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [np.array(p) for p in pieces]


def _join(p: list, q: list):
    """The polygon of two counter-clockwise index loops that share one edge, or None."""
    for i in range(len(p)):
        a, b = p[i], p[(i + 1) % len(p)]
        for j in range(len(q)):
            if q[j] == b and q[(j + 1) % len(q)] == a:
                # Walk p from b round to a, then q from a round to b (shared edge left out).
                rest_p = [p[(i + 1 + n) % len(p)] for n in range(len(p))]  # b ... a
                rest_q = [q[(j + 2 + n) % len(q)] for n in range(len(q) - 2)]  # after a, before b
                return rest_p + rest_q
    return None


def part_footprints(spec, xy: FloatVector, yaw_deg: float) -> list[NDArray[np.float64]]:
    """The convex pieces of a part's outline where it lies (centre ``xy`` (2,), turned by
    ``yaw_deg``), each array shape (m, 2): a box's one footprint, a mesh part's outline
    cut into convex pieces (:func:`convex_pieces`)."""
    if spec.shape == "box":
        return [footprint_corners(xy, yaw_deg, spec.size)]
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    posed = np.asarray(xy, float) + np.asarray(spec.outline, float) @ np.array([[c, s], [-s, c]])
    return [posed[piece] for piece in convex_pieces(np.asarray(spec.outline, float))]


def footprints_intersect(a: list, b: list, tolerance: float = 1e-4) -> bool:
    """Whether two parts' footprints (lists of convex polygons, :func:`part_footprints`)
    overlap by more than ``tolerance`` (m): some piece of the one overlaps some piece of
    the other (:func:`workcell.objects.footprints_overlap`); touching is not overlapping."""
    return any(footprints_overlap(p, q, tolerance) for p in a for q in b)


def boundary_distance(point: FloatVector, polygon: NDArray[np.float64]) -> float:
    """Distance (m) of ``point`` (2,) to the nearest edge of ``polygon`` (k, 2)."""
    a = np.asarray(polygon, float)
    b = np.roll(a, -1, axis=0)
    edge = b - a
    t = np.clip(np.einsum("ij,ij->i", np.asarray(point, float) - a, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * edge - np.asarray(point, float), axis=1)))


def footprints_gap(a: list, b: list) -> float:
    """The gap (m) between two parts' footprints (lists of convex polygons,
    :func:`part_footprints`): 0 where they overlap, else the shortest distance from a
    corner of the one to an edge of the other."""
    gap = math.inf
    for p in a:
        for q in b:
            if footprints_overlap(p, q, 0.0):
                return 0.0
            gap = min(gap, *(boundary_distance(v, q) for v in p), *(boundary_distance(v, p) for v in q))
    return gap
