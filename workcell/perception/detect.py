"""Boxes on the table in one depth image (and the colour camera's image): :func:`perceive`
runs the steps in order, and what it reports.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import KW_ONLY, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from workcell.camera import CameraModel, Frame
from workcell.objects import SceneObject, canonical_box, footprint_corners
from workcell.poses import FloatVector
from workcell.perception._errors import PerceptionError
from workcell.perception.box_pixels import PixelIndices, dropped_pixels, fit_pixels, inside_box, own_pixels, to_box_frame
from workcell.perception.colour_evidence import ColourRegion, colour_usable
from workcell.perception.colour_fit import (
    COLOUR_STAGES,
    KNOWN_STAGES,
    colour_source,
    fit_box_to_colour,
    fit_box_to_colour_any_yaw,
)
from workcell.perception.depth_fit import SOFTNESS_FREE, SOFTNESS_KNOWN, depth_evidence, fit_box_to_depth
from workcell.perception.footprint import Footprint, fit_footprint, fit_known_box, uncertain_sides
from workcell.perception.outline_fit import fit_outline_in_images, inside_outline, outline_own_pixels
from workcell.perception.outline import KnownOutline
from workcell.perception.outline_match import OutlineMatch, match_outline
from workcell.perception.segmentation import (
    Component,
    component_window,
    label_objects_above,
    peel,
    side_faces,
    top_face,
    top_face_height,
)
from workcell.perception.table import DepthImage, SensorDepth, TablePlane, fit_table_plane, read_depth_image
from workcell.perception.top_face_boundary import MIN_CROSSINGS, top_face_boundary

__all__ = ["PerceptionParams", "DetectedObject", "PerceptionResult", "perceive", "perceive_frame"]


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
    """A box found on the table, or a part recognised by its outline.

    Attributes
    ----------
    position : array, shape (3,)
        Centre of the box (of a recognised part's bounding box), world frame (m).
    yaw : float
        Rad, canonical (a recognised part's: of its frame, modulo its symmetry).
    size : array, shape (3,)
        Length, width, height above the table (m); length >= width. A recognised
        part's: its bounding box in its frame.
    uncertain : tuple of str
        What could not be measured because something hides part of the object:
        any of "length", "width", "position", "yaw". Empty when fully seen.
    occluded_fraction : float
        Share of the top face's boundary hidden by something nearer the camera.
    """

    label: str
    _: KW_ONLY
    position: NDArray[np.float64]
    yaw: float
    size: NDArray[np.float64]
    n_pixels: int
    uncertain: tuple[str, ...] = ()
    occluded_fraction: float = 0.0
    measured_in_colour: bool = False
    """Whether the footprint was fitted to the colour image (else to depth alone)."""
    evidence: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)
    """World (x, y) points on the box's sides, shape (n, 2): what the fit used."""
    pixels: PixelIndices | None = field(default=None, repr=False, compare=False)
    """(rows, cols) of the reliable pixels of the object and the table around it."""
    dropped: PixelIndices | None = field(default=None, repr=False, compare=False)
    """(rows, cols) of the pixels without depth around the object (its depth steps)."""
    colour_region: ColourRegion | None = field(default=None, repr=False, compare=False)
    """Where the object's colour mixes only with the table's (no third surface near)."""
    part: str | None = None
    """The catalogue part whose outline this is (one of those with that outline); None for a box."""
    yaw_symmetry: int | None = None
    """That part's rotational symmetry about z (0 continuous, 1 none, 2, 4); None for a box."""
    seen_from: NDArray[np.float64] | None = field(default=None, compare=False)
    """Where the camera that saw it was (world, m), shape (3,): what it hides lies beyond
    it from there (:mod:`verify.unseen`)."""

    def with_known_size(self, size: FloatVector) -> "DetectedObject":
        """This object refitted as a box of known ``size`` (l, w, h): a better pose.

        Once identified, a part's footprint is known: fitting a rectangle of that size to
        the boundary evidence fixes position and yaw far better than free measurement,
        above all for small parts (see :func:`~workcell.perception.footprint.fit_known_box`).
        A part recognised by its outline was fitted with its shape already.
        """
        if self.part is not None or self.evidence is None or len(self.evidence) < 5:
            return self
        centre, yaw = fit_known_box(self.evidence, size[:2], self.position[:2], self.yaw)
        yaw_c, size_c = canonical_box(yaw, size)
        position = np.array([centre[0], centre[1], self.position[2] - self.size[2] / 2 + size[2] / 2])
        return replace(self, position=position, yaw=yaw_c, size=np.array(size_c))

    def refined_in_images(self, size: FloatVector, depth: SensorDepth, camera: "CameraModel", *, table_z: float,
                          color: NDArray[np.uint8] | None = None,
                          color_camera: "CameraModel | None" = None) -> "DetectedObject":
        """This object, of known ``size``, fitted to the images themselves.

        Analysis by synthesis: the pose (x, y, yaw) whose rendered box best explains the
        colour image ``color`` seen by ``color_camera`` (default: the depth camera)
        about its faces' outlines (:func:`~workcell.perception.colour_fit.fit_box_to_colour`);
        without a colour image or where it shows too little, the depth of the object's
        and the surrounding table's reliable pixels and the dropped pixels on its depth
        steps (:func:`~workcell.perception.depth_fit.fit_box_to_depth`). A part
        recognised by its outline was fitted so already.
        """
        if self.part is not None:
            return self
        if self.pixels is None:
            return self.with_known_size(size) if self.uncertain else self
        size = np.asarray(size, dtype=float)
        free = np.array([True, True, True, False, False])
        colour = colour_source(color, color_camera or camera, self.colour_region,
                               PerceptionParams().colour_noise)
        pose = None
        if colour is not None and self.uncertain:
            # A hidden side left the yaw to few points (a small part behind a tool can
            # be measured tens of degrees off): from starts all round, the best. Their
            # coarse stage's wide basin takes the measured centre, a hidden side's
            # length off: the known box's fit to the boundary points (with_known_size)
            # would add a tenth of the time and no accuracy.
            pose = fit_box_to_colour_any_yaw(colour, self._pose_of_size(self, size), height=size[2], table_z=table_z,
                                             free=free)
        elif colour is not None:
            # From a footprint already fitted in colour, the sharp stages suffice.
            stages = KNOWN_STAGES if self.measured_in_colour else COLOUR_STAGES
            pose = fit_box_to_colour(colour, self._pose_of_size(self, size), height=size[2], table_z=table_z, free=free,
                                     stages=stages)
        if pose is None:
            start = self.with_known_size(size) if self.uncertain else self
            pose0 = self._pose_of_size(start, size)
            dropped = self.dropped if self.dropped is not None else (np.zeros(0, int),) * 2
            evidence = depth_evidence(depth, camera, pixels=self.pixels, dropped=dropped,
                                      noise_at_1m=PerceptionParams().noise_at_1m,
                                      pose=pose0, height=size[2], table_z=table_z)
            pose = fit_box_to_depth(evidence, pose0, height=size[2], table_z=table_z, free=free,
                                    softness=SOFTNESS_KNOWN)
        yaw_c, size_c = canonical_box(float(pose[2]), size)
        return replace(self, position=np.array([pose[0], pose[1], table_z + size[2] / 2]),
                       yaw=yaw_c, size=np.array(size_c))

    def _pose_of_size(self, start: "DetectedObject", size: np.ndarray) -> np.ndarray:
        """(x, y, yaw, length, width), shape (5,): ``start``'s place with the known
        ``size``, the yaw turned by 90 degrees where this object was measured with its
        length and width the other way round."""
        yaw = start.yaw if (size[0] >= size[1]) == (self.size[0] >= self.size[1]) else start.yaw + math.pi / 2
        return np.array([start.position[0], start.position[1], yaw, size[0], size[1]])

    def as_scene_object(self) -> SceneObject:
        return SceneObject(self.label, tuple(map(float, self.position)), float(self.yaw),
                           tuple(map(float, self.size)), yaw_symmetry=self.yaw_symmetry,
                           seen_from=None if self.seen_from is None else tuple(map(float, self.seen_from)))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"label": self.label, "position": [float(v) for v in self.position],
               "yaw": float(self.yaw), "yaw_deg": math.degrees(self.yaw),
               "size": [float(v) for v in self.size], "n_pixels": self.n_pixels,
               "uncertain": list(self.uncertain), "occluded_fraction": self.occluded_fraction,
               "measured_in": "colour" if self.measured_in_colour else "depth"}
        if self.part is not None:
            out.update(part=self.part, yaw_symmetry=self.yaw_symmetry)
        if self.seen_from is not None:
            out["seen_from"] = [float(v) for v in self.seen_from]
        return out


@dataclass
class PerceptionResult:
    """What :func:`perceive` found: the objects, the table under them (its height, m,
    and its unit normal, shape (3,)), the wall time per step (s) and what a person should
    know of the picture."""

    objects: list[DetectedObject]
    table_height: float  # z of the table plane under the objects (m)
    table_normal: NDArray[np.float64]
    seconds: dict[str, float] = field(default_factory=dict)  # time per step
    warnings: list[str] = field(default_factory=list)


def perceive_frame(frame: Frame, params: PerceptionParams = PerceptionParams(),
                   known: Sequence[KnownOutline] = ()) -> PerceptionResult:
    """:func:`perceive` on a :class:`workcell.camera.Frame`: its depth, robot mask and
    full-resolution colour image."""
    return perceive(frame.depth, frame.camera, robot_mask=frame.robot_mask, params=params,
                    color=frame.color_hd, color_camera=frame.color_camera, known=known)


def perceive(depth: SensorDepth, camera: CameraModel, *, robot_mask: NDArray[np.bool_] | None = None,
             params: PerceptionParams = PerceptionParams(),
             color: NDArray[np.uint8] | None = None, color_camera: CameraModel | None = None,
             known: Sequence[KnownOutline] = ()) -> PerceptionResult:
    """Boxes on the table in one depth image, array shape (h, w), metres, and the parts
    of ``known`` outline among them.

    ``robot_mask``, shape (h, w), marks the robot's own pixels (self-filter).
    ``color``, shape (H, W, 3), uint8, a colour image seen by ``color_camera`` (by
    default the depth camera: a registered image): with it, each footprint is then
    fitted to the outlines of the box's faces in colour
    (:mod:`workcell.perception.colour_fit`). ``known``: the
    :class:`~workcell.perception.outline.KnownOutline` of the catalogue's parts that
    are not boxes (:func:`~workcell.perception.outline.known_outlines`): an object that
    one of them explains as well as a box, or better, is reported as that part
    (:mod:`workcell.perception.outline_match`), its pose fitted with its shape.

    Raises
    ------
    PerceptionError
        When no table is in view, or nothing stands on it.
    """
    seconds: dict[str, float] = {}
    with _timed(seconds, "point_cloud"):
        image = read_depth_image(depth, camera, robot_mask, params.depth_step)
    with _timed(seconds, "table_plane"):
        table = fit_table_plane(image.points, image.valid & ~image.unreliable, params.ransac_threshold,
                                params.seed)
        height = table.height_above(image.points)
    with _timed(seconds, "segmentation"):
        labels, n = label_objects_above(height, image.unreliable, params.min_height, params.max_height)
    with _timed(seconds, "boxes"):
        objects, warnings = _measure_objects(image, height, table, labels=labels, n_labels=n, params=params,
                                             color=color, color_camera=color_camera or camera, known=tuple(known))
    if not objects:
        raise PerceptionError("the table is empty: nothing stands on it higher than "
                              f"{1000 * params.min_height:g} mm")
    seen_from = np.asarray(camera.X_WC, dtype=float)[:3, 3].copy()
    objects = [replace(obj, seen_from=seen_from) for obj in objects]
    return PerceptionResult(objects=objects, table_height=table.z,
                            table_normal=table.normal, seconds=seconds, warnings=warnings)


@contextmanager
def _timed(seconds: dict, step: str):
    """Time the block into ``seconds[step]`` (wall time, s)."""
    start = time.perf_counter()
    yield
    seconds[step] = time.perf_counter() - start


def _measure_objects(image: DepthImage, height: np.ndarray, table: TablePlane, *, labels: np.ndarray,
                     n_labels: int, params: PerceptionParams, color, color_camera, known: tuple) -> tuple:
    """Every object on the table, as :class:`DetectedObject` in the order measured, and
    warnings (list of str).

    ``height``, shape (h, w): each pixel's height above ``table``; ``labels``, shape
    (h, w): the objects' connected components 1..``n_labels``, changed in place as
    objects are peeled apart.
    """
    objects: list[DetectedObject] = []
    warnings: list[str] = []
    # Objects that touch in the image (one in front of another) share a component: the
    # highest one is measured first, the pixels it explains are taken out, and what is
    # left is measured again.
    queue = [(k, bounds, np.inf) for k, bounds in enumerate(ndimage.find_objects(labels), start=1)]
    next_label = n_labels + 1
    while queue:
        k, bounds, parent_height = queue.pop(0)
        if bounds is None or np.count_nonzero(labels[bounds] == k) < params.min_pixels:
            continue
        component = component_window(labels, k, bounds)
        measured = _measure_component(image, height, table, labels=labels, component=component,
                                      parent_height=parent_height, params=params,
                                      color=color, color_camera=color_camera, known=known,
                                      label=f"object_{len(objects) + 1}")
        if measured is None:
            continue
        detected, explained, top_height = measured
        if component.touches_border:
            warnings.append(f"{detected.label}: at the edge of the image, partly out of view")
        pieces = peel(labels, component, explained, params.min_pixels, next_label)
        queue += [(piece, bounds, top_height) for piece, bounds in pieces]
        next_label += len(pieces)
        objects.append(detected)
    return objects, warnings


def _measure_component(image: DepthImage, height: np.ndarray, table: TablePlane, *, labels: np.ndarray,
                       component: Component, parent_height: float, params: PerceptionParams, color,
                       color_camera, known: tuple, label: str):
    """The box of a component's highest top face, or the part of ``known`` outline it is.

    Its top face, the boundary of that, the footprint the boundary and the side faces
    locate, what hidden sides leave uncertain, and, for a fully seen box, the footprint
    fitted to the images; or, where a known outline explains the boundary as well
    (:func:`~workcell.perception.outline_match.match_outline`), that part's pose fitted
    to the images (:func:`_measure_known_outline`).

    Returns
    -------
    (DetectedObject, array of bool, float) or None
        The box, which pixels of the component it explains (shape (h, w) of the
        component's window), and its height above the table; None where the component
        shows no top face of its own (none below ``parent_height``, the height of the
        object it was peeled from) or too little of its boundary.
    """
    win, mask = component.window, component.mask
    local, local_height = image.window(win), height[win]
    face = top_face_height(local_height[mask], local.depth[mask], params.min_height, params.noise_at_1m)
    if face is None:
        return None  # no height level with a face's support
    top_height, band = face
    if top_height > parent_height - 0.01:
        return None  # what is left of a taller object is the same object, not another
    top = top_face(mask, local_height, local.unreliable, top_height, band)
    if top.sum() < params.min_pixels // 2:
        return None
    boundary = top_face_boundary(local, top, top_plane=table.raised_by(top_height), slope=table.slope,
                                 max_gap=params.max_gap_px, offset=component.offset)
    if len(boundary.xy) < MIN_CROSSINGS:
        return None
    faces = side_faces(mask, top, local.unreliable, local_height, top_height)
    footprint = fit_footprint(boundary, local.points[faces][:, :2], local.points[top][:, :2],
                              image.camera.X_WC[:2, 3])
    uncertain = uncertain_sides(footprint)
    if component.touches_border:
        uncertain = sorted(set(uncertain) | {"length", "width", "position"})
    match = None
    if known:
        table_near = (labels[win] == 0) & ~local.unreliable & (np.abs(local_height) < 0.004)
        match = match_outline(known, top_height=top_height,
                              boundary_xy=np.vstack([boundary.xy, local.points[faces][:, :2]]),
                              top_xy=local.points[top][:, :2], table_xy=local.points[table_near][:, :2],
                              box=(footprint.centre, footprint.yaw, footprint.length, footprint.width))
    if match is not None:
        detected, explained = _measure_known_outline(image, local_height, table, labels=labels, component=component,
                                                     top=top, match=match,
                                                     uncertain=uncertain, params=params, color=color,
                                                     color_camera=color_camera, label=label)
        return replace(detected, occluded_fraction=float(boundary.occluded_fraction),
                       evidence=np.vstack(footprint.evidence)), explained, top_height
    mine = own_pixels(component.mask, top, xy=local.points[..., :2], centre=footprint.centre, yaw=footprint.yaw,
                      size_lw=(footprint.length, footprint.width), camera_xy=image.camera.X_WC[:2, 3])
    pixels, dropped, colour_region = _pixels_for_fits(image, local_height, labels, component, mine)
    centre, yaw, length, width = footprint.centre, footprint.yaw, footprint.length, footprint.width
    in_colour = False
    if not uncertain:
        centre, yaw, length, width, in_colour = _footprint_in_images(
            image, footprint, pixels=pixels, dropped=dropped, colour_region=colour_region, height=top_height,
            table_z=table.z_at(centre), params=params, color=color, color_camera=color_camera)
    position = np.array([centre[0], centre[1], table.z_at(centre) + top_height / 2])
    yaw_c, size = canonical_box(yaw, (length, width, top_height))
    if abs(width - length) > 1e-9 and size[0] != length:
        uncertain = [{"length": "width", "width": "length"}.get(u, u) for u in uncertain]
    explained = inside_box(local.points[..., :2], centre, yaw, (length, width), 0.008) & mask
    detected = DetectedObject(
        label=label, position=position, yaw=yaw_c, size=np.array(size),
        n_pixels=int(mask.sum()), uncertain=tuple(sorted(set(uncertain))),
        occluded_fraction=float(boundary.occluded_fraction), measured_in_colour=in_colour,
        evidence=np.vstack(footprint.evidence),
        pixels=pixels, dropped=dropped, colour_region=colour_region)
    return detected, explained, top_height


def _measure_known_outline(image: DepthImage, height: np.ndarray, table: TablePlane, *, labels: np.ndarray,
                           component: Component, top: np.ndarray, match: OutlineMatch, uncertain,
                           params: PerceptionParams, color, color_camera, label: str) -> tuple:
    """The part of a component that ``match`` recognised, fitted to the images
    (:func:`~workcell.perception.outline_fit.fit_outline_in_images`), and which pixels of
    the component's window it explains. Its shape is known, so a part partly hidden is
    fitted too (as an identified box is); its position (and yaw) are then reported
    uncertain, as the box measurement found them."""
    shape = match.shape
    local = image.window(component.window)
    mine = outline_own_pixels(component.mask, top, xy=local.points[..., :2], shape=shape, pose=match.pose,
                              camera_xy=image.camera.X_WC[:2, 3])
    pixels, dropped, colour_region = _pixels_for_fits(image, height, labels, component, mine)
    colour = colour_source(color, color_camera, colour_region, params.colour_noise)
    pose, in_colour = fit_outline_in_images(shape, match.pose, depth=image.depth, camera=image.camera, pixels=pixels,
                                            dropped=dropped,
                                            noise_at_1m=params.noise_at_1m, table_z=table.z_at(match.pose[:2]),
                                            colour=colour)
    hidden = {"position"} | ({"yaw"} & set(uncertain)) if uncertain else set()
    detected = DetectedObject(
        label=label, position=np.array([pose[0], pose[1], table.z_at(pose[:2]) + shape.height / 2]),
        yaw=canonical_box(float(pose[2]), shape.size, shape.yaw_symmetry)[0], size=shape.size.copy(),
        n_pixels=int(component.mask.sum()), uncertain=tuple(sorted(hidden)), measured_in_colour=in_colour,
        pixels=pixels, dropped=dropped, colour_region=colour_region, part=shape.name,
        yaw_symmetry=shape.yaw_symmetry)
    explained = inside_outline(local.points[..., :2], shape, pose, 0.008) & component.mask
    return detected, explained


def _pixels_for_fits(image: DepthImage, height: np.ndarray, labels: np.ndarray, component: Component,
                     mine: np.ndarray) -> tuple:
    """What the fits to the images may use of an object: (rows, cols) of the reliable
    pixels near its outline and of the table's around it, (rows, cols) of the pixels
    without depth on its depth steps, and the :class:`ColourRegion` where its colour
    may be read.

    Only the pixels the object may explain, ``mine``, count as its own: the component
    may hold another object that touches this one in the image. ``height``, ``mine``:
    shape (h, w) of the component's window.
    """
    win = component.window
    r0, c0 = component.offset
    local = image.window(win)
    # Rays beyond the sensor's range (the void past the table's far edge) missed the
    # object: the depth fit takes them for the table there. They are no depth step,
    # nor the table whose colour the colour fit reads around the object.
    too_far = np.isinf(local.depth)
    pixels = fit_pixels(mine, height, unreliable=local.unreliable, labels=labels[win], r0=r0, c0=c0, beyond=too_far)
    dropped = dropped_pixels(mine, ~local.valid & ~too_far, component.mask & ~mine, r0=r0, c0=c0)
    others = ((labels[win] != 0) & ~mine) | too_far
    if local.robot_mask is not None:
        others |= local.robot_mask
    region = ColourRegion(image.camera, row=r0, col=c0, mask=colour_usable(others, r0, c0, image.depth.shape),
                          others_W=local.points[others & local.valid])
    return pixels, dropped, region


def _footprint_in_images(image: DepthImage, footprint: Footprint, *, pixels, dropped,
                         colour_region: ColourRegion, height: float, table_z: float,
                         params: PerceptionParams, color, color_camera) -> tuple:
    """Centre (2,), yaw, length and width of a fully seen box of measured ``height``
    standing at ``table_z``, fitted to the depth and then the colour image (see
    :func:`_refine_footprint`), and whether the colour fit held."""
    start_pose = [footprint.centre[0], footprint.centre[1], footprint.yaw, footprint.length,
                  footprint.width]
    in_depth = depth_evidence(image.depth, image.camera, pixels=pixels, dropped=dropped, noise_at_1m=params.noise_at_1m,
                              pose=start_pose, height=height, table_z=table_z)
    colour = colour_source(color, color_camera, colour_region, params.colour_noise)
    centre, yaw, length, width, in_colour = _refine_footprint(
        in_depth, centre=footprint.centre, yaw=footprint.yaw, length=footprint.length, width=footprint.width,
        height=height, table_z=table_z, colour=colour)
    return centre, yaw, max(length, 1e-3), max(width, 1e-3), in_colour


# Beyond these, the colour fit and the depth fit it started from disagree (their noise on
# seeds 0-3: centres and sizes within 2 mm, yaws within 1 degree of each other).
_FITS_DISAGREE_M = 0.005
_FITS_DISAGREE_RAD = math.radians(2.0)


def _fits_disagree(in_depth: np.ndarray, in_colour: np.ndarray) -> bool:
    """Whether two fitted footprints (x, y, yaw, length, width), shape (5,), differ by
    more than their noise."""
    change = np.abs(np.asarray(in_colour) - np.asarray(in_depth))
    return bool(np.any(change[[0, 1, 3, 4]] > _FITS_DISAGREE_M) or change[2] > _FITS_DISAGREE_RAD)


def _covering_both(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The footprint (x, y, yaw, length, width), shape (5,), at ``first``'s yaw that covers
    both ``first`` and ``second`` (each such a footprint)."""
    corners = np.vstack([footprint_corners(p[:2], math.degrees(p[2]), p[3:5]) for p in (first, second)])
    local = to_box_frame(corners, first[:2], first[2])
    low, high = local.min(axis=0), local.max(axis=0)
    c, s = math.cos(first[2]), math.sin(first[2])
    centre = first[:2] + np.array([[c, -s], [s, c]]) @ ((low + high) / 2)
    return np.array([centre[0], centre[1], first[2], high[0] - low[0], high[1] - low[1]])


def _refine_footprint(evidence, *, centre, yaw, length, width, height, table_z,
                      max_change=0.025, max_turn=math.radians(10), colour=None):
    """Centre (2,), yaw, length and width of a box of measured ``height``, refitted to
    the depth image by :func:`~workcell.perception.depth_fit.fit_box_to_depth` and then, with
    ``colour`` (a ColourSource), to the colour image by
    :func:`~workcell.perception.colour_fit.fit_box_to_colour`, and whether the
    colour fit held; kept as they are if the fit moves them more than ``max_change``
    (m) or ``max_turn`` (rad). Where the colour fit and the depth fit disagree beyond
    their noise, the footprint at the colour's yaw that covers both."""
    start = np.array([centre[0], centre[1], yaw, length, width])
    free = np.ones(5, dtype=bool)
    # A start for the colour fit, which does the measuring: a few iterations suffice.
    pose = fit_box_to_depth(evidence, start, height=height, table_z=table_z, free=free, softness=SOFTNESS_FREE,
                            iterations=6 if colour is not None else 15)
    in_colour = None if colour is None else fit_box_to_colour(colour, pose, height=height, table_z=table_z, free=free)
    if in_colour is not None and _fits_disagree(pose, in_colour):
        # The colour image measures best, but not where it saw another edge than the
        # depth did (a neighbour of like colour, a shadow): neither alone, both covered.
        in_colour = _covering_both(in_colour, pose)
    if in_colour is not None:
        pose = in_colour
    change = np.abs(pose - start)
    if np.any(change[[0, 1, 3, 4]] > max_change) or change[2] > max_turn:
        pose, in_colour = start, None  # the fit ran away where the image holds too little
    return pose[:2], float(pose[2]), float(pose[3]), float(pose[4]), in_colour is not None
