"""Parts of known outline: an extruded polygon, its pose on the table, and its geometry.

A catalogue part given by a mesh (a cylinder, an L-bracket) is seen from the head camera
as the extrusion of its top-view outline (a counter-clockwise polygon in the part frame,
whose origin is the centre of the part's bounding box) up to its height. What the fits
need of that polygon is here: its pose in the world (x, y, yaw: the part frame's origin
and the turn of its x axis), exact signed distances of points to it (non-convex outlines
included), a cover by convex pieces (for ray casting), which of its edges lie on its
convex hull (the side faces nothing of the part can hide from a camera above), and a
coarser copy of a polygon of many vertices for the steps that need less. The yaw a part
reports is canonical modulo its rotational symmetry (:func:`workcell.objects.canonical_box`
with its ``yaw_symmetry``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workcell.polygons import convex_pieces

__all__ = ["KnownOutline", "FINE_TOLERANCE", "COARSE_TOLERANCE", "known_outlines", "box_outline", "posed_outline",
           "signed_distance", "squared_segment_distances", "piece_slabs", "rays_through", "convex_pieces",
           "hull_edges", "simplified"]


# How far (m) the outline the image fits use may stray from the catalogue's (a twentieth
# of a colour pixel: a cylinder's 128 sides become 64), and the coarse one.
FINE_TOLERANCE = 0.00005
COARSE_TOLERANCE = 0.0005


@dataclass(frozen=True, kw_only=True)
class KnownOutline:
    """A part that perception recognises by its outline.

    Attributes
    ----------
    name : str
        The catalogue part (the first of the parts with this outline and height).
    outline : array, shape (k, 2)
        Counter-clockwise polygon in the part frame (m): the catalogue's, less the
        vertices it can spare within ``FINE_TOLERANCE``.
    height : float
        Of the part's top face above the table (m).
    yaw_symmetry : int
        Order of the part's rotational symmetry about z: 0 continuous (a cylinder), 1
        none, 2 or 4.
    size : array, shape (3,)
        The part's bounding box in its frame (m): what it reports as its size.
    pieces : list of array
        Index arrays into ``outline``: convex polygons whose union is the outline.
    on_hull : array, shape (k,), bool
        Edge ``i`` (from vertex ``i`` to ``i + 1``) lies on the outline's convex hull.
    coarse : KnownOutline or None
        The same part with its outline simplified to within ``COARSE_TOLERANCE`` (a
        cylinder's polygon of many vertices, fewer): for the steps that only need a
        pose to about a millimetre (recognition, the depth fit, choosing pixels). None
        where the outline has no vertex to spare.
    """

    name: str
    outline: NDArray[np.float64]
    height: float
    yaw_symmetry: int
    size: NDArray[np.float64]
    pieces: list[NDArray[np.intp]] = field(repr=False)
    on_hull: NDArray[np.bool_] = field(repr=False)
    coarse: "KnownOutline | None" = field(default=None, repr=False)

    @staticmethod
    def of(name: str, outline, height: float, yaw_symmetry: int, size=None) -> "KnownOutline":
        """The record of a part with ``outline`` (k, 2), in either order round."""
        polygon = simplified(np.asarray(outline, dtype=float), FINE_TOLERANCE)
        if _area(polygon) < 0:
            polygon = polygon[::-1].copy()
        if size is None:
            size = np.r_[polygon.max(axis=0) - polygon.min(axis=0), height]
        simple = simplified(polygon, COARSE_TOLERANCE)
        coarse = None if len(simple) == len(polygon) else KnownOutline.of(name, simple, height, yaw_symmetry, size)
        return KnownOutline(name=name, outline=polygon, height=float(height), yaw_symmetry=int(yaw_symmetry),
                            size=np.asarray(size, dtype=float), pieces=convex_pieces(polygon),
                            on_hull=hull_edges(polygon), coarse=coarse)

    @property
    def rough(self) -> "KnownOutline":
        """:attr:`coarse`, or this outline where it has no vertex to spare."""
        return self if self.coarse is None else self.coarse

    @property
    def centroid(self) -> NDArray[np.float64]:
        """Area centroid of the outline in the part frame, shape (2,)."""
        p, q = self.outline, np.roll(self.outline, -1, axis=0)
        cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        return np.sum((p + q) * cross[:, None], axis=0) / (3.0 * np.sum(cross))


def known_outlines(parts: Mapping[str, Any]) -> tuple[KnownOutline, ...]:
    """The :class:`KnownOutline` of every catalogue part (``PartSpec`` by name) that is not
    a box, one per distinct outline and height."""
    out: list[KnownOutline] = []
    for spec in parts.values():
        if spec.shape == "box":
            continue
        shape = KnownOutline.of(spec.name, spec.outline, float(spec.size[2]), spec.yaw_symmetry, spec.size)
        if not any(_same(shape, other) for other in out):
            out.append(shape)
    return tuple(out)


def box_outline(name: str, size, yaw_symmetry: int | None = None) -> KnownOutline:
    """A box of ``size`` (l, w, h) as a four-corner outline (symmetry 2, or 4 when square)."""
    half = np.asarray(size[:2], dtype=float) / 2
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half
    if yaw_symmetry is None:
        yaw_symmetry = 4 if math.isclose(half[0], half[1]) else 2
    return KnownOutline.of(name, corners, float(size[2]), yaw_symmetry, size)


def _same(a: KnownOutline, b: KnownOutline) -> bool:
    return (a.outline.shape == b.outline.shape and np.allclose(a.outline, b.outline, atol=1e-6)
            and math.isclose(a.height, b.height, abs_tol=1e-6))


def posed_outline(outline: NDArray[np.float64], poses) -> NDArray[np.float64]:
    """World (x, y) of the outline's vertices, shape (..., k, 2), at ``poses`` (..., 3+)
    as (x, y, yaw, ...)."""
    poses = np.asarray(poses, dtype=float)
    c, s = np.cos(poses[..., 2])[..., None], np.sin(poses[..., 2])[..., None]
    x, y = outline[:, 0], outline[:, 1]
    return np.stack([poses[..., 0:1] + c * x - s * y, poses[..., 1:2] + s * x + c * y], axis=-1)


def squared_segment_distances(points: NDArray[np.float64], a: NDArray[np.float64],
                              b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Squared distances, shape (..., s, n), of ``points`` (n, 2) from segments from
    ``a`` to ``b``, each shape (..., s, 2)."""
    ax, ay = a[..., 0, None], a[..., 1, None]
    ex, ey = b[..., 0, None] - ax, b[..., 1, None] - ay
    wx, wy = points[:, 0] - ax, points[:, 1] - ay
    t = np.clip((wx * ex + wy * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
    wx -= t * ex
    wy -= t * ey
    return wx * wx + wy * wy


def signed_distance(points: NDArray[np.float64], polygons: NDArray[np.float64], nearest: bool = False):
    """Exact signed distance of ``points`` (n, 2) to simple polygons ``polygons``
    (..., k, 2), shape (..., n): the distance to the nearest edge, negative inside
    (even-odd rule); with ``nearest``, also the index of that edge, shape (..., n)."""
    after = np.roll(polygons, -1, axis=-2)
    squared = squared_segment_distances(points, polygons, after)  # (..., k, n)
    # Even-odd: edges that straddle the point's horizontal line to the right of it.
    ay, by = polygons[..., 1, None], after[..., 1, None]
    ax, bx = polygons[..., 0, None], after[..., 0, None]
    straddle = (ay > points[:, 1]) != (by > points[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        right = points[:, 0] < ax + (points[:, 1] - ay) * (bx - ax) / (by - ay)
    inside = np.count_nonzero(straddle & right, axis=-2) % 2 == 1
    if nearest:
        edge = np.argmin(squared, axis=-2)
        distance = np.sqrt(np.take_along_axis(squared, edge[..., None, :], axis=-2)[..., 0, :])
        return np.where(inside, -distance, distance), edge
    distance = np.sqrt(np.min(squared, axis=-2))
    return np.where(inside, -distance, distance)


def piece_slabs(origin, rays, polygons, height: float, table_z: float):
    """Where each ray enters and leaves convex prisms standing on the table.

    Parameters
    ----------
    origin : array, shape (3,)
    rays : array, shape (n, 3)
        World directions, scaled to unit camera depth.
    polygons : array, shape (p, m, 2)
        Counter-clockwise convex polygons, world (x, y): one prism per pose.

    Returns
    -------
    near, far : arrays, shape (p, n)
        Camera depth at which each ray is inside every slab (the side faces' half-spaces,
        and between the table and the top face), and leaves one: the ray passes through
        the prism where ``far > near`` (as ``_box_slabs`` of
        :mod:`workcell.perception.depth_fit` for a box).
    """
    edges = np.roll(polygons, -1, axis=1) - polygons
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)  # outward, (p, m, 2)
    room = np.sum(normals * polygons, axis=-1) - normals @ origin[:2]  # (p, m)
    along = normals @ rays[:, :2].T  # (p, m, n)
    inverse = 1.0 / np.where(np.abs(along) < 1e-12, 1e-12, along)
    bound = room[..., None] * inverse
    near = np.max(np.where(along < 0, bound, -np.inf), axis=1)
    far = np.min(np.where(along < 0, np.inf, bound), axis=1)
    inverse_z = 1.0 / rays[:, 2]
    centre, spread = -(origin[2] - table_z - height / 2) * inverse_z, height / 2 * np.abs(inverse_z)
    return np.maximum(near, centre - spread), np.minimum(far, centre + spread)


def rays_through(shape: KnownOutline, origin, rays, poses, table_z: float) -> NDArray[np.float64]:
    """Whether each ray (n, 3) from ``origin`` passes through the part at each of
    ``poses`` (p, 3) on the table, shape (p, n)."""
    through = np.zeros((len(poses), len(rays)), dtype=bool)
    for piece in shape.pieces:
        near, far = piece_slabs(origin, rays, posed_outline(shape.outline[piece], poses), shape.height, table_z)
        through |= far > near
    return through


def simplified(polygon: NDArray[np.float64], tolerance: float) -> NDArray[np.float64]:
    """The vertices of a closed polygon (k, 2) that keep it within ``tolerance`` (m) of
    itself (Douglas-Peucker on the two chains between vertex 0 and the vertex farthest
    from it), in order."""
    far = int(np.argmax(np.sum((polygon - polygon[0]) ** 2, axis=1)))
    if far == 0:
        return polygon
    keep = np.zeros(len(polygon), dtype=bool)
    keep[[0, far]] = True
    chains = [np.arange(0, far + 1), np.r_[np.arange(far, len(polygon)), 0]]
    while chains:
        chain = chains.pop()
        if len(chain) < 3:
            continue
        a, b = polygon[chain[0]], polygon[chain[-1]]
        inner = polygon[chain[1:-1]]
        off = np.sqrt(squared_segment_distances(inner, a[None], b[None])[0])
        worst = int(np.argmax(off))
        if off[worst] > tolerance:
            keep[chain[worst + 1]] = True
            chains += [chain[:worst + 2], chain[worst + 1:]]
    return polygon[keep]


def _area(polygon: np.ndarray) -> float:
    """Signed area, positive counter-clockwise."""
    q = np.roll(polygon, -1, axis=0)
    return 0.5 * float(np.sum(polygon[:, 0] * q[:, 1] - q[:, 0] * polygon[:, 1]))


def hull_edges(polygon: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which edges of a counter-clockwise polygon (k, 2) lie on its convex hull: every
    vertex lies on or left of the edge's line. A side face on the hull that faces a
    camera cannot be hidden by the part itself."""
    k = len(polygon)
    out = np.zeros(k, dtype=bool)
    for i in range(k):
        a, b = polygon[i], polygon[(i + 1) % k]
        edge = b - a
        lateral = (polygon[:, 0] - a[0]) * edge[1] - (polygon[:, 1] - a[1]) * edge[0]
        out[i] = np.all(lateral <= 1e-9 * max(1.0, float(np.dot(edge, edge))) + 1e-12)
    return out
