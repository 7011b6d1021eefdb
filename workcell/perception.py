"""Environmental perception: from the head camera's depth image to boxes on the table.

Steps (paper section 3): back-project the depth image to a world-frame point cloud
(the camera pose is known from the robot); find the table plane by RANSAC
(scikit-learn); mask what stands above it, minus the robot's own pixels (self-filter);
split the mask into objects (connected components, scipy); and measure each object as a
box: the height of its top face above the table, and its footprint from the boundary of
the top face.

The boundary is found at sub-pixel accuracy as the midpoint between the last reliable
top-face pixel and the first reliable pixel of another surface (unreliable pixels: no
depth, or on a depth step, as time-of-flight sensors give there), intersected with the
top-face plane, and a rectangle is fitted to those points by least squares with its yaw
refined. A boundary where the neighbouring surface is nearer the camera than the top face
is an occlusion: that side is reported as uncertain, never silently measured short.

A fully seen box's footprint (centre, yaw, length, width) is then fitted to the depth
image itself, analysis by synthesis: the box is rendered (ray-box intersection, the
table around it) with a slightly soft silhouette, so that its far sides settle midway
between the pixels either side of each depth step, while side-face pixels locate the
camera-facing sides continuously; pixels that the sensor dropped, which lie on depth
steps, say where the silhouette runs. With the colour camera's image (1920 x 1080,
beside the depth camera), the footprint is then fitted to the outlines of the box's
faces in colour, coarse to fine (:mod:`workcell.box_colour`): a colour pixel there is
about a third of a depth pixel and free of the depth noise, so this is what measures.
Where colour shows too little (no contrast against the table, a third surface near
every edge), the depth fit stands. Identified parts are fitted the same way with their
known size (:meth:`DetectedObject.refined_in_images`).

Yaw is canonical (see :mod:`workcell.objects`): length >= width, yaw of the length axis
in (-90, 90] degrees, for a square footprint in (-45, 45].

Accuracy (bench/bench_perception.py, random scenes 0-99, 9-frame median depth and one
colour frame): identified parts within 0.43 mm (median 0.04) and 0.32 degrees (median
0.03); the free measurement of sizes 0.16 mm at the median, 0.6 at the 95th percentile
and 2.3 at worst. Depth alone (the colour image washed out): positions within 1.6 mm,
yaws within 1.6 degrees, sizes within 3.9 mm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage, optimize, special
from sklearn.linear_model import LinearRegression, RANSACRegressor

from workcell.box_colour import ColourRegion, colour_evidence, colour_residuals
from workcell.camera import CameraModel, pixel_rays
from workcell.objects import SceneObject, canonical_box

__all__ = ["PerceptionParams", "DetectedObject", "PerceptionResult", "PerceptionError",
           "perceive", "perceive_frame", "fit_known_box"]


class PerceptionError(RuntimeError):
    """The scene cannot be perceived (no table in view, ...); the message says why."""


@dataclass(frozen=True)
class PerceptionParams:
    min_height: float = 0.006  # m above the table that counts as an object
    max_height: float = 0.5
    min_pixels: int = 40
    depth_step: float = 0.02  # m: a neighbourhood spanning more is unreliable
    max_gap_px: int = 4  # unreliable pixels allowed between top face and neighbour
    noise_at_1m: float = 0.0015  # sensor depth noise, sigma = noise_at_1m * z**2
    colour_noise: float = 3.0  # colour noise, standard deviation in levels of 255
    ransac_threshold: float = 0.008  # m
    seed: int = 0


@dataclass(frozen=True)
class DetectedObject:
    """A box found on the table.

    Attributes
    ----------
    position : array, shape (3,)
        Centre of the box, world frame (m).
    yaw : float
        Rad, canonical.
    size : array, shape (3,)
        Length, width, height above the table (m); length >= width.
    uncertain : tuple of str
        What could not be measured because something hides part of the object:
        any of "length", "width", "position", "yaw". Empty when fully seen.
    occluded_fraction : float
        Share of the top face's boundary hidden by something nearer the camera.
    """

    label: str
    position: np.ndarray
    yaw: float
    size: np.ndarray
    n_pixels: int
    uncertain: tuple = ()
    occluded_fraction: float = 0.0
    measured_in_colour: bool = False
    """Whether the footprint was fitted to the colour image (else to depth alone)."""
    evidence: np.ndarray | None = field(default=None, repr=False, compare=False)
    """World (x, y) points on the box's sides, shape (n, 2): what the fit used."""
    pixels: tuple | None = field(default=None, repr=False, compare=False)
    """(rows, cols) of the reliable pixels of the object and the table around it."""
    dropped: tuple | None = field(default=None, repr=False, compare=False)
    """(rows, cols) of the pixels without depth around the object (its depth steps)."""
    colour_region: ColourRegion | None = field(default=None, repr=False, compare=False)
    """Where the object's colour mixes only with the table's (no third surface near)."""

    def with_known_size(self, size) -> "DetectedObject":
        """This object refitted as a box of known ``size`` (l, w, h): a better pose.

        Once identified, a part's footprint is known: fitting a rectangle of that size to
        the boundary evidence fixes position and yaw far better than free measurement,
        above all for small parts (see :func:`fit_known_box`).
        """
        if self.evidence is None or len(self.evidence) < 5:
            return self
        centre, yaw = fit_known_box(self.evidence, size[:2], self.position[:2], self.yaw)
        yaw_c, size_c = canonical_box(yaw, size)
        position = np.array([centre[0], centre[1], self.position[2] - self.size[2] / 2 + size[2] / 2])
        return replace(self, position=position, yaw=yaw_c, size=np.array(size_c))

    def refined_in_images(self, size, depth: np.ndarray, camera: "CameraModel", table_z: float,
                         color: np.ndarray | None = None, color_camera: "CameraModel | None" = None):
        """This object, of known ``size``, fitted to the images themselves.

        Analysis by synthesis: the pose (x, y, yaw) whose rendered box best explains the
        colour image ``color`` seen by ``color_camera`` (default: the depth camera)
        about its faces' outlines (:func:`_fit_box_to_colour`); without a colour image
        or where it shows too little, the depth of the object's and the surrounding
        table's reliable pixels and the dropped pixels on its depth steps
        (:func:`_fit_box_to_depth`).
        """
        start = self.with_known_size(size) if self.uncertain else self
        if self.pixels is None:
            return start
        size = np.asarray(size, dtype=float)
        # The measured footprint may be turned by 90 degrees from the known one.
        yaw = start.yaw if (size[0] >= size[1]) == (self.size[0] >= self.size[1]) \
            else start.yaw + math.pi / 2
        pose0 = np.array([start.position[0], start.position[1], yaw, size[0], size[1]])
        free = np.array([True, True, True, False, False])
        colour = _colour_source(color, color_camera or camera, self.colour_region,
                                PerceptionParams().colour_noise)
        pose = None
        if colour is not None:
            # From a footprint already fitted in colour, the sharp stages suffice.
            stages = _KNOWN_STAGES if self.measured_in_colour else _COLOUR_STAGES
            pose = _fit_box_to_colour(colour, pose0, size[2], table_z, free=free, stages=stages)
        if pose is None:
            dropped = self.dropped if self.dropped is not None else (np.zeros(0, int),) * 2
            evidence = _depth_evidence(depth, camera, self.pixels, dropped, PerceptionParams().noise_at_1m,
                                       pose0, size[2], table_z)
            pose = _fit_box_to_depth(evidence, pose0, size[2], table_z, free=free, softness=_SOFTNESS_KNOWN)
        yaw_c, size_c = canonical_box(float(pose[2]), size)
        return replace(self, position=np.array([pose[0], pose[1], table_z + size[2] / 2]),
                       yaw=yaw_c, size=np.array(size_c))

    def as_scene_object(self) -> SceneObject:
        return SceneObject(self.label, tuple(map(float, self.position)), float(self.yaw),
                           tuple(map(float, self.size)))

    def to_dict(self) -> dict:
        return {"label": self.label, "position": [float(v) for v in self.position],
                "yaw": float(self.yaw), "yaw_deg": math.degrees(self.yaw),
                "size": [float(v) for v in self.size], "n_pixels": self.n_pixels,
                "uncertain": list(self.uncertain), "occluded_fraction": self.occluded_fraction,
                "measured_in": "colour" if self.measured_in_colour else "depth"}


@dataclass
class PerceptionResult:
    objects: list
    table_height: float  # z of the table plane under the objects (m)
    table_normal: np.ndarray
    seconds: dict = field(default_factory=dict)  # time per step
    warnings: list = field(default_factory=list)


_RAYS_CACHE: dict = {}


def _rays(camera: CameraModel, shape) -> np.ndarray:
    """World direction of every pixel's ray, scaled to unit camera depth, (h, w, 3)."""
    key = (camera.fx, camera.fy, camera.cx, camera.cy, shape, np.asarray(camera.X_WC).tobytes())
    rays = _RAYS_CACHE.get(key)
    if rays is None:
        h, w = shape
        rays = pixel_rays(camera, np.arange(h)[:, None], np.arange(w)[None, :])
        _RAYS_CACHE.clear()  # one camera at a time
        _RAYS_CACHE[key] = rays
    return rays


def _back_project(depth: np.ndarray, camera: CameraModel):
    valid = np.isfinite(depth) & (depth > 0)
    z = np.where(valid, depth, 0.0)
    rays_W = _rays(camera, depth.shape)
    points = camera.X_WC[:3, 3] + rays_W * z[..., None]
    return points, rays_W, valid


def _depth_steps(depth: np.ndarray, valid: np.ndarray, step: float) -> np.ndarray:
    """Pixels whose 4-neighbourhood spans a depth step (unreliable on a ToF sensor)."""
    d = np.pad(np.where(valid, depth, np.nan), 1, constant_values=np.nan)
    around = np.stack([d[1:-1, 1:-1], d[:-2, 1:-1], d[2:, 1:-1], d[1:-1, :-2], d[1:-1, 2:]])
    return (np.fmax.reduce(around) - np.fmin.reduce(around)) > step


def _table_plane(points, valid, params):
    """Plane z = a x + b y + c of the largest near-horizontal surface, by RANSAC."""
    sample = points[::4, ::4][valid[::4, ::4]]
    if len(sample) < 500:
        raise PerceptionError("no table in view: the depth image has almost no valid pixels")
    # A plane under most of the image is the table: no need to try further.
    ransac = RANSACRegressor(LinearRegression(), residual_threshold=params.ransac_threshold,
                             random_state=params.seed, max_trials=200,
                             stop_n_inliers=int(0.6 * len(sample)))
    ransac.fit(sample[:, :2], sample[:, 2])
    inliers = ransac.inlier_mask_
    a, b = ransac.estimator_.coef_
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    if inliers.mean() < 0.2 or normal[2] < math.cos(math.radians(10)):
        raise PerceptionError(
            "no table in view: no horizontal plane covers a fifth of the image "
            f"(best: {100 * inliers.mean():.0f}% of the pixels, tilted {math.degrees(math.acos(normal[2])):.0f} deg)")
    for _ in range(2):  # least squares on the inliers, which then are those of the refit
        refit = LinearRegression().fit(sample[inliers, :2], sample[inliers, 2])
        inliers = np.abs(refit.predict(sample[:, :2]) - sample[:, 2]) < params.ransac_threshold
    a, b = refit.coef_
    normal = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
    return normal, float(refit.intercept_), (float(a), float(b)), float(np.median(sample[inliers, 2]))


def _rectangle_fit(points_2d: np.ndarray, yaw0: float):
    """Least-squares rectangle through boundary points, shape (n, 2).

    Returns the yaw, the offsets of the four sides (+x, -x, +y, -y of the box frame, along
    its axes) and the side each point was given to (0..3).
    """

    def assign(yaw):
        c, s = math.cos(yaw), math.sin(yaw)
        local = points_2d @ np.array([[c, -s], [s, c]])
        centre = 0.5 * (local.max(0) + local.min(0))
        rel = local - centre
        half = np.maximum(np.abs(rel).max(0), 1e-6)
        # Each point belongs to the side it is nearest to, relative to the extent.
        score = np.abs(rel) / half
        axis = np.argmax(score, axis=1)
        sign = np.sign(rel[np.arange(len(rel)), axis])
        side = axis * 2 + (sign < 0)
        return local, side

    def cost(yaw):
        local, side = assign(yaw)
        total = 0.0
        for k in range(4):
            values = local[side == k, k // 2]
            if len(values) > 1:
                total += np.sum((values - np.median(values)) ** 2)
        return total

    yaw = optimize.minimize_scalar(cost, bounds=(yaw0 - math.radians(3), yaw0 + math.radians(3)),
                                   method="bounded", options={"xatol": 1e-3}).x
    local, side = assign(yaw)
    offsets = np.full(4, np.nan)
    for k in range(4):
        values = local[side == k, k // 2]
        if len(values):
            offsets[k] = np.median(values)
    return yaw, offsets, side


def _dominant_yaw(points_2d: np.ndarray, bin_size: float = 0.0025) -> float:
    """Yaw in [0, 90) deg at which the points pile up most on lines along both axes.

    The boundary and side-face points of a box lie on four lines, two per axis: turned
    to the box's yaw, their projections on each axis bunch into two sharp peaks. The sum
    of squared histogram counts measures that, without assigning points to sides.
    """
    def sharpness(yaws: np.ndarray) -> np.ndarray:
        total = np.zeros(len(yaws))
        for phase in (0.0, 0.5):  # two bin phases, so that a peak split by a bin edge counts
            for axis_angle in (yaws, yaws + math.pi / 2):
                directions = np.stack([np.cos(axis_angle), np.sin(axis_angle)])
                projection = points_2d @ directions  # (n, angles)
                bins = np.floor((projection - projection.min(axis=0)) / bin_size + phase).astype(int)
                width = bins.max() + 1
                flat = (bins + np.arange(len(yaws)) * width).ravel()
                counts = np.bincount(flat, minlength=len(yaws) * width).reshape(len(yaws), width)
                total += np.sum(counts.astype(float) ** 2, axis=1)
        return total

    coarse = np.radians(np.arange(0.0, 90.0, 1.0))
    best = coarse[int(np.argmax(sharpness(coarse)))]
    fine = best + np.radians(np.arange(-1.5, 1.51, 0.1))
    return float(fine[int(np.argmax(sharpness(fine)))])


def _boundary_points(top, other, nearer, max_gap: int):
    """Sub-pixel top-face boundary crossings along rows and columns of a window.

    ``top``: top-face pixels; ``other``: reliable pixels of other surfaces; ``nearer``:
    of those, the ones nearer the camera than the top face (occluders). Returns crossing
    pixel coordinates (row, col, scan axis: 1 along rows, 0 along columns); the ends of
    top runs whose boundary could not be seen (an occluder, or no data beyond), as
    (row, col); and how many of those were occluders.
    """
    crossings, blind, occluded = [], [], 0
    for axis in (0, 1):
        T = top if axis == 1 else top.T
        O = other if axis == 1 else other.T
        N = nearer if axis == 1 else nearer.T
        for r in range(T.shape[0]):
            t_idx = np.flatnonzero(T[r])
            if len(t_idx) == 0:
                continue
            o_idx = np.flatnonzero(O[r])
            for first, step in ((t_idx[0], -1), (t_idx[-1], 1)):
                # nearest reliable other pixel beyond the end of the top run
                beyond = o_idx[o_idx < first] if step < 0 else o_idx[o_idx > first]
                k = None if len(beyond) == 0 else (beyond[-1] if step < 0 else beyond[0])
                gap = np.inf if k is None else abs(k - first) - 1
                if gap > 2 * max_gap or (gap <= max_gap and N[r, k]):
                    occluded += int(gap <= max_gap)
                    blind.append((r, first) if axis == 1 else (first, r))
                    continue
                if gap > max_gap:
                    continue  # a smeared stretch: neither a measurement nor hidden
                mid = 0.5 * (first + k)
                crossings.append((r, mid, 1) if axis == 1 else (mid, r, 0))
    return (np.array(crossings, dtype=float).reshape(-1, 3),
            np.array(blind, dtype=float).reshape(-1, 2), occluded)


def perceive_frame(frame, params: PerceptionParams = PerceptionParams()) -> PerceptionResult:
    """:func:`perceive` on a :class:`workcell.camera.Frame`: its depth, robot mask and
    full-resolution colour image."""
    return perceive(frame.depth, frame.camera, frame.robot_mask, params,
                    color=frame.color_hd, color_camera=frame.color_camera)


def perceive(depth: np.ndarray, camera: CameraModel, robot_mask: np.ndarray | None = None,
             params: PerceptionParams = PerceptionParams(),
             color: np.ndarray | None = None, color_camera: CameraModel | None = None) -> PerceptionResult:
    """Boxes on the table in one depth image, array shape (h, w), metres.

    ``robot_mask``, shape (h, w), marks the robot's own pixels (self-filter).
    ``color``, shape (H, W, 3), uint8, a colour image seen by ``color_camera`` (by
    default the depth camera: a registered image): with it, each footprint is then
    fitted to the outlines of the box's faces in colour (:mod:`workcell.box_colour`).

    Raises
    ------
    PerceptionError
        When no table is in view, or nothing stands on it.
    """
    seconds = {}
    start = time.perf_counter()
    depth = np.asarray(depth, dtype=np.float64)
    points, rays, valid = _back_project(depth, camera)
    unreliable = ~valid | _depth_steps(depth, valid, params.depth_step)
    near_hole = ndimage.binary_dilation(~valid, structure=np.ones((3, 3)))
    if robot_mask is not None:
        unreliable |= robot_mask
    seconds["point_cloud"] = time.perf_counter() - start

    start = time.perf_counter()
    normal, intercept, (a, b), table_z = _table_plane(points, valid & ~unreliable, params)
    height = (points[..., 2] - (a * points[..., 0] + b * points[..., 1] + intercept)) * normal[2]
    seconds["table_plane"] = time.perf_counter() - start

    start = time.perf_counter()
    above = ~unreliable & (height > params.min_height) & (height < params.max_height)
    above = ndimage.binary_opening(above, structure=np.ones((2, 2)))
    labels, n = ndimage.label(above, structure=np.ones((3, 3)))
    seconds["segmentation"] = time.perf_counter() - start

    start = time.perf_counter()
    objects, warnings = [], []
    h_img, w_img = depth.shape
    # Objects that touch in the image (one in front of another) share a component: the
    # highest one is measured first, the pixels it explains are taken out, and what is
    # left is measured again.
    queue = [(k, window, np.inf) for k, window in enumerate(ndimage.find_objects(labels), start=1)]
    next_label = n + 1
    while queue:
        k, window, parent_height = queue.pop(0)
        if window is None or np.count_nonzero(labels[window] == k) < params.min_pixels:
            continue
        r0, r1 = max(window[0].start - 6, 0), min(window[0].stop + 6, h_img)
        c0, c1 = max(window[1].start - 6, 0), min(window[1].stop + 6, w_img)
        win = (slice(r0, r1), slice(c0, c1))
        component = labels[win] == k
        hts = height[win][component]
        z_cam = depth[win][component]
        # The top face: the highest height level with real support.
        bins = np.arange(params.min_height, hts.max() + 0.003, 0.003)
        counts, edges = np.histogram(hts, bins=bins)
        strong = np.flatnonzero(counts >= max(8, 0.08 * counts.max()))
        top_level = edges[strong[-1]] + 0.0015
        sigma = params.noise_at_1m * np.median(z_cam) ** 2
        band = max(0.004, 3 * sigma)
        near_top = np.abs(hts - top_level) < band + 0.003
        top_height = float(np.median(hts[near_top]))
        if top_height > parent_height - 0.01:
            continue  # what is left of a taller object is the same object, not another
        # A side face's top rows lie within noise of the top: a 3 x 3 median of the
        # height (a third of the noise) tells them apart from the top face itself.
        smooth = _nan_median3(np.where(component & ~unreliable[win], height[win], np.nan))
        top = component & (np.abs(height[win] - top_height) < band) & ~unreliable[win] \
            & (smooth > top_height - max(0.0015, band / 3))
        top = ndimage.binary_opening(top, structure=np.ones((2, 2)))
        if top.sum() < params.min_pixels // 2:
            continue
        # Neighbour surfaces, and which of them are nearer the camera than the top face
        # at that pixel (occluders: another object in front, or the robot).
        top_plane = intercept + top_height / normal[2]  # z = a x + b y + top_plane
        plane_depth = _ray_plane_depth(rays[win], camera, top_plane, a, b)
        # A neighbour of a dropped pixel may be a smeared ("flying") one that the step
        # test missed: it may not stand for another surface at a boundary.
        other = ~unreliable[win] & ~top & ~near_hole[win]
        nearer = other & (depth[win] < plane_depth - 0.01)
        if robot_mask is not None:
            # Robot pixels are occluders when they are in front of the object.
            robot_near = robot_mask[win] & valid[win] & (depth[win] < plane_depth - 0.01)
            other |= robot_near
            nearer |= robot_near
        # ... and symmetrically, nor may a top pixel beside a dropped one.
        crossings, blind, occluded = _boundary_points(top & ~near_hole[win], other, nearer,
                                                      params.max_gap_px)
        if len(crossings) < 8:
            continue
        pixels = crossings[:, :2] + [r0, c0]
        xy = _pixels_on_plane(pixels, camera, top_plane, a, b)
        # The direction each scan ran in, on the top plane: a crossing says little about
        # a side that the scan ran along.
        step = np.where(crossings[:, 2:] == 1, [[0.0, 0.5]], [[0.5, 0.0]])
        scan = (_pixels_on_plane(pixels + step, camera, top_plane, a, b)
                - _pixels_on_plane(pixels - step, camera, top_plane, a, b))
        scan /= np.linalg.norm(scan, axis=1, keepdims=True)
        faces = component & ~top & ~unreliable[win] & (height[win] > 0.2 * top_height) \
            & (height[win] < 0.85 * top_height)
        yaw0 = _dominant_yaw(np.vstack([xy, points[win][faces][:, :2]]))
        yaw, offsets, side = _rectangle_fit(xy, yaw0)
        # Sides that face the camera show their vertical face: its points locate the
        # edge better than the top face's boundary, which the face's top rows blur.
        yaw, offsets, evidence = _refit_with_side_faces(
            xy, side, scan, yaw, offsets, points[win][faces][:, :2], camera.X_WC[:2, 3])
        offsets = _bound_unseen_sides(offsets, yaw, points[win][top][:, :2])
        c, s_ = math.cos(yaw), math.sin(yaw)
        centre = np.array([[c, -s_], [s_, c]]) @ [(offsets[0] + offsets[1]) / 2, (offsets[2] + offsets[3]) / 2]
        length, width = offsets[0] - offsets[1], offsets[2] - offsets[3]
        uncertain = []
        occluded_fraction = occluded / max(1, occluded + len(crossings))
        counts = np.array([len(e) for e in evidence])
        blind_xy = _pixels_on_plane(blind + [r0, c0], camera, top_plane, a, b)
        blind_counts = _side_counts(blind_xy, centre, yaw, offsets)
        # A side is unmeasured where more of its boundary was hidden than seen.
        unmeasured = (counts == 0) | (blind_counts >= np.maximum(2, counts))
        if np.any(unmeasured):
            uncertain = _uncertain_axes(unmeasured)
        touches_border = r0 == 0 or c0 == 0 or r1 == h_img or c1 == w_img
        if touches_border:
            uncertain = sorted(set(uncertain) | {"length", "width", "position"})
            warnings.append(f"object_{len(objects) + 1}: at the edge of the image, partly out of view")
        # The footprint fitted to the depth image, on the pixels it may explain (the
        # component may hold another object that touches this one in the image).
        z_table = a * centre[0] + b * centre[1] + intercept
        mine = _own_pixels(component, top, points[win][..., :2], centre, yaw, (length, width),
                           camera.X_WC[:2, 3])
        fit_pixels = _fit_pixels(mine, height[win], unreliable[win], labels[win], r0, c0)
        dropped = _dropped_pixels(mine, ~valid[win], component & ~mine, r0, c0)
        others = (labels[win] != 0) & ~mine
        if robot_mask is not None:
            others |= robot_mask[win]
        colour_region = ColourRegion(camera, r0, c0, _colour_usable(others, r0, c0, depth.shape),
                                     points[win][others & valid[win]])
        in_colour = False
        if not uncertain:
            start_pose = [centre[0], centre[1], yaw, length, width]
            in_depth = _depth_evidence(depth, camera, fit_pixels, dropped, params.noise_at_1m,
                                       start_pose, top_height, z_table)
            colour = _colour_source(color, color_camera or camera, colour_region, params.colour_noise)
            centre, yaw, length, width, in_colour = _refine_footprint(
                in_depth, centre, yaw, length, width, top_height, z_table, colour=colour)
            length, width = max(length, 1e-3), max(width, 1e-3)
        z_table = a * centre[0] + b * centre[1] + intercept
        position = np.array([centre[0], centre[1], z_table + top_height / 2])
        yaw_c, size = canonical_box(yaw, (length, width, top_height))
        if abs(width - length) > 1e-9 and size[0] != length:
            uncertain = [{"length": "width", "width": "length"}.get(u, u) for u in uncertain]
        explained = _inside_box(points[win][..., :2], centre, yaw, (length, width), 0.008) & component
        rest = component & ~explained
        if np.count_nonzero(rest) >= 2 * params.min_pixels:
            parts, _ = ndimage.label(rest, structure=np.ones((3, 3)))
            labels[win][explained] = 0
            for j, sub in enumerate(ndimage.find_objects(parts), start=1):
                if np.count_nonzero(parts[sub] == j) < params.min_pixels:
                    continue
                labels[win][parts == j] = next_label
                queue.append((next_label, (slice(sub[0].start + r0, sub[0].stop + r0),
                                           slice(sub[1].start + c0, sub[1].stop + c0)), top_height))
                next_label += 1
        objects.append(DetectedObject(
            label=f"object_{len(objects) + 1}", position=position, yaw=yaw_c, size=np.array(size),
            n_pixels=int(component.sum()), uncertain=tuple(sorted(set(uncertain))),
            occluded_fraction=float(occluded_fraction), measured_in_colour=in_colour,
            evidence=np.vstack(evidence),
            pixels=fit_pixels, dropped=dropped, colour_region=colour_region))
    seconds["boxes"] = time.perf_counter() - start
    if not objects:
        raise PerceptionError("the table is empty: nothing stands on it higher than "
                              f"{1000 * params.min_height:g} mm")
    return PerceptionResult(objects=objects, table_height=table_z,
                            table_normal=normal, seconds=seconds, warnings=warnings)


def _refit_with_side_faces(crossings_xy, crossing_side, scan, yaw, offsets, face_points,
                           camera_xy):
    """Refit the rectangle on unbiased evidence: side-face points for the sides that face
    the camera, top-face boundary crossings for the sides that face away.

    The top face's boundary on a camera-facing side is blurred outwards by the side
    face's top rows, whose heights lie within noise of the top; the side face itself,
    well below the top, locates that edge exactly. ``face_points``, shape (n, 2): world
    (x, y) of the object's pixels between 20% and 85% of its height.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    camera_local = camera_xy @ R
    facing = [((1.0 if k % 2 == 0 else -1.0) * (camera_local[k // 2] - offsets[k])) > 0 for k in range(4)]
    local = face_points @ R
    out = offsets.copy()
    groups = {}
    for _ in range(3):  # assignment and offsets sharpen each other
        distance = np.full((len(local), 4), np.inf)
        for k in range(4):
            if facing[k]:
                distance[:, k] = np.abs(local[:, k // 2] - out[k])
        nearest = np.argmin(distance, axis=1)
        groups = {}
        for k in range(4):
            other = 1 - k // 2
            lo, hi = out[2 * other + 1], out[2 * other]
            mine = facing[k] & (nearest == k) & (distance[:, k] < 0.025) \
                & (local[:, other] > lo + 0.006) & (local[:, other] < hi - 0.006)
            if np.count_nonzero(mine) >= 12:
                groups[k] = face_points[mine]
                out[k] = float(np.median(local[mine, k // 2]))
    crossing_local = crossings_xy @ R
    scan_local = scan @ R
    for k in range(4):
        if k in groups:
            continue
        axis, other = k // 2, 1 - k // 2
        lo, hi = out[2 * other + 1], out[2 * other]
        # Crossings away from the corners, from scans that ran across the side.
        usable = (crossing_side == k) & (crossing_local[:, other] > lo + 0.004) \
            & (crossing_local[:, other] < hi - 0.004) & (np.abs(scan_local[:, axis]) > 0.5)
        if np.count_nonzero(usable) < 3:
            usable = crossing_side == k
        groups[k] = crossings_xy[usable]
    groups = [(k, groups[k]) for k in range(4)]

    def local_values(yaw_, k, pts):
        c_, s_ = math.cos(yaw_), math.sin(yaw_)
        return pts @ np.array([c_, s_]) if k // 2 == 0 else pts @ np.array([-s_, c_])

    def cost(yaw_):
        return sum(np.sum((v - np.median(v)) ** 2) for k, pts in groups if len(pts) > 1
                   for v in [local_values(yaw_, k, pts)])

    yaw = optimize.minimize_scalar(cost, bounds=(yaw - math.radians(2), yaw + math.radians(2)),
                                   method="bounded", options={"xatol": 1e-3}).x
    for k, pts in groups:
        if len(pts):
            out[k] = float(np.median(local_values(yaw, k, pts)))
    return yaw, out, [pts for _, pts in groups]


def _own_pixels(component, top, xy, centre, yaw: float, size_lw, camera_xy,
                margin: float = 0.012, inside: float = 0.003) -> np.ndarray:
    """Which pixels of ``component`` (h, w) can be the box's own: within ``margin`` (m)
    of its rectangle (``xy``, shape (h, w, 2), world points), and, unless on the top
    face (``top``), not beyond (less ``inside``) a side that faces away from the camera:
    a box shows no face there, what is seen past the top's far edge is another surface.
    """
    local = _to_box_frame(xy, centre, yaw)
    camera_local = _to_box_frame(camera_xy, centre, yaw)
    half = np.asarray(size_lw) / 2
    own = component & np.all(np.abs(local) <= half + margin, axis=-1)
    for axis in (0, 1):
        for sign in (1.0, -1.0):
            if sign * camera_local[axis] < half[axis]:  # this side faces away
                own &= top | (sign * local[..., axis] < half[axis] - inside)
    return own


def _bound_unseen_sides(offsets, yaw: float, top_xy: np.ndarray) -> np.ndarray:
    """Side offsets (+x, -x, +y, -y of the box frame), shape (4,), with any side that
    no evidence located (NaN) put at the farthest top-face point ``top_xy`` (n, 2)
    that way: a lower bound, so that the centre and size stay defined."""
    if not np.any(np.isnan(offsets)):
        return offsets
    c, s = math.cos(yaw), math.sin(yaw)
    local = top_xy @ np.array([[c, -s], [s, c]])
    bounds = [local[:, 0].max(), local[:, 0].min(), local[:, 1].max(), local[:, 1].min()]
    return np.where(np.isnan(offsets), bounds, offsets)


def _to_box_frame(xy: np.ndarray, centre, yaw: float) -> np.ndarray:
    """World (x, y) points, shape (..., 2), in the frame of a rectangle at centre, yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (xy - np.asarray(centre)) @ np.array([[c, -s], [s, c]])


def _inside_box(xy: np.ndarray, centre, yaw: float, size_lw, margin: float) -> np.ndarray:
    """Which points (..., 2) lie inside the rectangle grown by ``margin``."""
    local = _to_box_frame(xy, centre, yaw)
    half = np.asarray(size_lw) / 2 + margin
    return np.all(np.abs(local) <= half, axis=-1)


def _fit_pixels(component, height, unreliable, labels, r0, c0, margin: int = 7):
    """The reliable pixels that tell where the box is: the object's near its outline and
    on its side faces, and the table's within ``margin`` (a top face's interior says
    nothing about the pose)."""
    grown = ndimage.binary_dilation(component, iterations=margin)
    table = grown & ~component & (labels == 0) & (np.abs(height) < 0.004)
    interior = ndimage.binary_erosion(component, iterations=3)
    use = ((component & ~interior) | table) & ~unreliable
    rows, cols = np.nonzero(use)
    return rows + r0, cols + c0


def _colour_usable(others, r0, c0, image_shape, margin: int = 2) -> np.ndarray:
    """Which pixels of the window, shape like ``others``, may lend their colour: none
    within ``margin`` of ``others`` (another object, the robot) or of the image's border."""
    usable = ~ndimage.binary_dilation(others, iterations=margin)
    rows, cols = np.indices(others.shape)
    usable &= (rows + r0 >= margin) & (cols + c0 >= margin) & (rows + r0 < image_shape[0] - margin) \
        & (cols + c0 < image_shape[1] - margin)
    return usable


def _colour_source(color, camera, region, noise) -> "_ColourSource | None":
    if color is None or camera is None or region is None:
        return None
    return _ColourSource(np.asarray(color), camera, region, noise)


def _dropped_pixels(mine, dropped, others, r0, c0, margin: int = 3):
    """Pixels without depth, (rows, cols), within ``margin`` of the object's pixels
    ``mine`` and not of ``others``: the sensor drops pixels on depth steps, its
    silhouette."""
    near = ndimage.binary_dilation(mine, iterations=margin)
    others = ndimage.binary_dilation(others, iterations=margin)
    rows, cols = np.nonzero(dropped & near & ~others)
    return rows + r0, cols + c0


def fit_known_box(evidence_xy: np.ndarray, size_lw, centre0, yaw0: float):
    """Centre (2,) and yaw of a rectangle of known size that best fits boundary points.

    Robust least squares (scipy, soft-L1 loss at 2 mm) on each point's distance to the
    rectangle's outline, from the measured pose and from it turned by 90 degrees (a
    near-square footprint may have been measured with length and width swapped).
    """
    half = np.asarray(size_lw, dtype=float) / 2

    def residuals(p):
        local = _to_box_frame(evidence_xy, p[:2], p[2])
        outside = np.maximum(np.abs(local) - half, 0.0)
        inside = np.min(half - np.abs(local), axis=1)
        return np.where(np.any(outside > 0, axis=1), np.linalg.norm(outside, axis=1), inside)

    best = None
    for turn in (0.0, math.pi / 2):
        fit = optimize.least_squares(residuals, [centre0[0], centre0[1], yaw0 + turn],
                                     loss="soft_l1", f_scale=0.002)
        if best is None or fit.cost < best.cost:
            best = fit
    return best.x[:2], float(best.x[2])


def _nan_median3(values: np.ndarray) -> np.ndarray:
    """3 x 3 median of each pixel's reliable neighbours (NaN: not reliable)."""
    padded = np.pad(values, 1, constant_values=np.nan)
    h, w = values.shape
    stack = np.sort(np.stack([padded[i: i + h, j: j + w] for i in range(3) for j in range(3)]), axis=0)
    n = np.count_nonzero(~np.isnan(stack), axis=0)  # NaNs sort last
    low = np.take_along_axis(stack, np.maximum(n - 1, 0)[None] // 2, axis=0)[0]
    high = np.take_along_axis(stack, (n // 2)[None], axis=0)[0] if stack.shape[0] else low
    return np.where(n > 0, 0.5 * (low + high), np.nan)


def _side_counts(xy: np.ndarray, centre, yaw: float, offsets) -> np.ndarray:
    """How many points lie nearest each side (+x, -x, +y, -y) of the fitted rectangle."""
    if len(xy) == 0:
        return np.zeros(4, dtype=int)
    local = _to_box_frame(xy, centre, yaw)
    half = np.array([offsets[0] - offsets[1], offsets[2] - offsets[3]]) / 2
    distance = np.stack([np.abs(local[:, 0] - half[0]), np.abs(local[:, 0] + half[0]),
                         np.abs(local[:, 1] - half[1]), np.abs(local[:, 1] + half[1])], axis=1)
    return np.bincount(np.argmin(distance, axis=1), minlength=4)


def _uncertain_axes(unmeasured) -> list:
    """What unmeasured sides (+x, -x, +y, -y) leave uncertain."""
    out = {"position"}
    if unmeasured[0] or unmeasured[1]:
        out.add("length")
    if unmeasured[2] or unmeasured[3]:
        out.add("width")
    if unmeasured.sum() >= 3:
        out.add("yaw")
    return sorted(out)


def _ray_plane_depth(rays_W, camera, c, a, b):
    """Depth (camera z) at which each ray meets the plane z = a x + b y + c."""
    t = camera.X_WC[:3, 3]
    # (t + s r) . (-a, -b, 1) = c  ->  s = (c - (t_z - a t_x - b t_y)) / (r_z - a r_x - b r_y)
    num = c - (t[2] - a * t[0] - b * t[1])
    den = rays_W[..., 2] - a * rays_W[..., 0] - b * rays_W[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(den) > 1e-9, num / den, np.inf)


def _pixels_on_plane(pixels_rc, camera, c, a, b):
    """World (x, y) where the rays through sub-pixel positions (row, col) meet the plane."""
    rays = pixel_rays(camera, pixels_rc[:, 0], pixels_rc[:, 1])
    s = _ray_plane_depth(rays, camera, c, a, b)
    return (camera.X_WC[:3, 3] + rays * s[:, None])[:, :2]


def _box_slabs(origin, rays, poses, height, table_z):
    """Where each ray enters and leaves the slabs of boxes standing on the table.

    Parameters
    ----------
    origin : array, shape (3,)
        Camera position, world frame.
    rays : array, shape (n, 3)
        World ray directions, scaled to unit camera depth.
    poses : array, shape (k, 5)
        Boxes as (x, y, yaw, length, width), world frame.
    height : float
        Box height (m); the boxes stand on the table plane z = ``table_z``.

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
    near = np.full((len(poses), len(rays)), -np.inf)
    far = np.full((len(poses), len(rays)), np.inf)
    # Each slab |o + t d| <= half along an axis holds for t in o/d -+ half/|d|.
    for o, d, half in ((c * ox + s * oy, c * rays[:, 0] + s * rays[:, 1], poses[:, 3:4] / 2),
                       (c * oy - s * ox, c * rays[:, 1] - s * rays[:, 0], poses[:, 4:5] / 2),
                       (origin[2] - table_z - height / 2, rays[:, 2], height / 2)):
        inverse = 1.0 / np.where(np.abs(d) < 1e-12, 1e-12, d)
        centre, spread = -o * inverse, half * np.abs(inverse)
        np.maximum(near, centre - spread, out=near)
        np.minimum(far, centre + spread, out=far)
    return near, far


def _soft_box_depth(origin, rays, poses, height, table_z, softness):
    """Depth along each ray to boxes standing on the table, with a soft silhouette.

    A pixel's depth is the box's where its ray passes well inside the box, the table's
    where it passes well outside, and a blend within ``softness`` (m, of ``far - near``
    in :func:`_box_slabs`) of the silhouette: the depth becomes a smooth function of the
    pose, so that pixels on either side of a depth step pull the step to the middle
    between them. Arguments as :func:`_box_slabs`; returns depths, shape (k, n).
    """
    near, far = _box_slabs(origin, rays, poses, height, table_z)
    table = (table_z - origin[2]) / rays[:, 2]  # (n,)
    inside = special.expit((far - near) / softness)
    return table + inside * (np.clip(near, 0.0, table) - table)


@dataclass(frozen=True)
class _DepthEvidence:
    """What a box fit to the depth image explains.

    ``measured``, ``sigma``: shape (n,), depth and its noise at reliable pixels whose
    rays are ``rays``, shape (n, 3); ``edge_xy``, shape (s, m, 2): where the rays of
    pixels that the sensor dropped around the box (on a depth step: its silhouette)
    cross planes from the top face's down to the table's.
    """

    origin: np.ndarray
    rays: np.ndarray
    measured: np.ndarray
    sigma: np.ndarray
    edge_xy: np.ndarray


_EDGE_SCALE = 0.003  # m: a dropped pixel's spread about the silhouette
# Softness (m) of the rendered silhouette: free measurement needs it to place the far
# sides between the pixels either side of each step; with a known size, a sharp one
# lets the side faces' pixels decide the pose.
_SOFTNESS_FREE = 0.004
_ROBUST_SCALE = 3.0  # Cauchy scale of the residuals, in sigmas
_SOFTNESS_KNOWN = 0.0005
_MIN_CONTRAST = 25.0  # levels of 255 between a box and the table for its colour to count
# Colour fit stages, coarse to fine: (edge slope 1/px, band px, iterations, at most pixels),
# see workcell.box_colour. A free footprint starts from the depth fit, some pixels of the
# colour image off: blurred edges over a wide band first. A known size starts from a
# footprint already fitted in colour: the sharp stage alone.
_COLOUR_STAGES = ((1.5, 5.0, 5, 500), (7.0, 2.0, 5, 1000))
_KNOWN_STAGES = ((7.0, 2.0, 5, 1000),)


def _fit_box_to_depth(evidence: _DepthEvidence, pose0, height, table_z, free, softness,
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
    free = np.flatnonzero(free)
    steps = _STEPS[free]
    probe = _probes(free)
    e = evidence

    def evaluate(pose):
        rendered = _soft_box_depth(e.origin, e.rays, pose + probe, height, table_z, softness)
        r = (e.measured - rendered) / e.sigma  # (1 + free, n)
        if e.edge_xy.shape[1]:
            r = np.hstack([r, _outline_distance(e.edge_xy, pose + probe) / _EDGE_SCALE])
        return r[0], (r[1:] - r[0]).T / steps  # (n,), (n, free)

    return _levenberg_marquardt(evaluate, np.asarray(pose0, dtype=float), free, steps, iterations)


@dataclass(frozen=True)
class _ColourSource:
    """A colour image, its camera, and where in it an object's colour may be read."""

    color: np.ndarray
    camera: CameraModel
    region: ColourRegion
    noise: float


def _fit_box_to_colour(source: _ColourSource, pose0, height, table_z, free, stages=_COLOUR_STAGES):
    """Box pose (and footprint) that best explains the colour image near an object
    (:func:`workcell.box_colour.colour_residuals`), or None where the image shows too
    little of it (no contrast against the table, hidden).

    Colour edges are sharp, so the fit is coarse to fine: the edges rendered blurred
    over a wide band of pixels first (a wide basin around a start some pixels off),
    then sharper over narrower bands, each band taken about the pose found so far.
    Arguments as :func:`_fit_box_to_depth`.
    """
    free = np.flatnonzero(free)
    steps = _STEPS[free]
    probe = _probes(free)
    pose = np.asarray(pose0, dtype=float)
    for slope, band, iterations, max_pixels in stages:
        evidence = colour_evidence(source.color, source.camera, source.region, pose, height, table_z,
                                   source.noise, band_px=band, max_pixels=int(max_pixels))
        if len(evidence) < 20 or evidence.contrast < _MIN_CONTRAST:
            return None

        def evaluate(p):
            return colour_residuals(evidence, source.camera, p, height, table_z, slope, probe[1:])

        pose = _levenberg_marquardt(evaluate, pose, free, steps, int(iterations))
    return pose


_STEPS = np.array([2e-4, 2e-4, 2e-3, 2e-4, 2e-4])  # finite-difference steps of (x, y, yaw, l, w)


def _probes(free) -> np.ndarray:
    """Pose offsets, shape (1 + len(free), 5): none, then each free one's step."""
    probe = np.zeros((len(free) + 1, 5))
    probe[np.arange(1, len(free) + 1), free] = _STEPS[free]
    return probe


def _levenberg_marquardt(evaluate, pose, free, steps, iterations):
    """Minimise the Cauchy cost of ``evaluate(pose)`` -> (residuals (n,), Jacobian
    (n, len(free))) over ``pose[free]``; stops when a step is below a fifth of
    ``steps`` (the finite-difference steps) or the damping runs away."""
    def cost(r):
        return float(np.sum(np.log1p((r / _ROBUST_SCALE) ** 2)))

    pose = pose.copy()
    r, J = evaluate(pose)
    current = cost(r)
    damping = 1e-3
    for _ in range(iterations):
        w = 1.0 / (1.0 + (r / _ROBUST_SCALE) ** 2)
        A = J.T @ (J * w[:, None])
        g = J.T @ (w * r)
        step = np.linalg.solve(A + damping * np.diag(np.diag(A) + 1e-9), -g)
        candidate = pose.copy()
        candidate[free] += step
        r_new, J_new = evaluate(candidate)
        new = cost(r_new)
        if new < current:
            pose, r, J, current = candidate, r_new, J_new, new
            damping = max(damping / 4, 1e-6)
            if np.all(np.abs(step) < steps * 0.2):
                break
        else:
            damping *= 8
            if damping > 1e4:
                break
    return pose


def _refine_footprint(evidence, centre, yaw, length, width, height, table_z,
                      max_change=0.025, max_turn=math.radians(10), colour=None):
    """Centre (2,), yaw, length and width of a box of measured ``height``, refitted to
    the depth image by :func:`_fit_box_to_depth` and then, with ``colour`` (a
    _ColourSource), to the colour image by :func:`_fit_box_to_colour`, and whether the
    colour fit held; kept as they are if the fit moves them more than ``max_change``
    (m) or ``max_turn`` (rad)."""
    start = np.array([centre[0], centre[1], yaw, length, width])
    free = np.ones(5, dtype=bool)
    # A start for the colour fit, which does the measuring: a few iterations suffice.
    pose = _fit_box_to_depth(evidence, start, height, table_z, free=free, softness=_SOFTNESS_FREE,
                             iterations=6 if colour is not None else 15)
    in_colour = None if colour is None else _fit_box_to_colour(colour, pose, height, table_z, free=free)
    if in_colour is not None:
        pose = in_colour
    change = np.abs(pose - start)
    if np.any(change[[0, 1, 3, 4]] > max_change) or change[2] > max_turn:
        pose, in_colour = start, None  # the fit ran away where the image holds too little
    return pose[:2], float(pose[2]), float(pose[3]), float(pose[4]), in_colour is not None


def _depth_evidence(depth, camera, pixels, dropped, noise_at_1m, pose, height, table_z,
                    band=0.008, inside=0.003) -> _DepthEvidence:
    """The :class:`_DepthEvidence` of reliable ``pixels`` and ``dropped`` pixels, each
    (rows, cols), about a box ``pose`` (x, y, yaw, length, width) of ``height``.

    Of the dropped pixels, those whose rays pass within ``band`` (m) outside the box's
    outline, or ``inside`` within it, between the table and the top-face planes (the
    sensor also drops a few pixels on faces seen at a grazing angle).
    """
    rows, cols = pixels
    measured = depth[rows, cols]
    origin = camera.X_WC[:3, 3]
    rays = pixel_rays(camera, *dropped)
    edge_xy = np.stack([(origin + rays * ((z - origin[2]) / rays[:, 2])[:, None])[:, :2]
                        for z in table_z + height * np.linspace(1.0, 0.0, 7)])  # (7, m, 2)
    distance = _outline_distance(edge_xy, pose)[0]
    near = (distance > -inside) & (distance < band)
    return _DepthEvidence(origin=origin, rays=pixel_rays(camera, rows, cols), measured=measured,
                          sigma=noise_at_1m * np.maximum(measured, 0.3) ** 2,
                          edge_xy=edge_xy[:, near])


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

