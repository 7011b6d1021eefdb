"""Pose rows: the one format in which TCP poses and paths travel between the layers.

A *pose row* is ``(x, y, z, qx, qy, qz, qw)``: a position in metres in the world frame
and a unit quaternion, scalar last. A *path* is an array of *timed rows*
``[t, x, y, z, qx, qy, qz, qw]``, shape (n_steps, 8): demos (t in seconds), learned and
adapted paths (t in path steps), the GMM's means. These functions convert between rows
and Drake's ``RigidTransform`` and turn rows about the world's z axis (how a path
follows an object that was turned on the table).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

__all__ = ["POSE_FIELDS", "FloatVector", "pose_from_row", "rows_from_poses", "continuous_quaternions",
           "quaternion_about_z", "quaternion_product", "turned_about_z", "tcp_yaw", "vector_length"]

POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")

# A short vector of floats (a size, a position, a placement): floats in a tuple or a list,
# or an array, shape (n,).
FloatVector = Sequence[float] | NDArray[np.float64]


def pose_from_row(row: NDArray[np.float64]) -> RigidTransform:
    """A pose row (x, y, z, qx, qy, qz, qw), shape (7,), as a RigidTransform."""
    qx, qy, qz, qw = row[3:7]
    return RigidTransform(RotationMatrix(Quaternion(w=qw, x=qx, y=qy, z=qz)), row[:3])  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array


def rows_from_poses(poses: Sequence[RigidTransform]) -> NDArray[np.float64]:
    """RigidTransforms as pose rows, shape (n, 7), each quaternion in the hemisphere of
    the one before (so that a path's quaternions are continuous)."""
    out = np.empty((len(poses), 7))
    previous = None
    for k, X in enumerate(poses):
        q = X.rotation().ToQuaternion()
        v = np.array([q.x(), q.y(), q.z(), q.w()])
        if previous is not None and v @ previous < 0:
            v = -v
        out[k, :3], out[k, 3:] = X.translation(), v
        previous = v
    return out


def continuous_quaternions(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternion rows (n, 4) with signs flipped so that neighbours agree (q ~ -q)."""
    q = np.array(q, dtype=float)
    flips = np.cumsum(np.r_[False, np.einsum("ij,ij->i", q[1:], q[:-1]) < 0]) % 2 == 1
    q[flips] *= -1.0
    return q


def quaternion_about_z(angle: float) -> NDArray[np.float64]:
    """(qx, qy, qz, qw) of a turn by ``angle`` (rad) about world z."""
    return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


def quaternion_product(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The product a * b of two (x, y, z, w) quaternions, shape (4,)."""
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def turned_about_z(row: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    """A timed row ``[t, x, y, z, q]`` (8,) with its orientation turned by ``angle`` about
    world z (its position as it is)."""
    out = row.copy()
    out[4:] = quaternion_product(quaternion_about_z(angle), row[4:])
    return out


def tcp_yaw(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """Yaw of the TCP's x axis for pose rows (n, 7); for a cup pointing down, the wrist's turn."""
    x, y, z, w = rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def vector_length(v: NDArray[np.float64]) -> float:
    """The length of the 3-vector ``v``: numpy.linalg.norm's arithmetic (the square root of
    the dot product, the same float) without its overhead, which counts where it runs at
    every sample or check."""
    return math.sqrt(v.dot(v))
