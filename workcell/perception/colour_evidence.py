"""Gathering a box's colour evidence: the pixels near its faces' outlines.

:class:`ColourRegion` says, from the depth image, where an object's colour may be read
(no third surface near, parallax between the two cameras allowed for);
:func:`colour_evidence` (a box) and :func:`colour_evidence_about` (any shape) keep the
pixels within a band of the visible faces' outlines, as colours relative to the
table's, the median of a ring of pixels around the silhouette (:class:`ColourEvidence`).
A face's interior says nothing of the pose and is passed over.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from workcell.camera import CameraModel, project
from workcell.perception._morphology import dilate_cross
from workcell.perception.colour_outlines import visible_outlines

__all__ = ["MAX_PIXELS", "ColourEvidence", "ColourRegion", "colour_evidence", "colour_evidence_about",
           "colour_usable"]

_TABLE_PX = (3.0, 6.0)  # the table's colour: the median of pixels this far outside
_MODEL_SCATTER = 0.1  # of the contrast: how far edge pixels stray from the model
MAX_PIXELS = 1000  # kept for a fit, at most
_GRID_PIXELS = 15000  # looked at about one box, about at most


@dataclass(frozen=True)
class ColourEvidence:
    """The pixels of one box and the table around it, in colour.

    Attributes
    ----------
    uv : array, shape (n, 2)
        Pixel centres as continuous image coordinates (column + 0.5, row + 0.5).
    colour : array, shape (n, 3)
        Their observed colours minus the table's, in levels of 255.
    scale : float
        Expected scatter of a pixel's colour about the model, in levels of 255: the
        sensor's noise and the model's own (a tenth of the contrast between the box
        and the table: a renderer's or a lens's edge blending is not exactly the
        pixel's coverage).
    contrast : float
        Between the box and the table, levels of 255 (90th percentile of the pixels'
        colour differences from the table): too little, and the colour says nothing.
    """

    uv: NDArray[np.float64]
    colour: NDArray[np.float64]
    scale: float
    contrast: float = 0.0

    def __len__(self) -> int:
        return len(self.uv)

    @cached_property
    def colour_by_channel(self) -> NDArray[np.float64]:
        """``colour`` channel by channel, shape (3, n): every evaluation of a fit asks."""
        return np.ascontiguousarray(self.colour.T)

    @cached_property
    def uv1(self) -> NDArray[np.float64]:
        """The pixel centres as (u, v, 1), shape (n, 3): every evaluation of a fit asks."""
        return _homogeneous(self.uv)


@dataclass(frozen=True)
class ColourRegion:
    """Where an object's colour may be read, told by the depth image.

    ``mask`` (h, w) is a window of the depth image seen by ``camera``, its top-left
    pixel at (``row``, ``col``): True where no third surface (another object, the
    robot) is near. The colour camera sits beside the depth camera and sees nearer
    surfaces shifted against farther ones (parallax), so the third surfaces' own
    points, ``others_W`` (m, 3) in the world, are also projected into the colour image
    and the pixels they fall on are left out.
    """

    camera: CameraModel
    _: KW_ONLY
    row: int
    col: int
    mask: NDArray[np.bool_]
    others_W: NDArray[np.float64]
    _pixels: dict = field(default_factory=dict, repr=False, compare=False)
    """The pixels (rows, cols) that ``others_W`` fall on, by colour camera: each fit asks."""
    _homographies: dict = field(default_factory=dict, repr=False, compare=False)
    """By (colour camera, plane z): the homography to this window through that plane,
    kept with its camera. A fit asks about the same plane at every stage."""

    def contains_on_plane(self, camera, uv: NDArray[np.float64], plane_z: float) -> NDArray[np.bool_]:
        """Whether the rays of ``camera``'s image points ``uv`` (n, 2) meet the plane
        z = ``plane_z`` on usable pixels of the window: where those points fall in this
        window's image, by the homography that takes one image to the other through the
        plane."""
        key = (id(camera), plane_z)
        if key not in self._homographies:
            self._homographies[key] = (camera, _plane_homography(camera, self.camera, plane_z))
        homogeneous = self._homographies[key][1] @ np.vstack([uv.T, np.ones(len(uv))])
        rows = np.floor(homogeneous[1] / homogeneous[2]).astype(int) - self.row
        cols = np.floor(homogeneous[0] / homogeneous[2]).astype(int) - self.col
        h, w = self.mask.shape
        inside = (rows.view(np.uint64) < h) & (cols.view(np.uint64) < w)  # a negative one wraps past them
        out = np.zeros(len(uv), dtype=bool)
        out[inside] = self.mask.ravel()[(rows * w + cols)[inside]]
        return out

    def blocked(self, camera, *, r0: int, c0: int, stride: int, shape, radius: int) -> NDArray[np.bool_]:
        """Which pixels of a grid of ``camera``'s image (from row ``r0``, column ``c0``,
        every ``stride``-th, ``shape`` of them) lie within ``radius`` grid steps of
        where the third surfaces' points fall."""
        out = np.zeros(shape, dtype=bool)
        if len(self.others_W):
            if id(camera) not in self._pixels:
                uv = project(camera, self.others_W)
                self._pixels[id(camera)] = (camera, np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int))
            _, pixel_rows, pixel_cols = self._pixels[id(camera)]
            rows, cols = (pixel_rows - r0) // stride, (pixel_cols - c0) // stride
            inside = (rows >= 0) & (cols >= 0) & (rows < shape[0]) & (cols < shape[1])
            out[rows[inside], cols[inside]] = True
        return dilate_cross(out, radius) if out.any() else out


def _plane_homography(camera, other, plane_z: float) -> np.ndarray:
    """The homography (3, 3) that takes a point (u, v, 1) of ``camera``'s image to the
    point (homogeneous) of ``other``'s image where its ray meets the plane z = ``plane_z``.

    A ray d = R K^-1 (u, v, 1) from eye e meets the plane at e + d (z - e_z) / d_z; times
    d_z (the projection takes no scale), seen from the other eye e': d_z (e - e') +
    (z - e_z) d, linear in d."""
    X_WC, X_WO = np.asarray(camera.X_WC), np.asarray(other.X_WC)
    eye, other_eye = X_WC[:3, 3], X_WO[:3, 3]
    unproject = np.array([[1 / camera.fx, 0.0, -camera.cx / camera.fx],
                          [0.0, 1 / camera.fy, -camera.cy / camera.fy], [0.0, 0.0, 1.0]])
    through_plane = (plane_z - eye[2]) * np.eye(3)
    through_plane[:, 2] += eye - other_eye
    intrinsics = np.array([[other.fx, 0.0, other.cx], [0.0, other.fy, other.cy], [0.0, 0.0, 1.0]])
    return intrinsics @ X_WO[:3, :3].T @ through_plane @ X_WC[:3, :3] @ unproject


def colour_evidence(color: NDArray[np.uint8], camera, region: ColourRegion, *, pose, height: float,
                    table_z: float, colour_noise: float, band_px: float = 2.0,
                    max_pixels: int = MAX_PIXELS) -> ColourEvidence:
    """The colour pixels near the faces' outlines of a box near ``pose`` (x, y, yaw,
    length, width); a face's interior says nothing of the pose.

    Parameters
    ----------
    color : array, shape (h, w, 3), uint8
        Seen by ``camera`` (a :class:`workcell.camera.CameraModel`).
    region : ColourRegion
        Where the colour may be read: the pixels whose rays pass, at the box's mid
        height, through its usable depth pixels.
    colour_noise : float
        Standard deviation of the colour noise, in levels of 255.
    band_px : float
        The pixels within this of a face's outline are kept.
    max_pixels : int
        At most this many pixels are kept (every k-th, in raster order): enough to fix
        a pose, few enough to fit fast.
    """
    u, v, lines = visible_outlines(camera, np.asarray(pose, dtype=float)[None], height, table_z)
    edges = lines[0].transpose(1, 0, 2).reshape(-1, 3)  # (f 4, 3): face by face, edge by edge
    normals, offsets = np.ascontiguousarray(edges[:, :2]), edges[:, 2:].copy()

    def distances(uv):
        # The largest distance to an edge's line: exact inside and beside an edge; off
        # a corner, a little less than the distance to the corner. One product for all
        # the edges, and the largest of four rows in three passes (numpy's max over a
        # middle axis of four, and a product broadcast over the faces, cost several
        # times as much).
        along = normals @ uv.T
        along += offsets
        along = along.reshape(-1, 4, len(uv))  # (f, 4, n)
        return np.maximum(np.maximum(along[:, 0], along[:, 1]), np.maximum(along[:, 2], along[:, 3]))

    return colour_evidence_about(color, camera, region, corners=np.c_[u[0].ravel(), v[0].ravel()], distances=distances,
                                 height=height,
                                 table_z=table_z, colour_noise=colour_noise, band_px=band_px, max_pixels=max_pixels,
                                 screen_blocks=True)


_SCREEN_BLOCK = 4  # grid points a side of the blocks that colour_evidence_about screens


def _blocks_near_outlines(distances, grid_rows: np.ndarray, grid_cols: np.ndarray, stride: int,
                          band_px: float) -> np.ndarray:
    """Flat indices, in raster order, of the points of a grid (rows ``grid_rows`` (r,),
    columns ``grid_cols`` (c,) of pixels every ``stride``) in blocks that may hold a
    point within ``band_px`` of a face's outline or on the table's ring around the
    silhouette.

    ``distances`` as :func:`colour_evidence_about`'s, changing by no more than the
    points move: a block whose middle is farther than its half diagonal from all that
    holds no such point.
    """
    block = _SCREEN_BLOCK
    middle = stride * (block - 1) / 2
    reach = middle * math.sqrt(2.0) + 1e-6  # from a block's middle to its farthest point (and rounding)
    block_rows = grid_rows[::block] + middle + 0.5
    block_cols = grid_cols[::block] + middle + 0.5
    middles = np.empty((len(block_rows), len(block_cols), 2))  # (u, v) of each block's middle
    middles[..., 0] = block_cols
    middles[..., 1] = block_rows[:, None]
    distance = distances(middles.reshape(-1, 2))  # (faces, blocks)
    silhouette = distance.min(axis=0)
    keep = np.any(np.abs(distance) < band_px + reach, axis=0) \
        | ((silhouette > _TABLE_PX[0] - reach) & (silhouette < _TABLE_PX[1] + reach))
    keep = keep.reshape(middles.shape[:2])
    block_of_row = np.arange(len(grid_rows)) // block
    block_of_col = np.arange(len(grid_cols)) // block
    return np.flatnonzero(keep[block_of_row][:, block_of_col])


def colour_evidence_about(color: NDArray[np.uint8], camera, region: ColourRegion, *, corners: NDArray[np.float64],
                          distances, height: float, table_z: float, colour_noise: float, band_px: float = 2.0,
                          max_pixels: int = MAX_PIXELS, excluded=None,
                          grid_pixels: int = _GRID_PIXELS, screen_blocks: bool = False) -> ColourEvidence:
    """The colour pixels near the outlines of an object's visible faces, of any shape.

    ``corners`` (m, 2): image points that bound the faces; ``distances(uv)``: the signed
    distances (pixels, positive outside), shape (f, n), of image points ``uv`` (n, 2)
    from each visible face's outline; the least of them is the distance from the
    silhouette. ``excluded(uv)``, shape (n,), bool: image points the model does not
    explain (left out). ``grid_pixels``: the pixels about the object are looked at on a
    grid of about at most this many. ``screen_blocks``: whether ``distances`` change by
    no more than the points move (true distances, or the largest of distances to lines);
    then blocks of the grid far from every outline are passed over, by the distances at
    their middles (:func:`_blocks_near_outlines`): the same pixels, fewer distances.
    Other arguments as :func:`colour_evidence`.
    """
    empty = ColourEvidence(np.zeros((0, 2)), np.zeros((0, 3)), colour_noise)
    h, w = color.shape[:2]
    margin = max(_TABLE_PX[1], band_px) + 1
    c0, r0 = np.maximum(np.floor(corners.min(axis=0) - margin).astype(int), 0)
    c1, r1 = np.minimum(np.ceil(corners.max(axis=0) + margin).astype(int), [w, h])
    if c1 <= c0 or r1 <= r0:
        return empty
    # A large box's outline holds more pixels than a fit needs: sample a coarser grid.
    stride = max(1, int(math.sqrt((r1 - r0) * (c1 - c0) / grid_pixels)))
    grid_rows, grid_cols = np.arange(r0, r1, stride), np.arange(c0, c1, stride)
    shape = (len(grid_rows), len(grid_cols))
    # Grid points (flat indices) that may lie near an outline or on the table's ring.
    looked_at = _blocks_near_outlines(distances, grid_rows, grid_cols, stride, band_px) if screen_blocks \
        else np.arange(shape[0] * shape[1])
    grid_row, grid_col = np.divmod(looked_at, shape[1])
    rows, cols = grid_rows[grid_row], grid_cols[grid_col]
    uv = np.empty((len(looked_at), 2))
    uv[:, 0] = cols + 0.5
    uv[:, 1] = rows + 0.5
    distance = distances(uv)  # (visible faces, n)
    silhouette = distance.min(axis=0)
    near = np.any(np.abs(distance) < band_px, axis=0)
    ring = (silhouette > _TABLE_PX[0]) & (silhouette < _TABLE_PX[1])
    # A depth pixel spans several colour pixels: the third surfaces' points are grown
    # by one and a half of them to close the gaps between them.
    radius = int(math.ceil(1.5 * camera.fx / region.camera.fx / stride))
    blocked = region.blocked(camera, r0=r0, c0=c0, stride=stride, shape=shape, radius=radius).ravel()[looked_at]
    if excluded is not None:
        explained = ~excluded(uv)
        near, ring = near & explained, ring & explained
    candidates = np.flatnonzero((near | ring) & ~blocked)  # into uv, in raster order
    usable = region.contains_on_plane(camera, uv[candidates], table_z + height / 2)
    table = candidates[usable & ring[candidates]]
    use = candidates[usable & near[candidates]]
    if len(table) < 5 or len(use) == 0:
        return empty
    use = use[::int(math.ceil(len(use) / max_pixels))]
    flat = color.reshape(-1, color.shape[-1])
    index = rows * w + cols
    colour = flat[index[use]].astype(np.float64) - _median_levels(flat[index[table]])
    contrast = _percentile_90(np.linalg.norm(colour, axis=1))
    scale = math.hypot(colour_noise, _MODEL_SCATTER * contrast)
    return ColourEvidence(uv=uv[use], colour=colour, scale=scale, contrast=float(contrast))


def _median_levels(levels: np.ndarray) -> np.ndarray:
    """The median, shape (c,), of each channel of ``levels`` (n, c), uint8, n > 0, as
    ``np.median(levels, axis=0)`` gives it (the mean of the two middle values when n
    is even), from each channel's histogram."""
    n = len(levels)
    counts = np.cumsum(np.bincount((levels + np.arange(levels.shape[1]) * 256).ravel(),
                                   minlength=256 * levels.shape[1]).reshape(-1, 256), axis=1)
    low = np.argmax(counts > (n - 1) // 2, axis=1)  # the value at that rank of the sorted channel
    high = np.argmax(counts > n // 2, axis=1)
    return (low + high) / 2


def _percentile_90(values: np.ndarray) -> float:
    """``np.percentile(values, 90)`` of ``values`` (n,), n > 0 (its default linear
    method, its arithmetic), by a partition without its generality's overhead."""
    n = len(values)
    virtual = (n - 1) * 0.9
    if virtual >= n - 1:
        return float(np.max(values))
    below = math.floor(virtual)
    a, b = np.partition(values, (below, below + 1))[below:below + 2]
    gamma = virtual - below
    return float(b - (b - a) * (1 - gamma) if gamma >= 0.5 else a + (b - a) * gamma)


def _homogeneous(uv: np.ndarray) -> np.ndarray:
    """Image points (n, 2) as (u, v, 1), shape (n, 3)."""
    return np.c_[uv, np.ones(len(uv))]


def colour_usable(others, r0, c0, image_shape, margin: int = 2) -> NDArray[np.bool_]:
    """Which pixels of the window, shape like ``others``, may lend their colour: none
    within ``margin`` of ``others`` (another object, the robot) or of the image's border."""
    usable = ~dilate_cross(others, margin)
    rows, cols = np.indices(others.shape)
    usable &= (rows + r0 >= margin) & (cols + c0 >= margin) & (rows + r0 < image_shape[0] - margin) \
        & (cols + c0 < image_shape[1] - margin)
    return usable
