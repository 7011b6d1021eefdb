"""A box's pose fitted to the depth image itself: analysis by synthesis.

The box is rendered (ray-box intersection, the table around it) with a slightly soft
silhouette, so that its far sides settle midway between the pixels either side of each
depth step, while side-face pixels locate the camera-facing sides continuously; pixels
that the sensor dropped, which lie on depth steps, say where the silhouette runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import special

from workcell.camera import pixel_rays
from workcell.perception._levenberg_marquardt import FINITE_DIFFERENCE_STEPS, levenberg_marquardt, probes

__all__ = ["DepthEvidence", "depth_evidence", "fit_box_to_depth", "fit_to_depth", "SOFTNESS_FREE",
           "SOFTNESS_KNOWN"]

_EDGE_SCALE = 0.003  # m: a dropped pixel's spread about the silhouette
# Softness (m) of the rendered silhouette: free measurement needs it to place the far
# sides between the pixels either side of each step; with a known size, a sharp one
# lets the side faces' pixels decide the pose.
SOFTNESS_FREE = 0.004
SOFTNESS_KNOWN = 0.0005


def _box_slabs(origin, rays, poses, height_slab):
    """Where each ray enters and leaves the slabs of boxes standing on the table.

    Parameters
    ----------
    origin : array, shape (3,)
        Camera position, world frame.
    rays : array, shape (n, 3)
        World ray directions, scaled to unit camera depth.
    poses : array, shape (k, 5)
        Boxes as (x, y, yaw, length, width), world frame.
    height_slab : tuple of arrays, shape (n,)
        The rays' (near, far) of the slab between the table and the boxes' top, the
        same for every pose (:func:`_soft_box_depth` computes it once).

    Returns
    -------
    near, far : arrays, shape (k, n)
        Camera depth at which each ray is inside all three slabs, and leaves one: the
        ray hits the box where ``far > near``; ``far - near`` is a continuous signed
        measure of how deep inside (or how far outside) the silhouette it passes.
    """
    poses = np.atleast_2d(poses)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]  # (k, 1)
    ox, oy = origin[0] - poses[:, 0:1], origin[1] - poses[:, 1:2]
    near, far = height_slab  # (n,), broadcast over the poses
    for o, d, half in ((c * ox + s * oy, c * rays[:, 0] + s * rays[:, 1], poses[:, 3:4] / 2),
                       (c * oy - s * ox, c * rays[:, 1] - s * rays[:, 0], poses[:, 4:5] / 2)):
        enter, leave = _slab(o, d, half)
        near, far = np.maximum(near, enter), np.minimum(far, leave)
    return near, far


def _slab(o, d, half):
    """Camera depths (arrays broadcast from the arguments') between which a ray is
    inside a slab |o + t d| <= ``half``: o/d -+ half/|d|."""
    inverse = 1.0 / np.where(np.abs(d) < 1e-12, 1e-12, d)
    centre, spread = -o * inverse, half * np.abs(inverse)
    return centre - spread, centre + spread


def _soft_box_depth(origin, rays, height, table_z, softness):
    """``render(poses)``: the depth along each ray, shape (k, n), to boxes ``poses``
    (k, 5) of ``height`` standing on the table z = ``table_z``, with a soft silhouette;
    what no pose changes (the table's depth, the height's slab) computed once.

    A pixel's depth is the box's where its ray passes well inside the box, the table's
    where it passes well outside, and a blend within ``softness`` (m, of ``far - near``
    in :func:`_box_slabs`) of the silhouette: the depth becomes a smooth function of the
    pose, so that pixels on either side of a depth step pull the step to the middle
    between them. ``origin``, ``rays`` as :func:`_box_slabs`'s.
    """
    table = (table_z - origin[2]) / rays[:, 2]  # (n,)
    height_slab = _slab(origin[2] - table_z - height / 2, rays[:, 2], height / 2)

    def render(poses):
        near, far = _box_slabs(origin, rays, poses, height_slab)
        inside = special.expit((far - near) / softness)
        return table + inside * (np.clip(near, 0.0, table) - table)

    return render


@dataclass(frozen=True)
class DepthEvidence:
    """What a box fit to the depth image explains.

    ``measured``, ``sigma``: shape (n,), depth and its noise at reliable pixels whose
    rays are ``rays``, shape (n, 3); ``edge_xy``, shape (s, m, 2): where the rays of
    pixels that the sensor dropped around the box (on a depth step: its silhouette)
    cross planes from the top face's down to the table's.
    """

    origin: NDArray[np.float64]
    rays: NDArray[np.float64]
    measured: NDArray[np.float64]
    sigma: NDArray[np.float64]
    edge_xy: NDArray[np.float64]


def depth_evidence(depth, camera, *, pixels, dropped, noise_at_1m, pose, height, table_z,
                   band=0.008, inside=0.003, outline_distance=None) -> DepthEvidence:
    """The :class:`DepthEvidence` of reliable ``pixels`` and ``dropped`` pixels, each
    (rows, cols), about a box ``pose`` (x, y, yaw, length, width) of ``height``. A
    pixel of ``pixels`` beyond the sensor's range (inf) counts as the table's.

    Of the dropped pixels, those whose rays pass within ``band`` (m) outside the box's
    outline, or ``inside`` within it, between the table and the top-face planes (the
    sensor also drops a few pixels on faces seen at a grazing angle). For another shape,
    ``outline_distance(edge_xy)`` gives those distances, shape (m,), of the rays'
    crossings ``edge_xy`` (s, m, 2) (as :func:`_outline_distance` does for the box).
    """
    rows, cols = pixels
    measured = depth[rows, cols].astype(np.float64)
    origin = camera.X_WC[:3, 3]
    pixel_rays_W = pixel_rays(camera, rows, cols)
    # A ray beyond the sensor's range missed the box: to the fit, as one that met the
    # table behind it would have.
    beyond = np.isinf(measured)
    measured[beyond] = (table_z - origin[2]) / pixel_rays_W[beyond, 2]
    rays = pixel_rays(camera, *dropped)
    edge_xy = np.stack([(origin + rays * ((z - origin[2]) / rays[:, 2])[:, None])[:, :2]
                        for z in table_z + height * np.linspace(1.0, 0.0, 7)])  # (7, m, 2)
    distance = _outline_distance(edge_xy, pose)[0] if outline_distance is None else outline_distance(edge_xy)
    near = (distance > -inside) & (distance < band)
    return DepthEvidence(origin=origin, rays=pixel_rays_W, measured=measured,
                         sigma=noise_at_1m * np.maximum(measured, 0.3) ** 2,
                         edge_xy=edge_xy[:, near])


def fit_box_to_depth(evidence: DepthEvidence, pose0, *, height, table_z, free, softness,
                     iterations=15):
    """Box pose (and footprint) that best explains the depth image near an object.

    Levenberg-Marquardt on the normalised depth residuals of :func:`_soft_box_depth`
    at reliable pixels, and on how far the silhouette passes from each dropped pixel;
    reweighted (Cauchy) against pixels that the model does not explain; forward-
    difference Jacobians, each from one batched rendering.

    Parameters
    ----------
    pose0 : array, shape (5,)
        Start: (x, y, yaw, length, width).
    free : array of bool, shape (5,)
        Which of the five are fitted; the others stay as in ``pose0``.
    softness : float
        Of the rendered silhouette (m), see :func:`_soft_box_depth`.

    Returns
    -------
    array, shape (5,)
    """
    e = evidence
    return fit_to_depth(evidence, _soft_box_depth(e.origin, e.rays, height, table_z, softness),
                        outline_distance=lambda poses: _outline_distance(e.edge_xy, poses), pose0=pose0, free=free,
                        iterations=iterations)


def fit_to_depth(evidence: DepthEvidence, render, *, outline_distance, pose0, free, iterations):
    """The pose that best explains the depth image near an object, for any shape.

    Levenberg-Marquardt as :func:`fit_box_to_depth` describes, on the depths
    ``render(poses)`` (shape (p, n), of poses (p, len(pose0))) at the evidence's reliable
    pixels and the distances ``outline_distance(poses)`` (shape (p, m)) of the
    silhouette from its dropped pixels. ``free``: array of bool, shape like ``pose0``.
    """
    free = np.flatnonzero(free)
    steps = FINITE_DIFFERENCE_STEPS[free]
    probe = probes(free, len(pose0))
    e = evidence

    def evaluate(pose):
        rendered = render(pose + probe)
        r = (e.measured - rendered) / e.sigma  # (1 + free, n)
        if e.edge_xy.shape[1]:
            r = np.hstack([r, outline_distance(pose + probe) / _EDGE_SCALE])
        return r[0], (r[1:] - r[0]) / steps[:, None]  # (n,), (free, n)

    return levenberg_marquardt(evaluate, np.asarray(pose0, dtype=float), free=free, steps=steps, iterations=iterations)


def _outline_distance(edge_xy, poses):
    """Signed distance (m), shape (k, m), from the outlines of rectangles ``poses``
    (k, 5) to rays given by the points ``edge_xy`` (s, m, 2) where they cross planes
    from the top face's down to the table's: the least over those (positive outside,
    negative for a ray that passes through the box).
    """
    s, m = edge_xy.shape[:2]
    distance = _rectangle_distance(edge_xy.reshape(s * m, 2), poses)  # (k, s m)
    return distance.reshape(len(distance), s, m).min(axis=1)


def _rectangle_distance(xy, poses):
    """Signed distance (m), shape (k, m), of points ``xy`` (m, 2) to the outlines of
    rectangles ``poses`` (k, 5) as (x, y, yaw, length, width): positive outside."""
    poses = np.atleast_2d(poses)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx, dy = xy[:, 0] - poses[:, 0:1], xy[:, 1] - poses[:, 1:2]
    along, across = c * dx + s * dy, -s * dx + c * dy
    return np.maximum(np.abs(along) - poses[:, 3:4] / 2, np.abs(across) - poses[:, 4:5] / 2)
