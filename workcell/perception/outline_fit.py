"""A recognised part of known outline, fitted to the images: which pixels are its own,
then its pose fitted to the depth image and refined in the colour image.

From the pose that the outline match found (:mod:`workcell.perception.outline_match`),
the pose (x, y, yaw) is fitted to the depth image about the part
(:mod:`workcell.perception.outline_depth`) and then to the outlines of its faces in the
full-resolution colour image (:mod:`workcell.perception.outline_colour`), as a box of
known size is. Where colour shows too little the depth fit stands; where a fit runs away
(the image holds too little about the part) the match's pose does.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from workcell.perception.colour_fit import ColourSource
from workcell.perception.depth_fit import SOFTNESS_FREE, SOFTNESS_KNOWN
from workcell.perception.outline import KnownOutline, posed_outline, signed_distance
from workcell.perception.outline_colour import fit_outline_to_colour
from workcell.perception.outline_depth import fit_outline_to_depth, outline_depth_evidence

__all__ = ["outline_own_pixels", "inside_outline", "fit_outline_in_images", "OUTLINE_STAGES"]

# The colour fit's stages (as colour_fit.COLOUR_STAGES): the sharp depth fit starts it
# within about a colour pixel, so the sharp stage alone, on fewer pixels than a box's
# (a part's outline holds more edge than the pose needs).
OUTLINE_STAGES = ((7.0, 2.0, 5, 600),)


def outline_own_pixels(component, top, *, xy, shape: KnownOutline, pose, camera_xy, margin: float = 0.012,
                       inside: float = 0.003) -> NDArray[np.bool_]:
    """Which pixels of ``component`` (h, w) can be the part's own: within ``margin`` (m)
    of its outline at ``pose`` (``xy``, shape (h, w, 2), world points), and, unless on
    the top face (``top``), not beyond (less ``inside``) an edge whose side face faces
    away from the camera at ``camera_xy`` (2,): the part shows no face there (as
    :func:`workcell.perception.box_pixels.own_pixels` for a box)."""
    polygon = posed_outline(shape.rough.outline, pose)
    distance, edge = signed_distance(xy.reshape(-1, 2), polygon, nearest=True)
    middle = 0.5 * (polygon + np.roll(polygon, -1, axis=0))
    along = np.roll(polygon, -1, axis=0) - polygon
    facing = np.sum(np.stack([along[:, 1], -along[:, 0]], axis=1) * (camera_xy - middle), axis=1) > 0
    distance, edge = distance.reshape(component.shape), edge.reshape(component.shape)
    return component & (distance <= margin) & (top | (distance < -inside) | facing[edge])


def inside_outline(xy: NDArray[np.float64], shape: KnownOutline, pose, margin: float) -> NDArray[np.bool_]:
    """Which world points (..., 2) lie inside the part's outline at ``pose`` grown by
    ``margin`` (m)."""
    distance = signed_distance(xy.reshape(-1, 2), posed_outline(shape.rough.outline, pose))
    return distance.reshape(xy.shape[:-1]) <= margin


def fit_outline_in_images(shape: KnownOutline, pose0, *, depth, camera, pixels, dropped, noise_at_1m: float,
                          table_z: float, colour: ColourSource | None, max_change: float = 0.025,
                          max_turn: float = math.radians(10)) -> tuple:
    """The pose (x, y, yaw), shape (3,), of a part of known outline fitted to the depth
    image (reliable ``pixels`` and ``dropped`` ones, each (rows, cols), of ``depth``
    seen by ``camera``) and then to ``colour``, and whether the colour fit held.

    The depth fit, on the coarse outline (the depth's noise is coarser still), runs
    first with the soft silhouette of free measurement (a start some millimetres off),
    then with the sharp one of a known size; the colour fit renders the fine outline. The
    pose found stands unless it moved more than ``max_change`` (m) or ``max_turn`` (rad)
    from ``pose0``.
    """
    start = np.asarray(pose0, dtype=float)
    pose = start
    for softness, iterations in ((SOFTNESS_FREE, 8), (SOFTNESS_KNOWN, 8)):
        evidence = outline_depth_evidence(depth, camera, pixels=pixels, dropped=dropped, noise_at_1m=noise_at_1m,
                                          shape=shape.rough, pose=pose, table_z=table_z)
        pose = fit_outline_to_depth(evidence, shape.rough, pose, table_z=table_z, softness=softness,
                                    iterations=iterations)
    in_colour = None if colour is None else fit_outline_to_colour(colour, shape, pose, table_z, OUTLINE_STAGES)
    if in_colour is not None:
        pose = in_colour
    turn = abs(math.remainder(pose[2] - start[2], 2 * math.pi))
    if np.any(np.abs(pose[:2] - start[:2]) > max_change) or turn > max_turn:
        return start, False  # the fit ran away where the image holds too little
    return pose, in_colour is not None
