"""The table under the objects: the depth image back-projected into the world, which of
its pixels to trust, and the table plane (RANSAC, scikit-learn's sampling).

A time-of-flight sensor gives no depth, or a depth somewhere between the two surfaces,
on a depth step: pixels whose neighbourhood spans one are unreliable, as are the robot's
own (self-filter). The camera pose is known from the robot.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.utils import check_random_state
from sklearn.utils.random import sample_without_replacement

from workcell.camera import CameraModel, pixel_rays
from workcell.perception._errors import PerceptionError
from workcell.perception._morphology import dilate_square3
from workcell.poses import FloatVector

__all__ = ["SensorDepth", "DepthImage", "TablePlane", "back_project", "image_pixel_rays", "depth_steps",
           "read_depth_image", "fit_table_plane", "ray_plane_depth", "pixels_on_plane"]

# A depth image as the sensor gives it (float32) or as read (float64), shape (h, w), metres
# along the optical axis (0: no return, inf: too far).
SensorDepth = NDArray[np.floating[Any]]


@dataclass(frozen=True)
class DepthImage:
    """A depth image back-projected into the world, and which of its pixels to trust.

    Attributes
    ----------
    depth : array, shape (h, w)
        Metres along the optical axis, float64 (0: no return, inf: too far).
    camera : CameraModel
    points : array, shape (h, w, 3)
        World point of every pixel (the camera's position where there is no depth).
    rays : array, shape (h, w, 3)
        World direction of every pixel's ray, scaled to unit camera depth: computed once
        per image, here, for every step that needs them.
    valid : array, shape (h, w), bool
        Pixels with a depth.
    unreliable : array, shape (h, w), bool
        Pixels without depth, on a depth step, or the robot's own.
    near_hole : array, shape (h, w), bool
        Pixels next to (or themselves) a pixel that the sensor dropped (no return; not
        one beyond its range).
    robot_mask : array, shape (h, w), bool, or None
        The robot's own pixels.
    """

    depth: NDArray[np.float64]
    camera: CameraModel
    _: KW_ONLY
    points: NDArray[np.float64]
    rays: NDArray[np.float64]
    valid: NDArray[np.bool_]
    unreliable: NDArray[np.bool_]
    near_hole: NDArray[np.bool_]
    robot_mask: NDArray[np.bool_] | None

    def window(self, window) -> "DepthImage":
        """The part of the image in ``window``, (row slice, column slice): views, not copies."""
        return DepthImage(self.depth[window], self.camera, points=self.points[window], rays=self.rays[window],
                          valid=self.valid[window], unreliable=self.unreliable[window],
                          near_hole=self.near_hole[window],
                          robot_mask=None if self.robot_mask is None else self.robot_mask[window])


@dataclass(frozen=True)
class TablePlane:
    """The table's plane z = a x + b y + c in the world.

    Attributes
    ----------
    normal : array, shape (3,)
        Unit normal, upwards.
    intercept : float
        c.
    slope : tuple of float
        (a, b).
    z : float
        The median z of the table's pixels (m): the table's height under the objects.
    """

    normal: NDArray[np.float64]
    intercept: float
    slope: tuple[float, float]
    z: float

    def height_above(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Height above the plane (m, along its normal), shape (...), of world points (..., 3)."""
        a, b = self.slope
        return (points[..., 2] - (a * points[..., 0] + b * points[..., 1] + self.intercept)) * self.normal[2]

    def z_at(self, xy: FloatVector) -> float:
        """z of the plane at world (x, y)."""
        a, b = self.slope
        return a * xy[0] + b * xy[1] + self.intercept

    def raised_by(self, height: float) -> float:
        """The intercept c of the parallel plane z = a x + b y + c ``height`` above this one."""
        return self.intercept + height / self.normal[2]


def back_project(depth: SensorDepth, camera: CameraModel) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                   NDArray[np.bool_]]:
    """Every pixel of a depth image (h, w), metres, as a world point.

    Returns
    -------
    points : array, shape (h, w, 3)
        World points (the camera's position where there is no depth).
    rays : array, shape (h, w, 3)
        World direction of every pixel's ray, scaled to unit camera depth.
    valid : array, shape (h, w), bool
        Pixels with a depth.
    """
    valid = np.isfinite(depth) & (depth > 0)
    z = np.where(valid, depth, 0.0)
    rays_W = image_pixel_rays(camera, depth.shape)
    points = np.empty_like(rays_W)
    # Coordinate by coordinate: numpy's loops over a trailing axis of 3 cost 3 times more.
    for axis, origin in enumerate(camera.X_WC[:3, 3]):
        coordinate = points[..., axis]
        np.multiply(rays_W[..., axis], z, out=coordinate)
        coordinate += origin
    return points, rays_W, valid


_last_rays: dict = {}  # the rays of the last camera seen: the head camera seldom moves


def image_pixel_rays(camera: CameraModel, shape: tuple[int, int]) -> NDArray[np.float64]:
    """World direction, shape (h, w, 3), of every pixel's ray of an image of ``shape``
    (h, w) seen by ``camera``, scaled to unit camera depth; read-only.

    Kept for the last camera (intrinsics and pose) asked about: frame after frame from
    a camera that has not moved, they are the same.
    """
    X_WC = np.asarray(camera.X_WC, dtype=float)
    key = (tuple(shape), camera.fx, camera.fy, camera.cx, camera.cy, X_WC.tobytes())
    last = _last_rays.get("last")
    if last is not None and last[0] == key:
        return last[1]
    h, w = shape
    rays = pixel_rays(camera, np.arange(h)[:, None], np.arange(w)[None, :])
    rays.flags.writeable = False
    _last_rays["last"] = (key, rays)  # one assignment: a thread reads a key with its own rays
    return rays


def depth_steps(depth: SensorDepth, valid: NDArray[np.bool_], step: float) -> NDArray[np.bool_]:
    """Pixels whose 4-neighbourhood spans a depth step (unreliable on a ToF sensor).

    ``depth`` (h, w) may be the sensor's float32: the neighbourhood's extremes are
    picked in its own precision (exactly) and only their difference in float64."""
    d = np.where(valid, depth, np.array(np.nan, dtype=depth.dtype))
    high, low = d.copy(), d.copy()
    # Each pixel against its neighbour above, below, left and right (NaN: none there).
    for here, there in (((slice(1, None),), (slice(None, -1),)), ((slice(None, -1),), (slice(1, None),)),
                        ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                        ((slice(None), slice(None, -1)), (slice(None), slice(1, None)))):
        np.fmax(high[here], d[there], out=high[here])
        np.fmin(low[here], d[there], out=low[here])
    return (high.astype(np.float64) - low) > step


def read_depth_image(depth: SensorDepth, camera: CameraModel, robot_mask: NDArray[np.bool_] | None,
                     depth_step: float) -> DepthImage:
    """The :class:`DepthImage` of ``depth`` (h, w), metres, seen by ``camera``; a pixel whose
    4-neighbourhood spans more than ``depth_step`` (m) is unreliable, and so is every pixel
    of ``robot_mask`` (h, w)."""
    sensor_depth = np.asarray(depth)
    depth = sensor_depth.astype(np.float64)
    points, rays, valid = back_project(depth, camera)
    unreliable = ~valid | depth_steps(sensor_depth, valid, depth_step)
    # Only a dropped pixel (no return) may hide a smeared neighbour; a ray beyond the
    # sensor's range (inf) passed everything by.
    dropped = ~valid & ~np.isinf(depth)
    near_hole = dilate_square3(dropped)
    if robot_mask is not None:
        unreliable |= robot_mask
    return DepthImage(depth, camera, points=points, rays=rays, valid=valid, unreliable=unreliable, near_hole=near_hole,
                      robot_mask=robot_mask)


def fit_table_plane(points: NDArray[np.float64], reliable: NDArray[np.bool_], threshold: float,
                    seed: int) -> TablePlane:
    """The plane of the largest near-horizontal surface, by RANSAC.

    Parameters
    ----------
    points : array, shape (h, w, 3)
        World points of the pixels.
    reliable : array, shape (h, w), bool
        The pixels to fit to.
    threshold : float
        A point within this (m) of a plane lies on it.
    seed : int
        Of RANSAC's random samples.

    Raises
    ------
    PerceptionError
        When too few pixels have a depth, or no horizontal plane covers a fifth of them.
    """
    sample = points[::4, ::4][reliable[::4, ::4]]
    if len(sample) < 500:
        raise PerceptionError("no table in view: the depth image has almost no valid pixels")
    # A plane under most of the image is the table: no need to try further.
    inliers = _ransac_plane_inliers(sample, threshold, seed, max_trials=200,
                                    stop_n_inliers=int(0.6 * len(sample)))
    a, b, c = _least_squares_plane(sample[inliers])
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    if inliers.mean() < 0.2 or normal[2] < math.cos(math.radians(10)):
        raise PerceptionError(
            "no table in view: no horizontal plane covers a fifth of the image "
            f"(best: {100 * inliers.mean():.0f}% of the pixels, tilted {math.degrees(math.acos(normal[2])):.0f} deg)")
    # Least squares on the inliers of that plane, and the inliers of the refit.
    inliers = np.abs(sample[:, :2] @ [a, b] + c - sample[:, 2]) < threshold
    a, b, c = _least_squares_plane(sample[inliers])
    inliers = np.abs(sample[:, :2] @ [a, b] + c - sample[:, 2]) < threshold
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    return TablePlane(normal=normal, intercept=c, slope=(a, b), z=float(np.median(sample[inliers, 2])))


def _ransac_plane_inliers(points: np.ndarray, threshold: float, seed: int, max_trials: int,
                          stop_n_inliers: int) -> np.ndarray:
    """The inliers, shape (n,), bool, of the plane z = a x + b y + c through three of
    ``points`` (n, 3) that most points lie within ``threshold`` of (vertically).

    scikit-learn's ``RANSACRegressor(LinearRegression())`` written out for a plane:
    the same random samples (its sampler, seeded alike), the same trials, the same
    stops (``stop_n_inliers``, or enough trials for 99% confidence), ties in the count
    broken by the inliers' R^2 as it does; without its input checks and routing at
    every trial, which cost ten times the arithmetic.
    """
    random_state = check_random_state(seed)
    n = len(points)
    xy, z = points[:, :2], points[:, 2]
    best_count, best_score, best = 1, -np.inf, None
    trials = 0
    trial_limit: float = max_trials  # lowered as inliers are found (inf: no bound yet)
    while trials < trial_limit:
        trials += 1
        a, b, c = _least_squares_plane(points[sample_without_replacement(n, 3, random_state=random_state)])
        predicted = xy @ [a, b] + c
        inliers = np.abs(z - predicted) <= threshold
        count = int(np.count_nonzero(inliers))
        if count < best_count:
            continue
        score = _r2(z[inliers], predicted[inliers])
        if count == best_count and score < best_score:
            continue
        best_count, best_score, best = count, score, inliers
        trial_limit = min(trial_limit, _trials_for_confidence(count / n, 3, 0.99))
        if best_count >= stop_n_inliers:
            break
    if best is None:
        raise PerceptionError("no table in view: no plane through the depth image's points")
    return best


def _r2(observed: np.ndarray, predicted: np.ndarray) -> float:
    """The coefficient of determination of ``predicted`` for ``observed`` (n,) (scikit-learn's
    r2_score: 1 for a perfect fit of constant data, 0 for an imperfect one)."""
    residual = np.sum((observed - predicted) ** 2)
    total = np.sum((observed - observed.mean()) ** 2)
    if total == 0:
        return 1.0 if residual == 0 else 0.0
    return float(1 - residual / total)


def _trials_for_confidence(inlier_ratio: float, min_samples: int, probability: float) -> float:
    """Trials enough that one of them drew inliers alone with ``probability``
    (scikit-learn's RANSAC's _dynamic_max_trials)."""
    epsilon = np.spacing(1)
    nom = max(epsilon, 1 - probability)
    denom = max(epsilon, 1 - inlier_ratio ** min_samples)
    if denom == 1:
        return float("inf")
    return abs(float(np.ceil(np.log(nom) / np.log(denom))))


def _least_squares_plane(points: np.ndarray) -> tuple:
    """(a, b, c) of the plane z = a x + b y + c through world points (n, 3) by least
    squares (as LinearRegression fits it, centred, without its input checks, which cost
    more than the fit): through three points, the plane through them (the minimum-norm
    slope if they are collinear), as RANSAC's trials take it."""
    mean = points.mean(axis=0)
    centred = points - mean
    (a, b), *_ = np.linalg.lstsq(centred[:, :2], centred[:, 2], rcond=None)
    return float(a), float(b), float(mean[2] - a * mean[0] - b * mean[1])


def ray_plane_depth(rays_W: NDArray[np.float64], camera: CameraModel, c: float, a: float,
                    b: float) -> NDArray[np.float64]:
    """Depth (camera z), shape (...), at which each ray ``rays_W`` (..., 3), scaled to
    unit camera depth, meets the plane z = a x + b y + c (inf: parallel to it)."""
    t = camera.X_WC[:3, 3]
    # (t + s r) . (-a, -b, 1) = c  ->  s = (c - (t_z - a t_x - b t_y)) / (r_z - a r_x - b r_y)
    num = c - (t[2] - a * t[0] - b * t[1])
    den = rays_W[..., 2] - a * rays_W[..., 0] - b * rays_W[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(den) > 1e-9, num / den, np.inf)


def pixels_on_plane(pixels_rc: NDArray[np.float64], camera: CameraModel, c: float, a: float,
                    b: float) -> NDArray[np.float64]:
    """World (x, y), shape (n, 2), where the rays through sub-pixel positions (row, col),
    shape (n, 2), meet the plane z = a x + b y + c."""
    rays = pixel_rays(camera, pixels_rc[:, 0], pixels_rc[:, 1])
    s = ray_plane_depth(rays, camera, c, a, b)
    return (camera.X_WC[:3, 3] + rays * s[:, None])[:, :2]
