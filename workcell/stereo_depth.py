"""An active stereo camera's depth errors (RealSense D435-like): noise and shadows.

A stereo camera measures the disparity ``d = f * b / z`` (px) between its two imagers,
``b`` apart; the depth image is the left (reference) imager's, the second imager sits
``b`` to its right (+x of the optical frame). Two errors follow:

- **Noise.** The disparity is matched to a fraction of a pixel, ``subpixel_sigma_px``
  (about 0.08 px on a D435), so the depth's standard deviation grows with the square of
  the distance: ``sigma_z = z**2 * subpixel_sigma_px / (f * b)`` (3.6 mm at 1 m, 15 mm at
  2 m for f = 440 px, b = 50 mm).
- **Shadow.** A surface the reference imager sees but the second imager does not (hidden
  behind something nearer, from 5 cm further right) has no match: its pixels read 0.
  This is a band on the left of each step down in depth, ``f * b * (1/z_near - 1/z_far)``
  px wide (the difference of the two surfaces' disparities). The projector sits between
  the imagers; its shadow lies within that band.
- **Edges.** The matching window straddles a depth step: a pixel whose neighbourhood spans
  more than ``edge_jump`` takes the nearer surface's depth (the foreground fattens) or,
  as often, no match at all (0).

Out of range stays as the renderer gives it (0 too near, +inf too far).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StereoDepthNoise", "add_stereo_depth_noise", "stereo_shadow"]

# A pixel of a nearer surface covers half a pixel either side of where its centre lands.
_PIXEL_HALF_WIDTH = 0.5


@dataclass(frozen=True, kw_only=True)
class StereoDepthNoise:
    """The depth and colour noise of a D435-like active stereo camera.

    Attributes
    ----------
    focal_px : float
        The depth image's focal length (px).
    baseline_m : float
        Between the two imagers (m); the second imager is at +x of the reference.
    subpixel_sigma_px : float
        The disparity's standard deviation (px).
    edge_jump : float
        A pixel whose 4-neighbourhood spans a depth step this large (m) is matched
        across the edge: 0 with probability ``edge_dropout``, else the nearer depth.
    color_noise : float
        Levels of 255, standard deviation per colour channel.
    """

    focal_px: float
    baseline_m: float = 0.050
    subpixel_sigma_px: float = 0.08
    edge_jump: float = 0.02  # m; a depth step this large across a pixel's 4-neighbourhood
    edge_dropout: float = 0.5  # probability that such a pixel reads 0 (else the nearer depth)
    color_noise: float = 3.0

    def sigma_at(self, z):
        """The depth's standard deviation (m) at depth ``z`` (m): ``z**2 * sigma_d / (f * b)``."""
        return np.asarray(z) ** 2 * self.subpixel_sigma_px / (self.focal_px * self.baseline_m)

    def noisy(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """:func:`add_stereo_depth_noise` with these parameters."""
        return add_stereo_depth_noise(depth, rng, self)


def stereo_shadow(depth: np.ndarray, *, focal_px: float, baseline_m: float) -> np.ndarray:
    """The pixels of a depth image the second imager cannot see, array shape (h, w) of bool.

    Parameters
    ----------
    depth : array, shape (h, w)
        The reference imager's exact depth (m; 0 no return, +inf too far).
    focal_px, baseline_m : float
        The depth image's focal length (px) and the imagers' baseline (m; the second
        imager at +x).

    Notes
    -----
    Pixel ``u`` of a row is seen by the second imager at ``u - d(u)``. It is hidden when a
    pixel to its right lands there left of it or over it (a nearer surface in front of
    it): when the smallest ``u' - d(u')`` over ``u' > u`` is below ``u - d(u)`` plus half a
    pixel. Neighbours on one surface land a pixel apart and hide nothing; pixels without
    a return hide nothing.
    """
    z = np.asarray(depth, dtype=np.float64)
    seen = np.isfinite(z) & (z > 0)
    disparity = np.where(seen, focal_px * baseline_m / np.where(seen, z, 1.0), 0.0)
    columns = np.arange(z.shape[1], dtype=np.float64)
    # Too far (or no return): the ray reaches nothing, lands as far right as it can.
    at = np.where(seen, columns - disparity, np.inf)
    # The smallest landing place among the pixels to the right of each pixel.
    right_min = np.minimum.accumulate(at[:, ::-1], axis=1)[:, ::-1]
    beyond = np.concatenate([right_min[:, 1:], np.full((z.shape[0], 1), np.inf)], axis=1)
    return seen & (beyond < at + _PIXEL_HALF_WIDTH)


def add_stereo_depth_noise(depth: np.ndarray, rng: np.random.Generator, params: StereoDepthNoise) -> np.ndarray:
    """Stereo depth noise and the second imager's shadow on a depth image, array shape
    (h, w), metres: float32, shadowed pixels 0."""
    out = depth.astype(np.float32, copy=True)
    valid = np.isfinite(out) & (out > 0)
    # Across a step, the match takes the nearer surface (or fails, below).
    finite = np.pad(np.where(valid, depth, np.nan), 1, constant_values=np.nan)
    around = np.stack([finite[1:-1, 1:-1], finite[:-2, 1:-1], finite[2:, 1:-1], finite[1:-1, :-2], finite[1:-1, 2:]])
    with np.errstate(invalid="ignore"):
        hi, lo = np.fmax.reduce(around), np.fmin.reduce(around)
    edge = valid & (hi - lo > params.edge_jump)
    out[edge] = lo[edge]
    z = out[valid].astype(np.float64)
    out[valid] += (rng.standard_normal(z.size) * params.sigma_at(z)).astype(np.float32)
    out[edge & (rng.random(out.shape) < params.edge_dropout)] = 0.0
    out[stereo_shadow(depth, focal_px=params.focal_px, baseline_m=params.baseline_m)] = 0.0
    return out
