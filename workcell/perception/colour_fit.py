"""A box in the colour image: its faces' outlines, to a fraction of a pixel.

A colour camera integrates light over each pixel, so a pixel on an edge shows a mix of
the colours either side of it in proportion to how much of the pixel each covers. The
outline of every visible face of a box is therefore measurable well below the pixel
pitch, and without the depth sensor's noise and flying pixels: the faces are shaded
differently (the light falls on them at different angles), so the top face's edges
against the side faces show as well as the silhouette against the table.

The model (analysis by synthesis, as :mod:`workcell.perception.depth_fit` does in depth): a
pixel's colour is the table's, plus, for each face the camera sees, the face's coverage
of the pixel times the face's colour difference from the table. Coverage follows the
signed distance ``d`` (pixels, positive outside) of the pixel centre from the face's
projected outline as ``expit(-7 d)``, calibrated on the VTK renderer's anti-aliased
images at the true poses (0.51 on the outline, 0.84 a quarter pixel inside, 0.14 a
quarter pixel outside). Face colours are not known beforehand (shading, the part's
paint): for any pose they are the least-squares ones, so the residual measures only
how well the pose's outlines explain the image. The fit (:func:`fit_box_to_colour`) is
coarse to fine: a smaller slope blurs the edges and widens the basin around a start some
pixels off.

Corner order of a box (:func:`box_corners`): index ``4 i + 2 j + k`` is the corner at
``(-+)[i] length/2, (-+)[j] width/2`` in the box frame, on the table (k = 0) or on top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from workcell.camera import CameraModel, project
from workcell.perception._levenberg_marquardt import (
    FINITE_DIFFERENCE_STEPS,
    cauchy_cost,
    levenberg_marquardt_iterates,
    probes,
    solve_small,
)
from workcell.perception._morphology import dilate_cross

__all__ = ["ColourEvidence", "ColourRegion", "ColourSource", "box_corners", "colour_evidence",
           "colour_evidence_about", "colour_residuals", "colour_usable", "colour_source", "fit_box_to_colour",
           "fit_in_stages", "stage_iterates", "fit_box_to_colour_any_yaw", "COVERAGE_SLOPE", "COLOUR_STAGES", "KNOWN_STAGES",
           "ANY_YAW_STAGES", "ANY_YAW_SCREENING", "ANY_YAW_KEEP"]

COVERAGE_SLOPE = 7.0  # 1/px: a face's coverage of a pixel = expit(-COVERAGE_SLOPE * distance)
_TABLE_PX = (3.0, 6.0)  # the table's colour: the median of pixels this far outside
_MODEL_SCATTER = 0.1  # of the contrast: how far edge pixels stray from the model
_MAX_PIXELS = 1000  # kept for a fit, at most
_GRID_PIXELS = 15000  # looked at about one box, about at most
_MIN_CONTRAST = 25.0  # levels of 255 between a box and the table for its colour to count
# Colour fit stages, coarse to fine: (edge slope 1/px, band px, iterations, at most pixels).
# A free footprint starts from the depth fit, some pixels of the colour image off:
# blurred edges over a wide band first. A known size starts from a footprint already
# fitted in colour: the sharp stage alone.
COLOUR_STAGES = ((1.5, 5.0, 5, 500), (7.0, 2.0, 5, 1000))
KNOWN_STAGES = ((7.0, 2.0, 5, 1000),)
# A box whose yaw its hidden sides left unknown starts from yaws up to 15 degrees off:
# from there the same stages converge (to 0.1 degree) only with more iterations.
ANY_YAW_STAGES = ((1.5, 5.0, 15, 500), (7.0, 2.0, 15, 1000))
ANY_YAW_STARTS = 6  # spread over half a turn: each within 15 degrees of any yaw
# Every start runs this many iterations of the coarse stage; then a start whose pose
# costs (on the pixels about the box) more than ANY_YAW_KEEP times the least never won
# after the rest of the stages: over the 140 such fits of seeds 0-199, after two
# iterations a start that ends at the winner (within 3 degrees and 2 mm) was always
# the cheapest, and those that end elsewhere cost 2.6 times as much or more (after one
# iteration, 1.4 times: too close to tell).
# The kept starts' coarse stage goes on where it stopped (the same pixels, the same
# solver state): each kept start ends where it would have without the pause.
ANY_YAW_SCREENING = 2
ANY_YAW_KEEP = 2.0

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

    uv: np.ndarray
    colour: np.ndarray
    scale: float
    contrast: float = 0.0

    def __len__(self) -> int:
        return len(self.uv)

    @cached_property
    def colour_by_channel(self) -> np.ndarray:
        """``colour`` channel by channel, shape (3, n): every evaluation of a fit asks."""
        return np.ascontiguousarray(self.colour.T)

    @cached_property
    def uv1(self) -> np.ndarray:
        """The pixel centres as (u, v, 1), shape (n, 3): every evaluation of a fit asks."""
        return _homogeneous(self.uv)


def box_corners(poses, height: float, table_z: float) -> np.ndarray:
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

    camera: object
    row: int
    col: int
    mask: np.ndarray
    others_W: np.ndarray
    _pixels: dict = field(default_factory=dict, repr=False, compare=False)
    """The pixels (rows, cols) that ``others_W`` fall on, by colour camera: each fit asks."""
    _homographies: dict = field(default_factory=dict, repr=False, compare=False)
    """By (colour camera, plane z): the homography to this window through that plane,
    kept with its camera. A fit asks about the same plane at every stage."""

    def contains_on_plane(self, camera, uv: np.ndarray, plane_z: float) -> np.ndarray:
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

    def blocked(self, camera, r0: int, c0: int, stride: int, shape, radius: int) -> np.ndarray:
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


def colour_evidence(color: np.ndarray, camera, region: ColourRegion, pose, height: float,
                    table_z: float, colour_noise: float, band_px: float = 2.0,
                    max_pixels: int = _MAX_PIXELS) -> ColourEvidence:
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
    u, v, lines = _visible_outlines(camera, np.asarray(pose, dtype=float)[None], height, table_z)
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

    return colour_evidence_about(color, camera, region, np.c_[u[0].ravel(), v[0].ravel()], distances, height,
                                 table_z, colour_noise, band_px, max_pixels, screen_blocks=True)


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


def colour_evidence_about(color: np.ndarray, camera, region: ColourRegion, corners: np.ndarray, distances,
                          height: float, table_z: float, colour_noise: float, band_px: float = 2.0,
                          max_pixels: int = _MAX_PIXELS, excluded=None,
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
    blocked = region.blocked(camera, r0, c0, stride, shape, radius).ravel()[looked_at]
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


def colour_residuals(evidence: ColourEvidence, camera, pose, height: float, table_z: float,
                     slope: float = COVERAGE_SLOPE, probes: np.ndarray | None = None):
    """Observed minus rendered colour over the scale, shape (3 n,) (channel by channel),
    for a box at ``pose`` (5,) with its least-squares face colours; edges rendered with
    coverage ``expit(-slope * distance)`` (a smaller slope blurs them).

    With ``probes``, shape (p, 5), small pose offsets, also the Jacobian's transpose,
    shape (p, 3 n): each residual's change per unit of each offset. Only the edge lines
    are moved by finite differences (each pixel keeps the edge it is nearest to), the
    pixels see the change through their distance to it, and the face colours are held
    (Kaufman's approximation of variable projection): one rendering for all the
    derivatives.
    """
    pose = np.asarray(pose, dtype=float)
    if probes is None:
        poses = pose[None]
    else:
        poses = np.empty((1 + len(probes), len(pose)))
        poses[0] = pose
        np.add(pose, probes, out=poses[1:])
    lines = _visible_edge_lines(camera, poses, height, table_z)  # (k, 4, f, 3)
    k, _, f, _ = lines.shape
    uv1 = evidence.uv1  # (n, 3)
    distances = (lines[0].reshape(4 * f, 3) @ uv1.T).reshape(4, f, -1)  # to each edge's line
    distance = distances.max(axis=0)  # (f, n)
    coverage = coverage_of(distance, slope)
    normal = coverage @ coverage.T + 1e-9 * np.eye(f)
    face_colours = solve_small(normal, coverage @ evidence.colour)  # (f, 3)
    residuals = (evidence.colour_by_channel - face_colours.T @ coverage) / evidence.scale  # (3, n)
    if probes is None:
        return residuals.ravel()
    # Each probe's change of the distance to the edge that decides it at the unprobed
    # pose: the change of that edge's line, taken at the pixel.
    p, n = k - 1, len(uv1)
    changes = ((lines[1:] - lines[0]).reshape(p * 4 * f, 3) @ uv1.T).reshape(p, 4, f, n)
    # The deciding edge is the farthest line's (a pixel exactly between two counts both:
    # a set of no area).
    nearest = (distances == distance).astype(float)  # (4, f, n)
    d_distance = np.einsum("pefn,efn->pfn", changes, nearest) / np.linalg.norm(probes, axis=1)[:, None, None]
    d_coverage = (-slope * coverage * (1.0 - coverage)) * d_distance
    jacobian = -(face_colours.T @ d_coverage) / evidence.scale  # (p, 3, n)
    return residuals.ravel(), jacobian.reshape(p, 3 * n)


def coverage_of(distance: np.ndarray, slope: float) -> np.ndarray:
    """A face's coverage of pixels at signed ``distance`` (pixels, positive outside,
    any shape) from its outline, ``expit(-slope * distance)``, as ``tanh`` gives it
    (a third of scipy's time for this)."""
    coverage = (0.5 * slope) * distance
    np.tanh(coverage, out=coverage)
    coverage *= -0.5  # -(0.5 tanh), exactly
    coverage += 0.5
    return coverage


def _visible_edge_lines(camera, poses, height: float, table_z: float) -> np.ndarray:
    """The edge lines in the image of the faces of boxes ``poses`` (k, 5) that face the
    camera at the first pose, shape (k, 4, f, 3), as :func:`_edge_lines` gives them."""
    return _visible_outlines(camera, poses, height, table_z)[2]


def _visible_outlines(camera, poses, height: float, table_z: float) -> tuple:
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
    ``terms @ linear + offset``, ``terms`` as :func:`_visible_outlines` builds them;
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
    # The arithmetic in place, into the one result (as in :func:`_visible_outlines`).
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


def _homogeneous(uv: np.ndarray) -> np.ndarray:
    """Image points (n, 2) as (u, v, 1), shape (n, 3)."""
    return np.c_[uv, np.ones(len(uv))]


def colour_usable(others, r0, c0, image_shape, margin: int = 2) -> np.ndarray:
    """Which pixels of the window, shape like ``others``, may lend their colour: none
    within ``margin`` of ``others`` (another object, the robot) or of the image's border."""
    usable = ~dilate_cross(others, margin)
    rows, cols = np.indices(others.shape)
    usable &= (rows + r0 >= margin) & (cols + c0 >= margin) & (rows + r0 < image_shape[0] - margin) \
        & (cols + c0 < image_shape[1] - margin)
    return usable


@dataclass(frozen=True)
class ColourSource:
    """A colour image, its camera, and where in it an object's colour may be read."""

    color: np.ndarray
    camera: CameraModel
    region: ColourRegion
    noise: float


def colour_source(color, camera, region, noise) -> "ColourSource | None":
    if color is None or camera is None or region is None:
        return None
    return ColourSource(np.asarray(color), camera, region, noise)


def fit_box_to_colour(source: ColourSource, pose0, height, table_z, free, stages=COLOUR_STAGES):
    """Box pose (and footprint) that best explains the colour image near an object
    (:func:`colour_residuals`), or None where the image shows too little of it (no
    contrast against the table, hidden).

    Colour edges are sharp, so the fit is coarse to fine: the edges rendered blurred
    over a wide band of pixels first (a wide basin around a start some pixels off),
    then sharper over narrower bands, each band taken about the pose found so far.
    Arguments as :func:`workcell.perception.depth_fit.fit_box_to_depth`.
    """
    return fit_in_stages(*_box_in_colour(source, height, table_z), pose0, free, stages)


def _box_in_colour(source: ColourSource, height, table_z) -> tuple:
    """(evidence, residuals) of a box in ``source``, as :func:`fit_in_stages` takes them."""
    def evidence(pose, band, max_pixels):
        return colour_evidence(source.color, source.camera, source.region, pose, height, table_z,
                               source.noise, band_px=band, max_pixels=max_pixels)

    def residuals(evidence, pose, slope, offsets):
        return colour_residuals(evidence, source.camera, pose, height, table_z, slope, offsets)

    return evidence, residuals


def fit_box_to_colour_any_yaw(source: ColourSource, pose0, height, table_z, free,
                              starts: int = ANY_YAW_STARTS, stages=ANY_YAW_STAGES):
    """The pose of a box of known footprint (``pose0``'s length and width) whose yaw
    was measured from too little of its outline (a near side hidden): the colour fit
    from ``starts`` yaws spread over half a turn (``pose0``'s first), and of those the
    pose that best explains the image about the box; None where the image shows too
    little of it.

    The fits are compared on the same pixels, every usable one within the box's half
    diagonal (and a margin) of the start's centre, as :func:`colour_residuals` renders
    each pose: a pose whose outline runs where the image shows none costs there, as
    one whose outline the image hides cannot hide it. Every start runs the first
    :data:`ANY_YAW_SCREENING` iterations of the first (coarse) stage; only those whose
    pose then costs at most :data:`ANY_YAW_KEEP` times the least run the rest. A square
    footprint repeats every quarter turn: the starts beyond one are the same poses and
    are left out.
    """
    pose0 = np.asarray(pose0, dtype=float)
    turn = math.pi / 2 if abs(pose0[3] - pose0[4]) < 1e-6 else math.pi
    in_colour = _box_in_colour(source, height, table_z)
    runs, coarse = [], []  # each start's first stage, iteration by iteration, and its pose so far
    for k in range(starts):
        if k * math.pi / starts >= turn - 1e-9:
            break
        start = pose0.copy()
        start[2] += k * math.pi / starts
        iterates = stage_iterates(*in_colour, start, free, stages[0])
        if iterates is not None:
            for _, pose in zip(range(ANY_YAW_SCREENING + 1), iterates):
                pass
            runs.append(iterates)
            coarse.append(pose)
    if not coarse:
        return None
    common = _evidence_about_any_yaw(source, pose0, height, table_z)

    def cost(pose):
        return cauchy_cost(colour_residuals(common, source.camera, pose, height, table_z))

    if len(common) < 20:
        order, kept = list(range(len(coarse))), len(coarse)
    else:
        costs = np.array([cost(pose) for pose in coarse])
        order = list(np.argsort(costs, kind="stable"))
        kept = int(np.count_nonzero(costs <= ANY_YAW_KEEP * costs.min()))
    fits = []
    for rank, i in enumerate(order):
        if fits and (rank >= kept or len(common) < 20):
            break  # the others could not win; without common pixels the first stands
        pose = coarse[i]
        for pose in runs[i]:  # the first stage goes on where it was compared
            pass
        pose = fit_in_stages(*in_colour, pose, free, stages[1:])
        if pose is not None:
            fits.append(pose)
    if not fits:
        return None
    if len(common) < 20 or len(fits) == 1:
        return fits[0]
    return min(fits, key=cost)


def _evidence_about_any_yaw(source: ColourSource, pose0, height, table_z) -> ColourEvidence:
    """The usable colour pixels within the half diagonal of a box at ``pose0`` (5,)
    (and a margin) of its centre: a square every yaw of the box lies in. (A grid of
    4000 points instead of 15000, five times fewer pixels, chose the same starts over
    seeds 0-199 in a quarter of the time, and the wrong one for the part behind a tool
    of ``test_a_turned_part_behind_a_tall_tool_is_measured_at_its_yaw``.)"""
    reach = float(np.hypot(pose0[3], pose0[4])) + 0.02
    about = np.array([pose0[0], pose0[1], 0.0, reach, reach])
    eye = np.asarray(source.camera.X_WC)[:3, 3]
    band_px = source.camera.fx * reach / np.linalg.norm(eye - [pose0[0], pose0[1], table_z])
    return colour_evidence(source.color, source.camera, source.region, about, height, table_z,
                           source.noise, band_px=band_px, max_pixels=4 * _MAX_PIXELS)


def fit_in_stages(evidence, residuals, pose0, free, stages=COLOUR_STAGES):
    """The coarse-to-fine colour fit of :func:`fit_box_to_colour`, for any shape: the
    pose (shape like ``pose0``), or None where the image shows too little.

    ``evidence(pose, band_px, max_pixels)`` gathers a :class:`ColourEvidence` about a
    pose; ``residuals(evidence, pose, slope, probes)`` returns the residuals and their
    Jacobian for pose offsets ``probes`` (p, len(pose0)), as :func:`colour_residuals`.
    """
    pose = np.asarray(pose0, dtype=float)
    for stage in stages:
        iterates = stage_iterates(evidence, residuals, pose, free, stage)
        if iterates is None:
            return None
        for pose in iterates:
            pass
    return pose


def stage_iterates(evidence, residuals, pose0, free, stage):
    """One stage (slope, band px, iterations, at most pixels) of :func:`fit_in_stages`
    from ``pose0``, an iteration at a time
    (:func:`~workcell.perception._levenberg_marquardt.levenberg_marquardt_iterates`, on
    the pixels gathered about ``pose0``), or None where the image shows too little."""
    slope, band, iterations, max_pixels = stage
    found = evidence(np.asarray(pose0, dtype=float), band, int(max_pixels))
    if len(found) < 20 or found.contrast < _MIN_CONTRAST:
        return None
    free = np.flatnonzero(free)
    probe = probes(free, len(pose0))

    def evaluate(p):
        return residuals(found, p, slope, probe[1:])

    def residuals_alone(p):
        return residuals(found, p, slope, None)

    return levenberg_marquardt_iterates(evaluate, np.asarray(pose0, dtype=float), free, FINITE_DIFFERENCE_STEPS[free],
                                        int(iterations), residuals_alone)
