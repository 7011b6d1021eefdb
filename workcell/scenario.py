"""Scenario files: which models, where the parts and obstacles are, camera, seed.

A scenario is YAML; every key is optional but ``parts``. Units are metres and degrees,
and the key names say so. The default scenario, ``models/scenarios/default.yaml``, is the
scene of the demonstrations and documents every key. :func:`load_scenario` refuses a file
with a message that names the field and the problem: an unknown key or part, a negative
size, a part or obstacle that intersects the table or another object, a pose off the
table, a value that is not finite or beyond what the cell holds (a box obstacle 5 mm to
1.5 m a side, a mesh obstacle 5 mm to 1 m, at most :data:`MAX_OBSTACLES` of them, camera
images up to 4096 px a side and 9.4 Mpx), a name that is not printable ASCII, a part or
obstacle named as one of the cell's model instances or frames. An obstacle's shape is
one of :mod:`workcell.obstacle_shapes`; the placement checks take its bounding box.
Every file it names (the catalogue, the cell's directives and what they include, an
obstacle's mesh) is read through :mod:`workcell.reading`: a named pipe, a device or a
folder is refused as what it is, never opened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from models import MODELS_DIR
from workcell._checks import (
    ScenarioError,
    boolean,
    bounded,
    check_keys,
    existing_file,
    identifier,
    integer,
    number,
    sequence,
    vector,
)
from workcell.assembly import DEFAULT_ASSEMBLY, Assembly, load_assembly
from workcell.camera_profiles import DEFAULT_PROFILE, PROFILES, CameraProfile
from workcell.cell import DEFAULT_DIRECTIVES, add_cell, reserved_names
from workcell.errors import clip
from workcell.grippers import DEFAULT_GRIPPER, GRIPPERS, Gripper, gripper_named
from workcell.objects import footprint_corners
from workcell.polygons import footprints_intersect, part_footprints
from workcell.obstacle_shapes import SHAPES, ObstacleShape, parse_shape
from workcell.yaml_files import read_yaml

__all__ = [
    "DEFAULT_SCENARIO",
    "CHANGED_SCENARIO",
    "CameraConfig",
    "ModelFiles",
    "ObjectPose",
    "Obstacle",
    "Scenario",
    "ScenarioError",
    "TableTop",
    "load_scenario",
    "parse_scenario",
    "read_table_top",
]

DEFAULT_SCENARIO = MODELS_DIR / "scenarios" / "default.yaml"
# The changed scene the collaborative sessions work in by default: every part moved and
# turned, a tool left on the table.
CHANGED_SCENARIO = MODELS_DIR / "scenarios" / "changed.yaml"
# Objects may touch the table and each other; overlaps deeper than this are refused.
_CONTACT_TOLERANCE = 1e-4
# Bounds on what a scenario may ask for: beyond them the simulator or the renderer would
# run for hours or exhaust memory rather than fail.
_MAX_IMAGE_PX = 4096  # px a side: larger images need more memory than the renderer gets
_MAX_IMAGE_PIXELS = 4096 * 2304  # px of one image (4K, 9.4 Mpx); see _camera for what it costs
_MIN_FOCAL_PX, _MAX_FOCAL_PX = 10.0, 100_000.0  # px: a field of view from about 175 degrees to a few arc minutes
_MIN_NEAR_M, _MAX_FAR_M = 0.01, 20.0  # m: the depth range; the cell is 2 m across
_MAX_COLOR_OFFSET_M = 0.5  # m: an RGB-D camera's colour imager beside its depth camera, a few cm in any real one
_DIRECTIVES_COLOR_FRAME = "directives"  # camera.color_offset_m: the colour camera where the directives put it
# The most obstacles a scene may hold: each is a body with its own collision pairs
# against both arms in every check (hundreds take tens of seconds and gigabytes of
# memory to build), and a table
# 0.8 x 1.4 m holds few tools beside five parts.
MAX_OBSTACLES = 50
_MIN_TIME_STEP = 1e-5
# s: the plant's step, the coarsest that keeps placements to 0.1 mm: they agree with
# those at 2 ms to 0.07 mm, as the 1 ms and 2 ms runs do with each other; at 4 ms they
# are 0.14 mm off (bench/bench_execution.py compares them).
DEFAULT_TIME_STEP = 3e-3
_MAX_SEED = 2**32 - 1  # the simulator's and numpy's random generators take 32-bit seeds
_MAX_HEIGHT_ABOVE_TABLE = 1.0  # m: a box's centre higher than this floats
_GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class ModelFiles:
    """The cell (a model-directives file, see :mod:`workcell.cell`) and the product's
    catalogue (:mod:`workcell.assembly`), as package://lfd_models/ URLs or file paths."""

    directives: str = DEFAULT_DIRECTIVES
    assembly: str = DEFAULT_ASSEMBLY
    gripper: str | None = None  # a name in workcell.grippers.GRIPPERS; None: the directives' own

    @property
    def gripper_model(self) -> str | None:
        """The model file both arms' grippers are loaded from instead of the directives'
        (None: the directives' own)."""
        return None if self.gripper is None else gripper_named(self.gripper).model


@dataclass(frozen=True)
class ObjectPose:
    """A box's place: centre ``xy`` on the table (m), ``yaw_deg`` about world z, and the
    height ``z`` of its centre (m; ``None``: resting on the table)."""

    xy: tuple
    yaw_deg: float = 0.0
    z: float | None = None


@dataclass(frozen=True)
class Obstacle:
    """Something on the table that is no part of the assembly (a tool dropped there), of
    a shape of :mod:`workcell.obstacle_shapes` (a box, a mesh); ``pose`` places the centre
    of its bounding box."""

    name: str
    pose: ObjectPose
    shape: ObstacleShape

    @property
    def size(self) -> tuple[float, ...]:
        """Its bounding box (length x, width y, height z), m: what lfd believes it to be
        when no camera measures it, and what the scenario's placement checks use."""
        return self.shape.size


@dataclass(frozen=True)
class CameraConfig:
    """The RGB-D camera on the robot's head: its ``profile``
    (:mod:`workcell.camera_profiles`: ``kinect_v2`` by default, ``realsense_d435``) gives
    the sensor's noise and lens and the defaults of the rest. The Kinect-like camera's:
    depth 512 x 424 (fx = fy = 365 px), and the Kinect's own colour camera, 1920 x 1080
    (fx = fy = 1066 px, 84 x 54 degrees), 5.2 cm beside it. ``width``, ``height`` and
    ``focal_px`` are the depth camera's (and of the colour image registered to it).
    ``color_offset_m`` places the colour camera in the depth camera's optical frame (the
    profile's, :attr:`CameraProfile.color_offset_m`); None: where the cell's directives
    put ``color_optical``."""

    enabled: bool = True
    width: int = 512
    height: int = 424
    focal_px: float = 365.0
    near_m: float = 0.5
    far_m: float = 4.5
    noise: bool = True
    color_width: int = 1920
    color_height: int = 1080
    color_focal_px: float = 1066.0
    profile: CameraProfile = DEFAULT_PROFILE
    color_offset_m: tuple[float, float, float] | None = None  # in the depth optical frame; None: the directives'

    @property
    def fov_y_rad(self) -> float:
        return 2.0 * math.atan(0.5 * self.height / self.focal_px)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    parts: dict  # part name -> ObjectPose
    table: "TableTop"  # the top surface of the cell's table (read from its model)
    obstacles: tuple = ()
    models: ModelFiles = field(default_factory=ModelFiles)
    camera: CameraConfig = field(default_factory=CameraConfig)
    time_step: float = DEFAULT_TIME_STEP
    seed: int = 0
    source: str = "<memory>"

    @property
    def assembly(self) -> Assembly:
        return load_assembly(self.models.assembly)

    @property
    def gripper(self) -> Gripper:
        """The gripper both arms carry (:mod:`workcell.grippers`)."""
        return gripper_named(self.models.gripper or DEFAULT_GRIPPER)

    def with_seed(self, seed: int) -> "Scenario":
        return replace(self, seed=seed)


@dataclass(frozen=True)
class TableTop:
    """The table's top surface: centre, extent and height in the world frame."""

    center_xy: np.ndarray  # shape (2,)
    size_xy: np.ndarray  # shape (2,)
    top_z: float

    def contains(self, corners_xy: np.ndarray) -> bool:
        lo = self.center_xy - self.size_xy / 2 - _CONTACT_TOLERANCE
        hi = self.center_xy + self.size_xy / 2 + _CONTACT_TOLERANCE
        return bool(np.all((corners_xy >= lo) & (corners_xy <= hi)))


def read_table_top(directives_url: str) -> TableTop:
    """The top surface of the cell's table: the collision box ``top_collision`` of the
    model instance ``table`` of the cell's directives."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    cell = add_cell(plant, directives_url=directives_url, arms=(), torso=False)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    for body_index in plant.GetBodyIndices(cell.table):
        for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            if inspector.GetName(geometry_id).endswith("top_collision"):
                shape = inspector.GetShape(geometry_id)
                X_BG = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id)).body_frame() \
                    .CalcPoseInWorld(plant.CreateDefaultContext()) @ inspector.GetPoseInFrame(geometry_id)
                size = np.array([shape.width(), shape.depth(), shape.height()])
                center = X_BG.translation()
                return TableTop(center_xy=center[:2], size_xy=size[:2], top_z=center[2] + size[2] / 2)
    raise ScenarioError(f"{directives_url}: the cell's table has no collision box 'top_collision'")


def _pose(where: str, data) -> ObjectPose:
    check_keys(where, data, {"xy"}, {"yaw_deg", "z"})
    xy = vector(f"{where}.xy", data["xy"], 2)
    yaw = number(f"{where}.yaw_deg", data.get("yaw_deg", 0.0))
    if abs(yaw) > 360.0:
        raise ScenarioError(f"{where}.yaw_deg: {yaw:g} is outside [-360, 360]; yaw is in degrees")
    z = data.get("z")
    return ObjectPose(xy=xy, yaw_deg=yaw, z=None if z is None else number(f"{where}.z", z))


def _pixels(where: str, data, key: str, default: int) -> int:
    """An image side in pixels: 16 to what renders within memory."""
    value = data.get(key, default)
    if isinstance(value, int) and not isinstance(value, bool) and value > _MAX_IMAGE_PX:
        raise ScenarioError(f"{where}.{key}: {value} px is above the most, {_MAX_IMAGE_PX} px a side: a larger "
                            f"image needs more memory than rendering it gets (the depth, colour and label "
                            f"images of every camera, with --png the pictures too)")
    return integer(f"{where}.{key}", value, minimum=16, maximum=_MAX_IMAGE_PX)


def _image_size(where: str, width: int, height: int, keys: str) -> None:
    if width * height > _MAX_IMAGE_PIXELS:
        raise ScenarioError(f"{where}: {keys}: {width} x {height} px ({width * height / 1e6:.1f} Mpx) is above the "
                            f"most, {_MAX_IMAGE_PIXELS / 1e6:.1f} Mpx an image (4096 x 2304): a larger one needs "
                            f"more memory than rendering it gets")


def _profile_defaults(profile: CameraProfile) -> CameraConfig:
    """The camera settings a profile gives, before the scenario's own keys."""
    return CameraConfig(width=profile.width, height=profile.height, focal_px=profile.focal_px,
                        near_m=profile.near_m, far_m=profile.far_m, color_width=profile.color_width,
                        color_height=profile.color_height, color_focal_px=profile.color_focal_px, profile=profile,
                        color_offset_m=profile.color_offset_m)


def _color_offset(where: str, value) -> tuple[float, float, float] | None:
    """The colour camera's origin in the depth camera's optical frame (m), or None for the
    directives' ``color_optical`` (the word ``directives``, or a profile without one)."""
    if value is None or value == _DIRECTIVES_COLOR_FRAME:
        return None
    if isinstance(value, str):
        raise ScenarioError(f"{where}: expected [x, y, z] in metres (the colour camera in the depth camera's optical "
                            f"frame) or {_DIRECTIVES_COLOR_FRAME!r} (where the cell's directives put color_optical), "
                            f"got {clip(value, 200)!r}")
    offset = vector(where, value, 3)
    if max(abs(x) for x in offset) > _MAX_COLOR_OFFSET_M:
        raise ScenarioError(f"{where}: {list(offset)} puts the colour camera more than {_MAX_COLOR_OFFSET_M:g} m from "
                            f"the depth camera; give it in metres, or {_DIRECTIVES_COLOR_FRAME!r} for the cell's "
                            f"color_optical")
    return (offset[0], offset[1], offset[2])


def _camera(where: str, data) -> CameraConfig:
    keys = {"enabled", "profile", "width", "height", "focal_px", "near_m", "far_m", "noise",
            "color_width", "color_height", "color_focal_px", "color_offset_m"}
    check_keys(where, data, set(), keys)
    name = data.get("profile", DEFAULT_PROFILE.name)
    if not isinstance(name, str) or name not in PROFILES:
        raise ScenarioError(f"{where}.profile: {clip(name, 200)!r} is no camera profile lfd knows; name one of "
                            f"{', '.join(PROFILES)} (a new camera is a profile in workcell/camera_profiles.py)")
    default = _profile_defaults(PROFILES[name])

    def focal(key: str) -> float:
        return bounded(f"{where}.{key}", data.get(key, getattr(default, key)), low=_MIN_FOCAL_PX,
                       high=_MAX_FOCAL_PX, unit="px", what=" (the focal length in pixels)")

    camera = CameraConfig(
        enabled=boolean(f"{where}.enabled", data.get("enabled", default.enabled)),
        width=_pixels(where, data, "width", default.width),
        height=_pixels(where, data, "height", default.height),
        focal_px=focal("focal_px"),
        near_m=bounded(f"{where}.near_m", data.get("near_m", default.near_m), low=_MIN_NEAR_M, high=_MAX_FAR_M,
                       unit="m", what=" (the depth range in metres)"),
        far_m=bounded(f"{where}.far_m", data.get("far_m", default.far_m), low=_MIN_NEAR_M, high=_MAX_FAR_M,
                      unit="m", what=" (the depth range in metres)"),
        noise=boolean(f"{where}.noise", data.get("noise", default.noise)),
        color_width=_pixels(where, data, "color_width", default.color_width),
        color_height=_pixels(where, data, "color_height", default.color_height),
        color_focal_px=focal("color_focal_px"),
        profile=default.profile,
        color_offset_m=_color_offset(f"{where}.color_offset_m", data.get("color_offset_m", default.color_offset_m)),
    )
    _image_size(where, camera.width, camera.height, "width x height")
    _image_size(where, camera.color_width, camera.color_height, "color_width x color_height")
    if camera.near_m >= camera.far_m:
        raise ScenarioError(f"{where}: near_m ({camera.near_m:g}) must be below far_m ({camera.far_m:g})")
    return camera


_FORMER_MODEL_KEYS = {"arm", "torso", "table"}


def _models(where: str, data) -> ModelFiles:
    keys = set(ModelFiles.__dataclass_fields__)
    check_keys(where, data, set(), keys | _FORMER_MODEL_KEYS)
    former = sorted(_FORMER_MODEL_KEYS & set(data))
    if former:
        raise ScenarioError(f"{where}.{former[0]}: the cell's models are one model-directives file now: give "
                            f"models.directives (see {DEFAULT_DIRECTIVES}) instead of arm, torso, table")
    for key, url in data.items():
        if not isinstance(url, str):
            what = "a gripper's name" if key == "gripper" else "a file path or a package://lfd_models/ URL"
            raise ScenarioError(f"{where}.{key}: expected {what}")
    if "gripper" in data and data["gripper"] not in GRIPPERS:
        raise ScenarioError(f"{where}.gripper: {clip(data['gripper'], 200)!r} is no gripper lfd knows; name one of "
                            f"{', '.join(sorted(GRIPPERS))} (a new gripper is a module in workcell/grippers)")
    files = ModelFiles(**data)
    for key, what in (("directives", "model-directives file"), ("assembly", "assembly catalogue")):
        existing_file(f"{where}.{key}", getattr(files, key), what=what)
    return files


def parse_scenario(data, source: str = "<memory>") -> Scenario:
    """Check a scenario given as plain data (what YAML loads) and build it."""
    where = source
    keys = {"models", "parts", "obstacles", "camera", "time_step", "seed"}
    check_keys(where, data, {"parts"}, keys - {"parts"})
    models = data.get("models")
    models_files = _models(f"{where}: models", {} if models is None else models)
    assembly = load_assembly(models_files.assembly)
    reserved = reserved_names(models_files.directives)
    _refuse_reserved_parts(assembly, models_files, reserved)
    _refuse_ungrippable_parts(f"{where}: models.gripper", assembly, gripper_named(models_files.gripper or DEFAULT_GRIPPER))

    parts_data = data["parts"]
    if not isinstance(parts_data, dict) or not parts_data:
        raise ScenarioError(f"{where}: parts: expected a mapping of part name to pose")
    parts = {}
    for part, pose in parts_data.items():
        identifier(f"{where}: parts.{clip(part)}", part)
        if part not in assembly.parts:
            raise ScenarioError(f"{where}: parts.{clip(part)}: unknown part; the assembly has "
                                + ", ".join(assembly.parts))
        parts[part] = _pose(f"{where}: parts.{part}", pose)

    obstacles = _obstacles(where, data.get("obstacles"), assembly, reserved=reserved,
                           directives=models_files.directives, folder=Path(source).parent)
    time_step = number(f"{where}: time_step", data.get("time_step", DEFAULT_TIME_STEP), positive=True)
    if time_step > 0.01:
        raise ScenarioError(f"{where}: time_step: {time_step:g} s is too coarse; use at most 0.01")
    if time_step < _MIN_TIME_STEP:
        raise ScenarioError(f"{where}: time_step: {time_step:g} s is too fine (a demo would take days to "
                            f"simulate); use at least {_MIN_TIME_STEP:g}")
    scenario = Scenario(
        parts=parts,
        table=read_table_top(models_files.directives),
        obstacles=tuple(obstacles),
        models=models_files,
        camera=_camera(f"{where}: camera", data.get("camera") or {}),
        time_step=time_step,
        seed=integer(f"{where}: seed", data.get("seed", 0), minimum=0, maximum=_MAX_SEED),
        source=source,
    )
    check_placement(scenario, assembly)
    return scenario


def _refuse_ungrippable_parts(where: str, assembly: Assembly, gripper: Gripper) -> None:
    """Refuse a gripper that cannot hold one of the parts the robot moves, by the
    simulator's seal rule (:mod:`workcell.suction`) with the cups turned as the part lies
    (or by a half turn): on a box, every cup's centre over its top face; on a mesh part,
    every cup's disc on one of its grasp faces. And the part's weight must be within the
    gripper's holding force."""
    for name, spec in assembly.parts.items():
        if name == assembly.base:
            continue
        if spec.mass * _GRAVITY > gripper.holding_force:
            raise ScenarioError(f"{where}: the {gripper.name} gripper holds {gripper.holding_force:g} N, less than "
                                f"{name}'s weight ({spec.mass * _GRAVITY:.1f} N); use a gripper that holds more")
        if spec.shape == "box":
            fits = bool(np.all(np.abs(gripper.footprint()[:, :2]) <= np.asarray(spec.size[:2]) / 2))
        else:
            faces = zip(spec.grasp_faces or (), spec.grasp_outlines or ())
            fits = any(gripper.fits_on(outline, centre[:2], yaw) for (centre, _), outline in faces
                       for yaw in (0.0, math.pi))
        if not fits:
            length, width = gripper.span()
            raise ScenarioError(f"{where}: the {gripper.name} gripper ({gripper.description}, "
                                f"{1000 * length:.0f} x {1000 * width:.0f} mm) fits on no flat upward face of "
                                f"{name}; use a gripper whose cups fit on it")


def _refuse_reserved_parts(assembly: Assembly, models_files: ModelFiles, reserved: frozenset) -> None:
    """Refuse a catalogue part named as one of the cell's model instances."""
    for part in assembly.parts:
        if part in reserved:
            raise ScenarioError(f"{existing_file('models.assembly', models_files.assembly)}: parts.{part}: "
                                f"{_reserved_reason(part, models_files.directives, reserved)}; rename the part")


def _reserved_reason(label: str, directives: str, reserved: frozenset) -> str:
    shown = ", ".join(sorted(reserved))
    return (f"{label!r} is a name the cell takes (its model instances and frames: {shown}, from "
            f"{clip(directives, 200)})")


def _obstacles(where: str, data, assembly: Assembly, *, reserved: frozenset = frozenset(),
               directives: str = DEFAULT_DIRECTIVES, folder: Path = Path(".")) -> list:
    """The scenario's obstacles: at most :data:`MAX_OBSTACLES` with a unique name that the
    cell does not take, a shape (:func:`workcell.obstacle_shapes.parse_shape`: a box of a
    size the table holds, a mesh file in ``folder``) and a pose."""
    items = sequence(f"{where}: obstacles", data)
    if len(items) > MAX_OBSTACLES:
        raise ScenarioError(f"{where}: obstacles: {len(items)} obstacles, above the most, {MAX_OBSTACLES}: "
                            f"every obstacle is checked against both arms at every step; leave out those "
                            f"the arms cannot reach")
    obstacles: list[Obstacle] = []
    for i, item in enumerate(items):
        at = f"{where}: obstacles[{i}]"
        check_keys(at, item, {"name", "xy"}, {"yaw_deg", "z", *SHAPES})
        shape = parse_shape(at, item, folder)
        label = identifier(f"{at}.name", item["name"])
        if label in reserved:
            raise ScenarioError(f"{at}.name: {_reserved_reason(label, directives, reserved)}; rename the obstacle")
        if label in assembly.parts or label in [o.name for o in obstacles]:
            raise ScenarioError(f"{at}.name: {label!r} is already used by a part or obstacle")
        pose = _pose(at, {k: v for k, v in item.items() if k in ("xy", "yaw_deg", "z")})
        obstacles.append(Obstacle(name=label, pose=pose, shape=shape))
    return obstacles


def check_placement(scenario: Scenario, assembly: Assembly) -> None:
    """Refuse objects off the table, sunk into it, or intersecting each other (a part
    seen from above as its outline, :func:`workcell.polygons.part_footprints`, so a part
    may stand in another's notch; an obstacle as its box)."""
    table = scenario.table
    boxes: list[tuple] = []  # (field, pose, size, the part's catalogue entry or None)
    for part, pose in scenario.parts.items():
        boxes.append((f"parts.{part}", pose, assembly.parts[part].size, assembly.parts[part]))
    for i, obstacle in enumerate(scenario.obstacles):
        boxes.append((f"obstacles[{i}] ({obstacle.name})", obstacle.pose, obstacle.size, None))
    placed: list[tuple] = []  # (label, footprint pieces, (bottom z, top z))
    for label, pose, size, spec in boxes:
        at = f"{scenario.source}: {label}"
        corners = footprint_corners(pose.xy, pose.yaw_deg, size)
        if not table.contains(corners):
            lo = table.center_xy - table.size_xy / 2
            hi = table.center_xy + table.size_xy / 2
            hint = " (positions are in metres)" if max(map(abs, pose.xy)) > 10 else ""
            raise ScenarioError(
                f"{at}: pose xy={list(pose.xy)} puts the object outside the table, which spans "
                f"x in [{lo[0]:.2f}, {hi[0]:.2f}] and y in [{lo[1]:.2f}, {hi[1]:.2f}]{hint}"
            )
        z = table.top_z + size[2] / 2 if pose.z is None else pose.z
        bottom = z - size[2] / 2
        if bottom < table.top_z - _CONTACT_TOLERANCE:
            raise ScenarioError(
                f"{at}.z: the object intersects the table: its bottom is "
                f"{1000 * (table.top_z - bottom):.1f} mm below the table top (z = {table.top_z:.3f} m); "
                f"omit z to rest it on the table"
            )
        if bottom > table.top_z + _MAX_HEIGHT_ABOVE_TABLE:
            raise ScenarioError(f"{at}.z: the object floats {bottom - table.top_z:.3g} m above the table "
                                f"(z is the height of its centre, in metres); omit z to rest it on the table")
        pieces = [corners] if spec is None else part_footprints(spec, pose.xy, pose.yaw_deg)
        for other_label, other_pieces, other_z in placed:
            z_overlap = min(z + size[2] / 2, other_z[1]) - max(bottom, other_z[0])
            if z_overlap > _CONTACT_TOLERANCE and footprints_intersect(pieces, other_pieces, _CONTACT_TOLERANCE):
                raise ScenarioError(f"{at}: intersects {other_label}; move one of them apart")
        placed.append((label, pieces, (bottom, z + size[2] / 2)))


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read and check a scenario file (``None``: the default scenario)."""
    path = Path(DEFAULT_SCENARIO if path is None else path)
    return parse_scenario(read_yaml(path, "scenario"), source=str(path))
