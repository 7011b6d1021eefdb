"""A part of known outline in the colour image: the extruded polygon's faces, to a
fraction of a pixel.

The model of :mod:`workcell.perception.colour_fit` (a pixel's colour is the table's plus
each face's coverage of it times the face's colour difference from the table, coverage
``expit(-slope d)`` of the signed distance ``d`` in pixels from the face's projected
outline), for the extrusion of an outline:

- the top face, the outline at the part's height: the camera sees all of it (nothing of
  the part rises above it), its exact signed distance serves non-convex outlines too;
- the side faces, together: the silhouette's coverage less the top's. The silhouette's
  outline is made of the bottom edges of the side faces that face the camera, the top
  edges of those that face away, and the vertical edges between the two. Many thin side
  faces (a cylinder's) would each cover a pixel by more than its share, so the side
  faces only split the sides' coverage between their colours, in proportion to their
  own coverages. With up to three side faces in view each has its own colour; with more
  (a curved side, its faces merged into at most eight for their shares), the colour
  follows the face's normal angle ``phi`` as ``a + b cos(phi) + c sin(phi)`` (diffuse
  light: linear in the normal);
- a side face off the convex hull that faces the camera (inside an L's corner) may be
  hidden in part by the part itself: the pixels near it are left out.

Face colours are the least-squares ones for each pose, as for a box; the fit is the same
staged Levenberg-Marquardt (:func:`~workcell.perception.colour_fit.fit_in_stages`) on
(x, y, yaw), with forward-difference Jacobians at held colours. The pixels are chosen
about the coarse outline (:attr:`~workcell.perception.outline.KnownOutline.rough`), the
model renders the fine one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import special

from workcell.camera import image_rays, project
from workcell.perception._levenberg_marquardt import solve_small
from workcell.perception.colour_evidence import ColourEvidence, colour_evidence_about
from workcell.perception.colour_fit import COLOUR_STAGES, ColourSource, fit_in_stages
from workcell.perception.colour_outlines import COVERAGE_SLOPE
from workcell.perception.outline import (
    KnownOutline,
    posed_outline,
    rays_through,
    signed_distance,
    squared_segment_distances,
)

__all__ = ["outline_colour_evidence", "outline_colour_residuals", "fit_outline_to_colour"]

_SHARED_COLOURS = 3  # more side faces in view than this: colours by normal angle
_SIDE_GROUPS = 8  # side faces in view are merged into at most this many for their shares
# The pixels about a part are looked at on a grid of about at most this many: a part's
# outline is longer than a box's, and a coarser grid holds enough of it.
_GRID_PIXELS = 5000


class _Projection:
    """The part at poses (p, 3) seen by a camera: its top and bottom outlines in the
    image, shape (p, k, 2), its side faces' outward normal angles, shape (p, k), and
    whether they face the camera, shape (k,) (at the first pose)."""

    def __init__(self, camera, shape: KnownOutline, poses, table_z: float):
        self.poses = np.atleast_2d(poses)
        world = posed_outline(shape.outline, self.poses)  # (p, k, 2)
        p, k = world.shape[:2]
        flat = world.reshape(-1, 2)
        self.top = project(camera, np.c_[flat, np.full(len(flat), table_z + shape.height)]).reshape(p, k, 2)
        self.bottom = project(camera, np.c_[flat, np.full(len(flat), table_z)]).reshape(p, k, 2)
        edges = np.roll(world, -1, axis=1) - world
        self.angle = np.arctan2(-edges[..., 0], edges[..., 1])  # outward normal (dy, -dx)
        self.eye = np.asarray(camera.X_WC)[:3, 3]
        middle = 0.5 * (world[0] + np.roll(world[0], -1, axis=0))
        normal = np.stack([np.cos(self.angle[0]), np.sin(self.angle[0])], axis=1)
        self.facing = np.sum(normal * (self.eye[:2] - middle), axis=1) > 0
        self.camera, self.shape, self.table_z = camera, shape, table_z

    def modelled(self) -> np.ndarray:
        """Side faces in the model: facing the camera and on the hull."""
        return np.flatnonzero(self.facing & self.shape.on_hull)

    def hidden_in_part(self) -> np.ndarray:
        """Side faces facing the camera off the hull: the part may hide them in part."""
        return np.flatnonzero(self.facing & ~self.shape.on_hull)

    def quads(self, first: np.ndarray, last: np.ndarray) -> np.ndarray:
        """Image outlines, shape (p, f, 4, 2), of the side faces from the edges ``first``
        to ``last`` (indices, each run merged into one face)."""
        after = (last + 1) % self.top.shape[1]
        return np.stack([self.bottom[:, first], self.bottom[:, after], self.top[:, after], self.top[:, first]],
                        axis=2)

    def side_groups(self, faces: np.ndarray) -> tuple:
        """Runs of consecutive ``faces`` merged into at most about ``_SIDE_GROUPS`` faces:
        (first, last) edge indices and the mean normal angle at each pose, (p, f)."""
        k = self.top.shape[1]
        size = max(1, int(np.ceil(len(faces) / _SIDE_GROUPS)))
        runs: list[list[int]] = []
        run: list[int] = []
        for face in faces:
            if run and (face != (run[-1] + 1) % k or len(run) == size):
                runs.append(run)
                run = []
            run.append(face)
        if run:
            runs.append(run)
        first = np.array([r[0] for r in runs], dtype=int)
        last = np.array([r[-1] for r in runs], dtype=int)
        angle = np.stack([np.angle(np.exp(1j * self.angle[:, r]).sum(axis=1)) for r in runs], axis=1) if runs \
            else np.zeros((len(self.poses), 0))
        return first, last, angle

    def silhouette_distance(self, uv: np.ndarray) -> np.ndarray:
        """Signed distance (pixels), shape (p, n), of image points ``uv`` (n, 2) from the
        silhouette: from its outline (bottom edges of the faces facing the camera, top
        edges of the others, vertical edges between), negative where the point's ray
        passes through the part."""
        k = self.top.shape[1]
        after = np.roll(np.arange(k), -1)
        change = self.facing != np.roll(self.facing, 1)  # vertex i between edges i - 1 and i
        a = np.concatenate([self.bottom[:, self.facing], self.top[:, ~self.facing], self.bottom[:, change]], axis=1)
        b = np.concatenate([self.bottom[:, after[self.facing]], self.top[:, after[~self.facing]],
                            self.top[:, change]], axis=1)
        distance = np.sqrt(np.min(squared_segment_distances(uv, a, b), axis=1))
        through = rays_through(self.shape, self.eye, image_rays(self.camera, uv), self.poses, self.table_z)
        return np.where(through, -distance, distance)


def _design(camera, shape: KnownOutline, poses, *, table_z: float, slope: float, uv: np.ndarray):
    """Each pixel's coverage by each colour of the model, shape (p, n, b): the top's,
    then the sides' (one per side face in view, or the three of the normal angle),
    with the faces in view at the first pose."""
    view = _Projection(camera, shape, poses, table_z)
    faces = view.modelled()
    top = signed_distance(uv, view.top)  # (p, n)
    covered_top = special.expit(-slope * top)
    covered_sides = np.maximum(special.expit(-slope * view.silhouette_distance(uv)) - covered_top, 0.0)
    if len(faces) <= _SHARED_COLOURS:
        first, last, angle = faces, faces, view.angle[:, faces]
    else:
        first, last, angle = view.side_groups(faces)
    share = special.expit(-slope * signed_distance(uv, view.quads(first, last)))  # (p, f, n)
    share /= np.maximum(share.sum(axis=1, keepdims=True), 1e-12)
    if len(faces) > _SHARED_COLOURS:
        angle = angle[..., None]
        share = np.stack([share.sum(axis=1), np.sum(share * np.cos(angle), axis=1),
                          np.sum(share * np.sin(angle), axis=1)], axis=1)
    return np.concatenate([covered_top[:, None], covered_sides[:, None] * share], axis=1).transpose(0, 2, 1)


def outline_colour_residuals(evidence: ColourEvidence, camera, shape: KnownOutline, pose, *, table_z: float,
                             slope: float = COVERAGE_SLOPE, probes: NDArray[np.float64] | None = None):
    """Observed minus rendered colour over the scale, shape (3 n,), for the part at
    ``pose`` (x, y, yaw) with its least-squares colours; with ``probes`` (q, 3), pose
    offsets, also the Jacobian's transpose, shape (q, 3 n), the colours held."""
    pose = np.asarray(pose, dtype=float)
    poses = pose[None] if probes is None else np.vstack([pose, pose + probes])
    design = _design(camera, shape, poses, table_z=table_z, slope=slope, uv=evidence.uv)  # (1 + q, n, b)
    base = design[0]
    normal = base.T @ base
    normal += 1e-6 * np.trace(normal) / len(normal) * np.eye(len(normal))
    colours = solve_small(normal, base.T @ evidence.colour)  # (b, 3)
    residuals = (evidence.colour - base @ colours) / evidence.scale
    if probes is None:
        return residuals.ravel()
    sizes = np.linalg.norm(probes, axis=1)[:, None, None]
    jacobian = -((design[1:] - base) @ colours) / sizes / evidence.scale  # (q, n, 3)
    return residuals.ravel(), jacobian.reshape(len(probes), -1)


def outline_colour_evidence(source: ColourSource, shape: KnownOutline, pose, *, table_z: float,
                            band_px: float = 2.0, max_pixels: int = 1000) -> ColourEvidence:
    """The colour pixels near the part's top outline and silhouette (and the edges
    between its side faces, when it shows few), but those near a side face that the
    part may hide in part."""
    view = _Projection(source.camera, shape.rough, pose, table_z)
    faces, hidden = view.modelled(), view.hidden_in_part()

    def distances(uv):
        edges = [signed_distance(uv, view.top), view.silhouette_distance(uv)]
        if len(faces) <= _SHARED_COLOURS:
            edges += list(signed_distance(uv, view.quads(faces, faces))[0])
        return np.vstack(edges)

    def excluded(uv):
        if not len(hidden):
            return np.zeros(len(uv), dtype=bool)
        return np.any(signed_distance(uv, view.quads(hidden, hidden))[0] < band_px, axis=0)

    corners = np.vstack([view.top[0], view.bottom[0]])
    return colour_evidence_about(source.color, source.camera, source.region, corners=corners, distances=distances,
                                 height=shape.height,
                                 table_z=table_z, colour_noise=source.noise, band_px=band_px, max_pixels=max_pixels,
                                 excluded=excluded, grid_pixels=_GRID_PIXELS)


def fit_outline_to_colour(source: ColourSource, shape: KnownOutline, pose0, table_z: float,
                          stages=COLOUR_STAGES):
    """Pose (x, y, yaw), shape (3,), of the part that best explains the colour image
    near it, or None where the image shows too little (no contrast against the table,
    hidden); the yaw of a part with continuous symmetry stays as it is."""
    def evidence(pose, band, max_pixels):
        return outline_colour_evidence(source, shape, pose, table_z=table_z, band_px=band, max_pixels=max_pixels)

    def residuals(evidence, pose, slope, offsets):
        return outline_colour_residuals(evidence, source.camera, shape, pose, table_z=table_z, slope=slope,
                                        probes=offsets)

    free = np.array([True, True, shape.yaw_symmetry != 0])
    return fit_in_stages(evidence, residuals, pose0, free, stages)
