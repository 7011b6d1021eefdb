"""Distances between upright boxes (turned about z only): what the gripper and the part
it holds keep from obstacles along a TCP path.

Two upright boxes are vertical prisms over rectangles, so their distance is
``sqrt(d_xy**2 + d_z**2)`` with ``d_xy`` the distance between the two rectangles and
``d_z`` the gap between the two height intervals (each zero when they overlap); it is
exact. Rectangles: zero when the separating-axis test finds no gap, else the smallest
corner-to-rectangle distance either way (for convex polygons that is the distance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workcell.grippers import SUCTION_CUP
from workcell.poses import tcp_yaw

__all__ = ["UprightBox", "box_distances", "cylinder_distances", "points_to_rectangle", "carried_boxes"]


@dataclass(frozen=True)
class UprightBox:
    """Boxes turned about z: centres (n, 3), yaws (n,), sizes (n, 3) or (3,)."""

    centres: np.ndarray
    yaws: np.ndarray
    size: np.ndarray

    @staticmethod
    def of(obj, grow: float = 0.0) -> "UprightBox":
        """One box from anything with position, yaw, size; grown by ``grow`` on every side."""
        return UprightBox(np.asarray(obj.position, dtype=float)[None], np.array([float(obj.yaw)]),
                          np.asarray(obj.size, dtype=float) + 2 * grow)


def _corners(box: UprightBox) -> np.ndarray:
    """Rectangle corners, shape (n, 4, 2)."""
    half = np.broadcast_to(np.asarray(box.size, dtype=float), (len(box.centres), 3))[:, :2] / 2
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
    local = signs[None] * half[:, None]
    c, s = np.cos(box.yaws), np.sin(box.yaws)
    rotation = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    return np.einsum("nij,nkj->nki", rotation, local) + box.centres[:, None, :2]


def points_to_rectangle(points: np.ndarray, box: UprightBox) -> np.ndarray:
    """Distance of points (n, k, 2) to the rectangles of ``box`` (n of them), shape (n, k)."""
    c, s = np.cos(box.yaws)[:, None], np.sin(box.yaws)[:, None]
    d = points - box.centres[:, None, :2]
    local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
    half = np.broadcast_to(np.asarray(box.size, dtype=float), (len(box.centres), 3))[:, None, :2] / 2
    return np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=-1)


def _separated(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of rectangles with corners a, b (n, 4, 2): True where apart."""
    apart = np.zeros(len(a), dtype=bool)
    for corners in (a, b):
        for edge in (corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 1]):
            axis = np.stack([-edge[:, 1], edge[:, 0]], -1)
            pa, pb = np.einsum("nkj,nj->nk", a, axis), np.einsum("nkj,nj->nk", b, axis)
            apart |= (pa.max(1) < pb.min(1)) | (pb.max(1) < pa.min(1))
    return apart


def box_distances(a: UprightBox, b: UprightBox) -> np.ndarray:
    """Distance between box i of ``a`` and box i of ``b`` (``b`` broadcast if one), (n,)."""
    n = len(a.centres)
    if len(b.centres) == 1 and n > 1:
        b = UprightBox(np.repeat(b.centres, n, 0), np.repeat(b.yaws, n), b.size)
    ca, cb = _corners(a), _corners(b)
    d_xy = np.minimum(points_to_rectangle(ca, b).min(1), points_to_rectangle(cb, a).min(1))
    d_xy = np.where(_separated(ca, cb), d_xy, 0.0)
    size_a = np.broadcast_to(np.asarray(a.size, dtype=float), (n, 3))
    size_b = np.broadcast_to(np.asarray(b.size, dtype=float), (n, 3))
    gap = np.maximum(np.abs(a.centres[:, 2] - b.centres[:, 2]) - (size_a[:, 2] + size_b[:, 2]) / 2, 0.0)
    return np.hypot(d_xy, gap)


def cylinder_distances(centres: np.ndarray, radius: float, height: float, b: UprightBox) -> np.ndarray:
    """Distance of upright cylinders (centres (n, 3), one ``radius`` and ``height``) to the
    box ``b`` (one), shape (n,): exact, as for boxes, with the disc's distance to the
    rectangle its centre's less the radius."""
    centres = np.asarray(centres, dtype=float)
    one = UprightBox(np.repeat(b.centres, len(centres), 0), np.repeat(b.yaws, len(centres)), b.size)
    d_xy = np.maximum(points_to_rectangle(centres[:, None, :2], one)[:, 0] - radius, 0.0)
    size_b = np.broadcast_to(np.asarray(b.size, dtype=float), (len(centres), 3))
    gap = np.maximum(np.abs(centres[:, 2] - one.centres[:, 2]) - (height + size_b[:, 2]) / 2, 0.0)
    return np.hypot(d_xy, gap)


def carried_boxes(path: np.ndarray, held_size, carrying: np.ndarray, held_yaw_offset: float = 0.0, *,
                  envelope=SUCTION_CUP.envelope) -> list:
    """The gripper over every TCP pose of ``path`` and, where ``carrying``, the part below.

    Parameters
    ----------
    path : array, shape (n, 7)
        TCP x, y, z, qx, qy, qz, qw (cup down).
    held_size : tuple (l, w, h)
        The held part's box (its top face on the cup).
    carrying : array of bool, shape (n,)
    held_yaw_offset : float
        The TCP's yaw minus the held part's yaw (how the cup sat on it).
    envelope : tuple (l, w, h)
        The gripper's box above the TCP (:attr:`workcell.grippers.Gripper.envelope`).

    Returns
    -------
    list of UprightBox
        The gripper boxes, and the held part's boxes (only the carrying samples; empty
        when none).
    """
    yaw = tcp_yaw(path)
    size = np.asarray(envelope, dtype=float)
    gripper = UprightBox(path[:, :3] + [0.0, 0.0, size[2] / 2], yaw, size)
    held = np.asarray(held_size, dtype=float)
    centres = path[carrying, :3] - [0.0, 0.0, held[2] / 2]
    part = UprightBox(centres, yaw[carrying] - held_yaw_offset, held)
    return [gripper, part]
