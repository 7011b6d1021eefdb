"""Selection of similar demos (paper section 4.2.1), without DTW.

Per group of sub-paths (one arm's subtask, one of the sub-paths a, b, c, over the demos):

1. :func:`resample_group` brings every sub-path to the group's shortest length with a
   Ramer-Douglas-Peucker variant that keeps a fixed number of points (:func:`rdp_resample`):
   the points RDP keeps at the tolerance that leaves exactly that many (see
   :func:`rdp_importance`), in the space of time and pose.
2. :func:`normalise_group` scales x, y, z to [-1, 1] over the group (time too, per
   sub-path; quaternions are already within [-1, 1]).
3. :func:`distance_matrix` is eq. (1): ``w1 * distPath + w2 * distIP``, 7-D Manhattan
   distances (x, y, z, qx, qy, qz, qw) summed point to point along the sub-paths, and
   summed over the important points (grasp, release), ``w2 = 1 - w1``, as the paper
   writes them. distPath sums hundreds of points, distIP one or two, so the path
   dominates unless ``w1`` is small; that is what keeps a demo with a detour out (with
   per-point means instead, a detour that returns to the same grasp and release would
   be selected).
4. :func:`select` is eq. (2) and step 3: the reference is the sub-path with the smallest
   summed distance to the others; it and the ``n_selected - 1`` nearest to it are kept.
"""

from __future__ import annotations

import numpy as np

from workcell.errors import UserError
from workcell.polyline import rdp_importance, rdp_importances

__all__ = ["rdp_importance", "rdp_resample", "resample_group", "normalise_group", "distance_matrix",
           "select", "SelectionError"]

class SelectionError(UserError):
    """Demos that cannot be selected from; the message says why."""


def rdp_resample(points: np.ndarray, n_points: int) -> np.ndarray:
    """Indices of the ``n_points`` points the RDP variant keeps, in order, shape (n_points,).

    The most important points (:func:`rdp_importance`), ties taken from the top of the
    tree first; exactly the RDP result at the tolerance that keeps ``n_points`` when one
    exists.
    """
    _check_resampling(len(points), n_points)
    importance, depth = rdp_importance(points)
    return _most_important(importance, depth, n_points)


def resample_group(paths: list, n_points: int) -> np.ndarray:
    """:func:`rdp_resample` of every sub-path of a group, the RDP trees built together.

    Parameters
    ----------
    paths : list of array, shape (n_i, dim)
        Each with at least ``n_points`` points.
    n_points : int

    Returns
    -------
    array of int, shape (len(paths), n_points)
        Row ``i``: ``rdp_resample(paths[i], n_points)``.
    """
    lengths = [len(p) for p in paths]
    for n in lengths:
        _check_resampling(n, n_points)
    keep = np.tile(np.arange(n_points), (len(paths), 1))  # a path of n_points keeps every point
    longer = [i for i, n in enumerate(lengths) if n > n_points]
    if longer:
        importance, depth, starts = rdp_importances([paths[i] for i in longer])
        for i, start in zip(longer, starts):
            part = slice(start, start + lengths[i])
            keep[i] = _most_important(importance[part], depth[part], n_points)
    return keep


def _check_resampling(n: int, n_points: int) -> None:
    if n_points > n:
        raise SelectionError(f"cannot keep {n_points} of {n} points")
    if n_points < 2:
        raise SelectionError("a sub-path needs at least its two ends")


def _most_important(importance: np.ndarray, depth: np.ndarray, n_points: int) -> np.ndarray:
    """Indices of the ``n_points`` most important points, increasing, shape (n_points,);
    ties go to the shallower point, then the earlier."""
    order = np.lexsort((np.arange(len(importance)), depth, -importance))
    return np.sort(order[:n_points])


def normalise_group(paths: list) -> list:
    """Sub-paths of one group for comparison: time and x, y, z in [-1, 1].

    Parameters
    ----------
    paths : list of array, shape (n_i, 8)
        ``[t, x, y, z, qx, qy, qz, qw]`` per sample.

    Returns
    -------
    list of array, shape (n_i, 8)
        Time scaled per sub-path, x, y, z by the group's range, quaternions unchanged;
        views into one new array.
    """
    lengths = [len(p) for p in paths]
    out = np.concatenate(paths)
    position = out[:, 1:4]
    low, high = position.min(axis=0), position.max(axis=0)
    span = np.where(high - low > 1e-9, high - low, 1.0)
    ends = np.cumsum(lengths)
    t0, t1 = out[ends - lengths, 0], out[ends - 1, 0]
    duration = np.where(t1 > t0, t1 - t0, 1.0)
    out[:, 0] = 2.0 * (out[:, 0] - np.repeat(t0, lengths)) / np.repeat(duration, lengths) - 1.0
    position[:] = 2.0 * (position - low) / span - 1.0
    return np.split(out, ends[:-1])


def distance_matrix(paths: np.ndarray, important: list, w1: float) -> np.ndarray:
    """Eq. (1) for every pair of sub-paths of one group.

    Parameters
    ----------
    paths : array, shape (n_demos, n_points, 8)
        Normalised, resampled sub-paths (time first; it is not compared).
    important : list of int
        Point indices of the important points (grasp, release) in these sub-paths.
    w1 : float
        In [0, 1]; ``w2 = 1 - w1``.

    Returns
    -------
    array, shape (n_demos, n_demos)
    """
    if not 0.0 <= w1 <= 1.0:
        raise SelectionError(f"w1 must be within [0, 1], got {w1}")
    poses = paths[:, :, 1:]
    path_distance = _pairwise_manhattan(poses)
    ip = poses[:, important]
    ip_distance = np.abs(ip[:, None] - ip[None]).sum(axis=(2, 3))
    return w1 * path_distance + (1.0 - w1) * ip_distance


def _pairwise_manhattan(poses: np.ndarray) -> np.ndarray:
    """Summed absolute differences of every pair of sub-paths, shape (n, n), from poses of
    shape (n, n_points, dim); each pair once (the matrix is symmetric, its diagonal 0)."""
    poses = np.ascontiguousarray(poses)
    n = len(poses)
    out = np.zeros((n, n))
    for i in range(n - 1):  # row i of the upper triangle
        difference = poses[i + 1:] - poses[i]
        np.abs(difference, out=difference)
        out[i, i + 1:] = out[i + 1:, i] = difference.sum(axis=(1, 2))
    return out


def select(distances: np.ndarray, n_selected: int) -> list[int]:
    """Eq. (2) and step 3: the reference first, then the ``n_selected - 1`` nearest to it."""
    n = len(distances)
    if n_selected > n:
        raise SelectionError(f"cannot select {n_selected} of {n} demos")
    similarity = distances.sum(axis=1)
    reference = int(np.argmin(similarity))
    others = [j for j in np.argsort(distances[reference], kind="stable") if j != reference]
    return [reference] + [int(j) for j in others[: n_selected - 1]]
