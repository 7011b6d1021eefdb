"""A part of known outline fitted to the depth image: analysis by synthesis.

As :mod:`workcell.perception.depth_fit` does for boxes, with the box replaced by the
extrusion of the part's outline: each convex piece of the outline
(:attr:`~workcell.perception.outline.KnownOutline.pieces`) is a slab per edge (a
half-space bounded by the side face's plane) and one between the table and the top
face; a ray sees the first piece it passes through. The silhouette is soft in the same
measure (the chord a ray runs inside the part, negative for a miss), and the dropped
pixels on the depth steps pull the outline's exact signed distance to zero.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import special

from workcell.perception.depth_fit import DepthEvidence, depth_evidence, fit_to_depth
from workcell.perception.outline import KnownOutline, piece_slabs, posed_outline, signed_distance

__all__ = ["outline_depth_evidence", "fit_outline_to_depth", "soft_outline_depth"]


def soft_outline_depth(origin, rays, shape: KnownOutline, poses, *, table_z: float, softness: float):
    """Depth along each ray to the part at ``poses`` (p, 3) on the table, shape (p, n),
    with a soft silhouette (see :func:`workcell.perception.depth_fit._soft_box_depth`):
    the first piece a ray passes through gives its depth, the piece it passes deepest
    through its softness."""
    poses = np.atleast_2d(poses)
    table = (table_z - origin[2]) / rays[:, 2]
    measure = np.full((len(poses), len(rays)), -np.inf)
    first = np.full_like(measure, np.inf)
    closest = np.zeros_like(measure)  # the near depth of the piece the ray misses by least
    for piece in shape.pieces:
        near, far = piece_slabs(origin, rays, posed_outline(shape.outline[piece], poses), shape.height, table_z)
        chord = far - near
        first = np.where(chord > 0, np.minimum(first, near), first)
        closest = np.where(chord > measure, near, closest)
        measure = np.maximum(measure, chord)
    near = np.where(np.isfinite(first), first, closest)
    inside = special.expit(measure / softness)
    return table + inside * (np.clip(near, 0.0, table) - table)


def _edge_distance(edge_xy, shape: KnownOutline, poses):
    """Signed distance (m), shape (p, m), of the outline at ``poses`` (p, 3) from rays
    given by their crossings ``edge_xy`` (s, m, 2) of planes from the top face's down to
    the table's: the least over those."""
    s, m = edge_xy.shape[:2]
    distance = signed_distance(edge_xy.reshape(s * m, 2), posed_outline(shape.outline, np.atleast_2d(poses)))
    return distance.reshape(-1, s, m).min(axis=1)


def outline_depth_evidence(depth, camera, *, pixels, dropped, noise_at_1m, shape: KnownOutline, pose,
                           table_z: float) -> DepthEvidence:
    """The :class:`~workcell.perception.depth_fit.DepthEvidence` about the part at
    ``pose`` (x, y, yaw): reliable ``pixels`` and the dropped pixels near its outline."""
    return depth_evidence(depth, camera, pixels=pixels, dropped=dropped, noise_at_1m=noise_at_1m, pose=None,
                          height=shape.height, table_z=table_z,
                          outline_distance=lambda edge_xy: _edge_distance(edge_xy, shape, pose)[0])


def fit_outline_to_depth(evidence: DepthEvidence, shape: KnownOutline, pose0, *, table_z: float, softness: float,
                         iterations: int = 15) -> NDArray[np.float64]:
    """Pose (x, y, yaw), shape (3,), of the part that best explains the depth image
    near it (:func:`~workcell.perception.depth_fit.fit_to_depth`); the yaw of a part
    with continuous symmetry stays as it is."""
    e = evidence
    free = np.array([True, True, shape.yaw_symmetry != 0])
    return fit_to_depth(evidence,
                        lambda poses: soft_outline_depth(e.origin, e.rays, shape, poses, table_z=table_z,
                                                         softness=softness),
                        outline_distance=lambda poses: _edge_distance(e.edge_xy, shape, poses), pose0=pose0, free=free,
                        iterations=iterations)
