"""Rendering a box's outlines in a camera's image, for the colour fit.

The faces of a box that face the camera (:func:`visible_outlines`: their corners'
image points and their edges as lines, signed distance positive outside) and a face's
coverage of a pixel at a signed distance from its outline (:func:`coverage_of`), the
model of :mod:`workcell.perception.colour_fit`. A fit renders at every evaluation, so
the projection is one small product of precomputed terms (:func:`_corner_projection`).

Corner order of a box (:func:`box_corners`): index ``4 i + 2 j + k`` is the corner at
``(-+)[i] length/2, (-+)[j] width/2`` in the box frame, on the table (k = 0) or on top.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["COVERAGE_SLOPE", "box_corners", "coverage_of", "visible_outlines", "visible_edge_lines"]

COVERAGE_SLOPE = 7.0  # 1/px: a face's coverage of a pixel = expit(-COVERAGE_SLOPE * distance)

# Each face: outward normal in the box frame, and its corners in order around it
# (:func:`_facing_camera` follows this order).
_FACES = (
    ((0.0, 0.0, 1.0), (1, 3, 7, 5)),
    ((1.0, 0.0, 0.0), (4, 5, 7, 6)),
    ((-1.0, 0.0, 0.0), (0, 2, 3, 1)),
    ((0.0, 1.0, 0.0), (2, 6, 7, 3)),
    ((0.0, -1.0, 0.0), (0, 1, 5, 4)),
)
_FACE_CORNERS = np.array([corners for _, corners in _FACES])  # (5, 4)


def box_corners(poses, height: float, table_z: float) -> NDArray[np.float64]:
    """Corners, shape (..., 8, 3), of boxes at ``poses`` (..., 5) as (x, y, yaw,
    length, width), standing on the table plane z = ``table_z``."""
    poses = np.asarray(poses, dtype=float)
    c, s = np.cos(poses[..., 2:3]), np.sin(poses[..., 2:3])
    a = _CORNER_ALONG * poses[..., 3:4]
    b = _CORNER_ACROSS * poses[..., 4:5]
    corners = np.empty(poses.shape[:-1] + (8, 3))
    corners[..., 0] = poses[..., 0:1] + c * a - s * b
    corners[..., 1] = poses[..., 1:2] + s * a + c * b
    corners[..., 2] = table_z + _CORNER_UP * height
    return corners


# The corners' offsets from the box's centre, in halves of its length and width, and
# which are on top (the order of box_corners: 4 i + 2 j + k).
_CORNER_ALONG = np.array([-1, -1, -1, -1, 1, 1, 1, 1]) / 2
_CORNER_ACROSS = np.array([-1, -1, 1, 1, -1, -1, 1, 1]) / 2
_CORNER_UP = np.array([0, 1, 0, 1, 0, 1, 0, 1])


def _facing_camera(eye, pose, height: float, table_z: float) -> list:
    """Whether each face of a box at ``pose`` (5,) faces a camera at ``eye`` (3,), 5
    bools in the order of ``_FACES``: the camera is on the outer side of the face's
    plane (a side face's plane lies half the box's extent out from its centre). In
    Python's floats: a fit asks at every evaluation."""
    x, y, yaw, length, width = (float(value) for value in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = float(eye[0]) - x, float(eye[1]) - y
    along, across = c * dx + s * dy, c * dy - s * dx
    return [float(eye[2]) - table_z - height > 0, along - length / 2 > 0, -along - length / 2 > 0,
            across - width / 2 > 0, -across - width / 2 > 0]


_NEXT_CORNER = np.array([1, 2, 3, 0])  # around a face's four corners


def coverage_of(distance: NDArray[np.float64], slope: float) -> NDArray[np.float64]:
    """A face's coverage of pixels at signed ``distance`` (pixels, positive outside,
    any shape) from its outline, ``expit(-slope * distance)``, as ``tanh`` gives it
    (a third of scipy's time for this)."""
    coverage = (0.5 * slope) * distance
    np.tanh(coverage, out=coverage)
    coverage *= -0.5  # -(0.5 tanh), exactly
    coverage += 0.5
    return coverage


def visible_edge_lines(camera, poses, height: float, table_z: float) -> NDArray[np.float64]:
    """The edge lines in the image of the faces of boxes ``poses`` (k, 5) that face the
    camera at the first pose, shape (k, 4, f, 3), as :func:`_edge_lines` gives them."""
    return visible_outlines(camera, poses, height, table_z)[2]


def visible_outlines(camera, poses, height: float, table_z: float) -> tuple:
    """(u, v, lines): the image corners u, v, each shape (k, 4, f), of the faces of
    boxes ``poses`` (k, 5) that face the camera at the first pose (corner by corner in
    the order around each face of ``_FACES``, then face by face), and those faces' edge
    lines, shape (k, 4, f, 3), as :func:`_edge_lines` gives them.

    :func:`box_corners` and :func:`workcell.camera.project` in one: a corner's image
    point (homogeneous) is linear in (x - eye x, y - eye y, cos yaw length, sin yaw
    length, cos yaw width, sin yaw width) of its box (:func:`_corner_projection`). One
    small product gives every visible corner, and the corner after it round its face,
    for all the poses a fit's every evaluation takes."""
    eye = np.asarray(camera.X_WC)[:3, 3]
    linear, offset = _corner_projection(camera, height, table_z,
                                        tuple(_facing_camera(eye, poses[0], height, table_z)))
    # Each numpy call into a slice of one array: at some twenty elements a call, the
    # calls are the cost.
    terms = np.empty((len(poses), 6))
    np.subtract(poses[:, :2], eye[:2], out=terms[:, :2])
    np.cos(poses[:, 2], out=terms[:, 2])
    np.sin(poses[:, 2], out=terms[:, 3])
    np.multiply(terms[:, 2:4], poses[:, 4:5], out=terms[:, 4:6])
    terms[:, 2:4] *= poses[:, 3:4]
    image = (terms @ linear + offset).reshape(len(poses), 2, 3, 4, -1)  # (k, corner or next, u v w, 4, f)
    uv = image[:, :, :2] / image[:, :, 2:]
    u, v = uv[:, 0, 0], uv[:, 0, 1]
    return u, v, _edge_lines(u, v, uv[:, 1, 0], uv[:, 1, 1])


_projections: dict = {}  # the last camera's corner projections, by height, table and faces: a fit asks at every evaluation


def _corner_projection(camera, height: float, table_z: float, facing: tuple) -> tuple:
    """(linear (6, 24 f), offset (24 f,)): the homogeneous image points of the
    corners of a box's faces that face the camera (``facing``, 5 bools in the order of
    ``_FACES``, f of them true), and of the corner after each round its face, as
    ``terms @ linear + offset``, ``terms`` as :func:`visible_outlines` builds them;
    laid out (corner or next, u v w, 4, f).

    A corner's offset from the eye is (x - e_x + c a l - s b w, y - e_y + s a l + c b w,
    z - e_z) (a, b: its halves along and across, :data:`_CORNER_ALONG`); seen by the
    camera, K R^T of it: the sum of those terms times K R^T's columns."""
    if _projections.get("camera") is not camera:
        _projections.clear()
        _projections["camera"] = camera
    key = (float(height), float(table_z), facing)
    if key in _projections:
        return _projections[key]
    X_WC = np.asarray(camera.X_WC)
    intrinsics = np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]])
    columns = intrinsics @ X_WC[:3, :3].T  # (3, 3): the image point per unit of world x, y, z
    gx, gy, gz = columns.T
    along, across = _CORNER_ALONG[:, None], _CORNER_ACROSS[:, None]
    linear = np.stack([np.broadcast_to(gx, (8, 3)), np.broadcast_to(gy, (8, 3)), along * gx, along * gy,
                       across * gy, -across * gx])  # (6, 8 corners, 3)
    offset = (table_z + _CORNER_UP * height - X_WC[2, 3])[:, None] * gz  # (8, 3)
    faces = _FACE_CORNERS[list(facing)].T  # (4, f)
    corners = np.stack([faces, faces[_NEXT_CORNER]])  # (2, 4, f)
    linear = np.ascontiguousarray(linear[:, corners].transpose(0, 1, 4, 2, 3).reshape(6, -1))
    offset = np.ascontiguousarray(offset[corners].transpose(0, 3, 1, 2).reshape(-1))
    _projections[key] = (linear, offset)
    return linear, offset


def _edge_lines(u: np.ndarray, v: np.ndarray, u_next: np.ndarray, v_next: np.ndarray) -> np.ndarray:
    """The edge lines of convex quadrilaterals, corners (u, v) each shape (k, 4, f) in
    order either way round and the corner after each (``u_next``, ``v_next``), shape
    (k, 4, f, 3): a line (a, b, c) is the unit outward normal (a, b) and the offset -c,
    so that image point (u, v) lies at signed distance ``a u + b v + c`` (pixels,
    positive outside) from it."""
    # The arithmetic in place, into the one result (as in :func:`visible_outlines`).
    cross = u * v_next
    cross -= u_next * v
    turn = np.sign(np.add.reduce(cross, axis=1, keepdims=True))  # (k, 1, f): the way round
    a, b = v_next - v, u - u_next
    scale = a * a
    scale += b * b
    np.sqrt(scale, out=scale)
    np.divide(turn, scale, out=scale)
    lines = np.empty(u.shape + (3,))
    a = np.multiply(a, scale, out=lines[..., 0])
    b = np.multiply(b, scale, out=lines[..., 1])
    offset = a * u
    offset += b * v
    np.negative(offset, out=lines[..., 2])
    return lines
