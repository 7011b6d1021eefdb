"""Object identification (paper section 3.2): which current object is which original one.

A current object takes the identity of the original object with the same dimensions;
among several originals of the same dimensions (the two side parts) the one nearest in
pose; current objects whose dimensions match no original are obstacles. A part that
perception recognised by its outline (a mesh part: a cylinder, an L-bracket) is one of
the originals of that symmetry and bounding box, which it reports in the part's own
frame; a box is never one of those, nor such a part a box. Matching is one
assignment over all objects (scipy's linear_sum_assignment), so two current objects
never take the same identity. An identified part's pose is then refined with its known
size against the colour image, or the depth image where colour shows too little
(:meth:`DetectedObject.refined_in_images`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from workcell.objects import SceneObject, mean_object, symmetric_yaw_difference

__all__ = ["Identification", "identify", "originals_from_demos", "unexplained", "DIMENSION_TOLERANCE",
           "UNEXPLAINED_DISTANCE", "UNEXPLAINED_SHARE"]

# The measured size of a box is within a few millimetres (with the colour image about
# 2 mm at worst, on depth alone about 4 mm); parts differ by 3 cm or more.
DIMENSION_TOLERANCE = 0.010  # m, per dimension
_YAW_WEIGHT = 0.05  # m per rad when comparing poses
# Cost (m) of taking a detection with a size left uncertain for a part, beyond any
# distance on the table: a detection that fits a part's every size is that part before
# one that only might be (else a part moved far, fully in view, can lose to a small
# tool near its old place that, one side of it unmeasured, fits the part's size too).
_UNCERTAIN_COST = 10.0
# A part whose detection's outline lies this far (m) beyond the part's fitted footprint,
# for more than UNEXPLAINED_SHARE of its points, was seen merged with something lying
# against it (a tool of about its height, side by side: the fit of the part's known size
# then lands 3 cm and 25 degrees off). For a part measured on its own the share is 0;
# for such a merge, about 0.4.
UNEXPLAINED_DISTANCE = 0.02
UNEXPLAINED_SHARE = 0.2


@dataclass
class Identification:
    """Current objects labelled with the original objects' names.

    Attributes
    ----------
    parts : dict of original name -> DetectedObject
        Identified objects, poses refined with the known size.
    obstacles : list of DetectedObject
    missing : list of str
        Originals that no current object matches.
    merged : dict of original name -> float
        Parts whose detection is more than the part: the share of its outline's points
        beyond the fitted footprint (:func:`unexplained`).
    """

    parts: dict = field(default_factory=dict)
    obstacles: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    merged: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "parts": {name: obj.to_dict() for name, obj in self.parts.items()},
            "obstacles": [obj.to_dict() for obj in self.obstacles],
            "missing": list(self.missing),
        }


def unexplained(detected, fitted) -> float:
    """Of ``detected``'s outline points (its ``evidence``, shape (n, 2)), the share more
    than :data:`UNEXPLAINED_DISTANCE` outside the footprint of ``fitted`` (the part's
    known size fitted to it); 0 for a part recognised by its outline."""
    points = detected.evidence
    if points is None or len(points) == 0 or fitted.part is not None:
        return 0.0
    c, s = math.cos(fitted.yaw), math.sin(fitted.yaw)
    d = np.asarray(points) - np.asarray(fitted.position[:2])
    local = np.c_[c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]]
    beyond = np.hypot(*np.maximum(np.abs(local) - np.asarray(fitted.size[:2]) / 2, 0.0).T) > UNEXPLAINED_DISTANCE
    return float(beyond.mean())


def originals_from_demos(demos) -> list[SceneObject]:
    """The original objects: each object's mean pose over the demos' starting scenes."""
    by_name: dict = {}
    for demo in demos:
        for obj in demo.objects:
            by_name.setdefault(obj.name, []).append(obj)
    return [mean_object(objects) for objects in by_name.values()]


def _dimensions_match(detected, original: SceneObject, tolerance: float, turned: bool = False) -> bool:
    """Whether a detection can be the original, by size.

    Certain sizes must agree within ``tolerance``; a size that a hidden side left
    uncertain can only be too small, or unmeasured (NaN). When anything is uncertain, the footprint may
    also have been measured turned by 90 degrees (length and width swapped). With
    ``turned``, an uncertain size may also reach the original footprint's diagonal: the
    little seen of a partly hidden box may have put its yaw off (by tens of degrees, a
    5 x 4 cm part measured over 6 cm long). A part recognised by its outline and an
    original with a ``yaw_symmetry`` match when both state the same one and their
    bounding boxes agree.
    """
    measured = np.asarray(detected.size)
    size = np.asarray(original.size)
    if detected.yaw_symmetry is not None or original.yaw_symmetry is not None:
        return detected.yaw_symmetry == original.yaw_symmetry and bool(np.all(np.abs(measured - size) <= tolerance))
    uncertain = [axis in detected.uncertain for axis in ("length", "width", "height")]
    pairings = [(0, 1)] if not any(uncertain) else [(0, 1), (1, 0)]
    diagonal = float(np.hypot(size[0], size[1]))
    for pairing in pairings:
        target = np.array([size[pairing[0]], size[pairing[1]], size[2]])
        bound = np.array([diagonal, diagonal, size[2]]) if turned else target
        # An uncertain size may not have been measured at all (NaN): anything fits it.
        fits = [not measured[i] > bound[i] + tolerance if uncertain[i]
                else abs(measured[i] - target[i]) <= tolerance for i in range(3)]
        if all(fits) and not all(uncertain):
            return True
    return False


def _assigned(detections: list, originals: list, tolerance: float, turned: bool) -> list:
    """(detection index, original index) pairs: the assignment of least total cost (the
    distance from the original's pose, the turn, and :data:`_UNCERTAIN_COST` for a
    detection with an uncertain size) among those whose sizes match."""
    cost = np.full((len(detections), len(originals)), np.inf)
    for i, detected in enumerate(detections):
        for j, original in enumerate(originals):
            if _dimensions_match(detected, original, tolerance, turned):
                distance = np.linalg.norm(np.asarray(detected.position[:2]) - original.position[:2])
                turn = abs(symmetric_yaw_difference(detected.yaw, original.yaw, original.size, original.yaw_symmetry))
                uncertain = any(axis in detected.uncertain for axis in ("length", "width", "height"))
                cost[i, j] = distance + _YAW_WEIGHT * turn + _UNCERTAIN_COST * uncertain
    if cost.size == 0:
        return []
    rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, 1e6))
    return [(i, j) for i, j in zip(rows, cols) if np.isfinite(cost[i, j])]


def identify(detections: list, originals: list, tolerance: float = DIMENSION_TOLERANCE,
             frame=None, table_z: float | None = None) -> Identification:
    """Identify ``detections`` (perception) against ``originals`` (SceneObject records).

    With ``frame`` (a workcell.camera.Frame) and ``table_z``, identified parts are
    refined against the depth image with their known size.
    """
    pairs = _assigned(detections, originals, tolerance, turned=False)
    # An original left over may be a partly hidden detection whose yaw its hidden sides
    # put off: matched among those left over only, never taking a detection that fits.
    left_detections = sorted(set(range(len(detections))) - {i for i, _ in pairs})
    left_originals = sorted(set(range(len(originals))) - {j for _, j in pairs})
    if left_detections and left_originals:
        pairs += [(left_detections[a], left_originals[b]) for a, b in _assigned(
            [detections[i] for i in left_detections], [originals[j] for j in left_originals], tolerance, turned=True)]
    result = Identification()
    for i, j in pairs:
        original, detected = originals[j], detections[i]
        if frame is not None and table_z is not None:
            detected = detected.refined_in_images(original.size, frame.depth, frame.camera, table_z=table_z,
                                                 color=frame.color_hd, color_camera=frame.color_camera)
        else:
            detected = detected.with_known_size(original.size)
        result.parts[original.name] = detected
        share = unexplained(detections[i], detected)
        if share > UNEXPLAINED_SHARE:
            result.merged[original.name] = share
    matched_detections, matched_originals = {i for i, _ in pairs}, {j for _, j in pairs}
    result.obstacles = [d for i, d in enumerate(detections) if i not in matched_detections]
    result.missing = [o.name for j, o in enumerate(originals) if j not in matched_originals]
    return result
