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

Here: the residuals of a pose (:func:`colour_residuals`) and the fits that drive them,
coarse to fine (:func:`fit_box_to_colour`, :func:`fit_in_stages`) and from starts all
round (:func:`fit_box_to_colour_any_yaw`). The outlines are rendered by
:mod:`workcell.perception.colour_outlines`, the pixels gathered by
:mod:`workcell.perception.colour_evidence`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from workcell.camera import CameraModel
from workcell.perception._levenberg_marquardt import (
    FINITE_DIFFERENCE_STEPS,
    cauchy_cost,
    levenberg_marquardt_iterates,
    probes,
    solve_small,
)
from workcell.perception.colour_evidence import MAX_PIXELS, ColourEvidence, ColourRegion, colour_evidence
from workcell.perception.colour_outlines import COVERAGE_SLOPE, coverage_of, visible_edge_lines

__all__ = ["ColourSource", "colour_residuals", "colour_source", "fit_box_to_colour", "fit_in_stages",
           "stage_iterates", "fit_box_to_colour_any_yaw", "COLOUR_STAGES", "KNOWN_STAGES", "ANY_YAW_STAGES",
           "ANY_YAW_SCREENING", "ANY_YAW_KEEP"]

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
# Every start runs this many iterations of the coarse stage; then only the starts whose
# pose costs (on the pixels about the box) at most ANY_YAW_KEEP times the least go on.
# After two iterations a start that will end at the winner (within 3 degrees and 2 mm)
# is the cheapest, and one that will end elsewhere costs well over twice as much; after
# one iteration the two are too close to tell apart.
# The kept starts' coarse stage goes on where it stopped (the same pixels, the same
# solver state): each kept start ends where it would have without the pause.
ANY_YAW_SCREENING = 2
ANY_YAW_KEEP = 2.0


def colour_residuals(evidence: ColourEvidence, camera, pose, *, height: float, table_z: float,
                     slope: float = COVERAGE_SLOPE, probes: NDArray[np.float64] | None = None):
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
    lines = visible_edge_lines(camera, poses, height, table_z)  # (k, 4, f, 3)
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


@dataclass(frozen=True)
class ColourSource:
    """A colour image, its camera, and where in it an object's colour may be read."""

    color: NDArray[np.uint8]
    camera: CameraModel
    region: ColourRegion
    noise: float


def colour_source(color, camera, region, noise) -> "ColourSource | None":
    if color is None or camera is None or region is None:
        return None
    return ColourSource(np.asarray(color), camera, region, noise)


def fit_box_to_colour(source: ColourSource, pose0, *, height, table_z, free, stages=COLOUR_STAGES):
    """Box pose (and footprint) that best explains the colour image near an object
    (:func:`colour_residuals`), or None where the image shows too little of it (no
    contrast against the table, hidden).

    Colour edges are sharp, so the fit is coarse to fine: the edges rendered blurred
    over a wide band of pixels first (a wide basin around a start some pixels off),
    then sharper over narrower bands, each band taken about the pose found so far.
    Arguments as :func:`workcell.perception.depth_fit.fit_box_to_depth`.
    """
    return fit_in_stages(*_box_in_colour(source, height, table_z), pose0, free, stages)


def _box_in_colour(source: ColourSource, height, table_z) -> tuple[Callable, Callable]:
    """(evidence, residuals) of a box in ``source``, as :func:`fit_in_stages` takes them."""
    def evidence(pose, band, max_pixels):
        return colour_evidence(source.color, source.camera, source.region, pose=pose, height=height, table_z=table_z,
                               colour_noise=source.noise, band_px=band, max_pixels=max_pixels)

    def residuals(evidence, pose, slope, offsets):
        return colour_residuals(evidence, source.camera, pose, height=height, table_z=table_z, slope=slope,
                                probes=offsets)

    return evidence, residuals


def fit_box_to_colour_any_yaw(source: ColourSource, pose0, *, height, table_z, free,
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
        return cauchy_cost(colour_residuals(common, source.camera, pose, height=height, table_z=table_z))

    if len(common) < 20:
        order, kept = list(range(len(coarse))), len(coarse)
    else:
        costs = np.array([cost(pose) for pose in coarse])
        order = list(np.argsort(costs, kind="stable"))
        kept = int(np.count_nonzero(costs <= ANY_YAW_KEEP * costs.min()))
    fits: list[np.ndarray] = []  # each (x, y, yaw)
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
    (and a margin) of its centre: a square every yaw of the box lies in. (Looked at on
    the full grid: a coarser one, with fewer pixels, can choose the wrong start for a
    part half behind a tall tool, as in
    ``test_a_turned_part_behind_a_tall_tool_is_measured_at_its_yaw``.)"""
    reach = float(np.hypot(pose0[3], pose0[4])) + 0.02
    about = np.array([pose0[0], pose0[1], 0.0, reach, reach])
    eye = np.asarray(source.camera.X_WC)[:3, 3]
    band_px = source.camera.fx * reach / np.linalg.norm(eye - [pose0[0], pose0[1], table_z])
    return colour_evidence(source.color, source.camera, source.region, pose=about, height=height, table_z=table_z,
                           colour_noise=source.noise, band_px=band_px, max_pixels=4 * MAX_PIXELS)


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

    return levenberg_marquardt_iterates(evaluate, np.asarray(pose0, dtype=float), free=free,
                                        steps=FINITE_DIFFERENCE_STEPS[free],
                                        iterations=int(iterations), residuals=residuals_alone)
