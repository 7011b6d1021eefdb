"""The cell described once: a model-directives file, loaded into any plant by one function.

The torso, the table, both UR10 arms, their suction grippers and the head camera's
frames are Drake model directives (``models/cell/dual_ur10.dmd.yaml``, as Drake's
``examples/hardware_sim`` describes its cells). :func:`add_cell` processes them into a
plant: the simulator's (:mod:`workcell.station`), the collision checker's
(:mod:`verify.collision`), each arm's kinematics (:mod:`workcell.kinematics`) and the
table reading of the scenario check all call it, each keeping the models it needs. A
scenario names its directives (``models.directives``), so a cell with other mounts, another
camera pose or another table is a file, not code.

The directives must add these model instances (and weld them where they stand):
``torso``, ``table``, and for each arm of :data:`workcell.assembly.ARMS` ``<arm>_arm``
(a UR10: ``base_link`` ... ``tool0``) and ``<arm>_gripper`` (``gripper_body`` welded to
``tool0``, frame ``tcp``); and the frames ``camera_optical`` and ``color_optical``.

Before Drake reads a directives file, lfd reads it and every file it names itself: each
directives file (the scenario's and those it includes, ``add_directives``) bounded and
checked as YAML, with no NaN or infinity in it and no file that includes itself; each
model file (``add_model``) and the meshes that file names a regular file, never a named
pipe or a device that would block Drake's parser. The names of the model instances and
frames the directives add (:func:`reserved_names`) are the cell's: no part or obstacle
may take one.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
from pydrake.common.schema import Transform
from pydrake.multibody.parsing import (AddFrame, AddModel, LoadModelDirectives, ModelDirective, ModelDirectives,
                                       Parser, ProcessModelDirectives)

import models
from models import resolve
from workcell._checks import ScenarioError, existing_file
from workcell.assembly import ARMS
from workcell.errors import clip
from workcell.reading import read_bounded, regular_file
from workcell.yaml_files import FileCache, read_yaml

__all__ = ["DEFAULT_DIRECTIVES", "CellInstances", "add_cell", "arm_instance_names", "check_directives",
           "reserved_names", "DRAKE_INSTANCES"]

DEFAULT_DIRECTIVES = "package://lfd_models/cell/dual_ur10.dmd.yaml"
CAMERA_FRAMES = ("camera_optical", "color_optical")
# The model instances every Drake plant has before the cell's are added.
DRAKE_INSTANCES = ("WorldModelInstance", "DefaultModelInstance")
_MAX_INCLUDE_DEPTH = 16  # add_directives nested deeper than this is no cell lfd reads
_MAX_INCLUDES = 64  # files included in all: a few lines that include each other ten times over are billions


def arm_instance_names(arm: str) -> tuple[str, str]:
    """The model instances of one arm and its gripper: ``(<arm>_arm, <arm>_gripper)``."""
    return f"{arm}_arm", f"{arm}_gripper"


@dataclass(frozen=True)
class CellInstances:
    """Model instances of a cell in a plant (those that were added).

    Attributes
    ----------
    torso, table : ModelInstanceIndex or None
    arms : dict of arm name -> (arm instance, gripper instance)
    """

    torso: object
    table: object
    arms: dict


@dataclass(frozen=True)
class _CellFile:
    """A checked directives file: Drake's directives and the names of the model instances
    and frames they add (those of included files too, with their namespace)."""

    directives: object
    instances: frozenset
    included: tuple = ()  # the files it includes (add_directives), to read it again when one changes


_DIRECTIVES = FileCache()


def _load(url: str) -> _CellFile:
    """The directives of ``url`` (a package:// URL or a file path), checked for our
    instances; read again only when the file has changed."""
    return _DIRECTIVES.get(existing_file("models.directives", url, what="model-directives file"), _read_directives,
                           also=lambda cell: cell.included)


def _uri_path(uri) -> Path | None:
    """The local file a directives file's URI names (package://lfd_models/..., file:///...),
    or None for one Drake resolves (and refuses) itself."""
    if not isinstance(uri, str):
        return None
    if uri.startswith("package://lfd_models/"):
        return resolve(uri)
    if uri.startswith("file://"):
        return Path(unquote(urlparse(uri).path))
    return None


def _included_file(at: str, uri, what: str) -> Path | None:
    """The file of ``uri`` if it is a regular one (refused as what it is otherwise: a
    named pipe would block Drake's parser forever)."""
    path = _uri_path(uri)
    if path is None:
        return None
    try:
        return regular_file(path, what=what, error=ScenarioError)
    except ScenarioError as err:
        raise ScenarioError(f"{at}: {err}") from None


_REFERENCE = re.compile(rb"""filename\s*=\s*["']([^"']+)["']|<uri>\s*([^<\s]+)\s*</uri>""")
_MAX_MODEL_BYTES = 16 << 20  # a URDF or SDFormat file is text; ours are a few kB


def _check_model_references(at: str, model_file: Path) -> None:
    """Refuse a model file whose meshes (URDF ``filename=``, SDFormat ``<uri>``) are named
    pipes, devices or folders: Drake's parser would open them."""
    data = read_bounded(model_file, what="model file", limit=_MAX_MODEL_BYTES, error=ScenarioError)
    for match in _REFERENCE.finditer(data):
        name = (match.group(1) or match.group(2)).decode("utf-8", errors="replace")
        path = _uri_path(name)
        if path is None and "://" not in name and not name.startswith("model:"):
            path = model_file.parent / name
        if path is None:
            continue
        try:
            present = path.exists() or path.is_symlink()
        except (OSError, ValueError):
            continue
        if present:
            try:
                regular_file(path, what="mesh of the model", error=ScenarioError)
            except ScenarioError as err:
                raise ScenarioError(f"{at}: {model_file.name} names {clip(name, 200)}: {err}") from None


def _refuse_non_finite(at: str, value) -> None:
    """Refuse a NaN or an infinity anywhere in a directive (a frame's translation, an
    angle) before Drake builds a cell at no place."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{at}: {value} is not a finite number; give the pose in metres and degrees")
    if isinstance(value, dict):
        for key, inner in value.items():
            _refuse_non_finite(f"{at}.{clip(key)}", inner)
    elif isinstance(value, list):
        for k, inner in enumerate(value):
            _refuse_non_finite(f"{at}[{k}]", inner)


def _walk(path: Path, chain: tuple, namespace: str = "", included: list | None = None) -> set:
    """The model instances and frames the directives file ``path`` adds, with every file it names
    checked before Drake opens any: each YAML file read bounded, each model file a regular
    file, no file that includes itself (``chain``: the files that led here)."""
    data = read_yaml(path, "model-directives file", drake_tags=True)
    items = data.get("directives") if isinstance(data, dict) else None
    instances = set()
    for i, item in enumerate(items if isinstance(items, list) else []):
        if not isinstance(item, dict):
            continue
        at = f"{path}: directives[{i}]"
        _refuse_non_finite(at, item)
        model, include = item.get("add_model"), item.get("add_directives")
        if isinstance(model, dict):
            model_file = _included_file(f"{at}.add_model.file", model.get("file"), "model file (URDF or SDFormat)")
            if model_file is not None:
                _check_model_references(f"{at}.add_model.file", model_file)
            if isinstance(model.get("name"), str):
                instances.add(namespace + model["name"])
        frame = item.get("add_frame")
        if isinstance(frame, dict) and isinstance(frame.get("name"), str):
            instances.add(namespace + frame["name"])  # looked up by name alone (camera_optical)
        if isinstance(include, dict):
            instances |= _include(f"{at}.add_directives", include, chain, namespace, included)
    return instances


def _include(at: str, include: dict, chain: tuple, namespace: str, included: list | None) -> set:
    """The instances of an ``add_directives`` entry's file, refused when it includes itself."""
    path = _included_file(f"{at}.file", include.get("file"), "model-directives file")
    if path is None:
        return set()
    seen = [p.resolve() for p in chain]
    if path.resolve() in seen:
        loop = " -> ".join(clip(p, 200) for p in (*chain[seen.index(path.resolve()):], path))
        raise ScenarioError(f"{at}: {clip(path, 200)} includes itself (via {loop}); remove the add_directives "
                            f"that closes the loop")
    if len(chain) >= _MAX_INCLUDE_DEPTH:
        raise ScenarioError(f"{at}: add_directives nested more than {_MAX_INCLUDE_DEPTH} files deep; "
                            f"this is not a cell lfd reads")
    inner = include.get("model_namespace")
    prefix = f"{namespace}{inner}::" if isinstance(inner, str) and inner else namespace
    if included is not None:
        included.append(path)
        if len(included) > _MAX_INCLUDES:
            raise ScenarioError(f"{at}: more than {_MAX_INCLUDES} add_directives in all (counting a file each "
                                f"time it is included); this is not a cell lfd reads")
    return _walk(path, (*chain, path), prefix, included)


def _read_directives(path) -> _CellFile:
    included: list[Path] = []
    instances = _walk(Path(path), (Path(path),), included=included)  # bounded, no pipes, before Drake reads it
    try:
        directives = LoadModelDirectives(str(path))  # type: ignore[arg-type]  # pydrake's stub: it takes a str filename too
    except RuntimeError as err:
        raise ScenarioError(f"{path}: not a Drake model-directives file: {str(err).splitlines()[0]}") from err
    names = {d.add_model.name for d in directives.directives if d.add_model is not None}
    frames = {d.add_frame.name for d in directives.directives if d.add_frame is not None}
    needed = ["torso", "table", *(name for arm in ARMS for name in arm_instance_names(arm))]
    missing = [n for n in needed if n not in names] + [f"frame {f}" for f in CAMERA_FRAMES if f not in frames]
    if missing:
        raise ScenarioError(f"{path}: the cell's directives add no {', '.join(missing)} (lfd needs the model "
                            f"instances {', '.join(needed)} and the frames {', '.join(CAMERA_FRAMES)})")
    return _CellFile(directives=directives, instances=frozenset(instances | set(DRAKE_INSTANCES)),
                     included=tuple(included))


def check_directives(url: str) -> None:
    """Refuse a directives file that cannot be read or lacks one of the cell's parts."""
    _load(url)


def reserved_names(url: str = DEFAULT_DIRECTIVES) -> frozenset:
    """The names the cell of ``url`` takes: its model instances (``torso``, ``table``, the
    arms and grippers, whatever else its directives add, and Drake's own) and the frames
    its directives add (``camera_optical``, found by that name alone): no part or obstacle
    may be called so (each is a model instance, its body's frame named as it is)."""
    return _load(url).instances


def _owner(name: str, frame_owner: dict) -> str:
    """The model instance a scoped name (``left_arm::tool0``) or an added frame belongs to."""
    if "::" in name:
        return name.split("::")[0]
    return frame_owner.get(name, name)


def _kept(directives, keep: set) -> list:
    """The directives that touch only the model instances in ``keep`` (and the world)."""
    frame_owner: dict[str, str] = {}  # added frame -> its model instance
    kept = []
    for d in directives.directives:
        if d.add_model is not None:
            if d.add_model.name in keep:
                kept.append(d)
        elif d.add_frame is not None:
            owner = _owner(d.add_frame.X_PF.base_frame, frame_owner)
            frame_owner[d.add_frame.name] = owner
            if owner in keep:
                kept.append(d)
        elif d.add_weld is not None:
            ends = {_owner(d.add_weld.parent, frame_owner), _owner(d.add_weld.child, frame_owner)} - {"world"}
            if ends <= keep:
                kept.append(d)
        elif d.add_collision_filter_group is not None:
            members = {_owner(m, frame_owner) for m in d.add_collision_filter_group.members}
            if members <= keep:
                kept.append(d)
        else:
            kept.append(d)
    return kept


def _with_gripper(directives: list, gripper_model: str) -> list:
    """``directives`` with every arm's gripper (``add_model`` of ``<arm>_gripper``) loaded
    from ``gripper_model`` instead (new directives: the cached ones stay as they are)."""
    grippers = {arm_instance_names(arm)[1] for arm in ARMS}
    return [ModelDirective(add_model=AddModel(name=d.add_model.name, file=gripper_model))
            if d.add_model is not None and d.add_model.name in grippers else d for d in directives]


def _with_color_offset(directives: list, offset: tuple) -> list:
    """``directives`` with the colour camera's frame (``add_frame`` of ``color_optical``)
    placed at ``offset`` (m) in the depth camera's ``camera_optical``, turned as it is
    (new directives: the cached ones stay as they are)."""
    depth_frame, color_frame = CAMERA_FRAMES
    X_PF = Transform(base_frame=depth_frame, translation=np.asarray(offset, dtype=float))
    return [ModelDirective(add_frame=AddFrame(name=color_frame, X_PF=X_PF))
            if d.add_frame is not None and d.add_frame.name == color_frame else d for d in directives]


def add_cell(plant, directives_url: str = DEFAULT_DIRECTIVES, arms=ARMS, table: bool = True,
             torso: bool = True, *, parser=None, gripper_model: str | None = None,
             color_offset: tuple | None = None) -> CellInstances:
    """Add the cell of ``directives_url`` to ``plant`` (before ``Finalize``).

    Parameters
    ----------
    arms : iterable of str
        The arms to add, each with its gripper (they need the torso they stand on).
    table, torso : bool
        Whether to add the table and the torso.
    parser : pydrake Parser, optional
        The parser to use (a RobotDiagramBuilder's); by default a new one for ``plant``.
    gripper_model : str, optional
        A gripper's model file (:attr:`workcell.grippers.Gripper.model`) that both arms
        carry instead of the grippers the directives name.
    color_offset : tuple of 3 float, optional
        The colour camera's origin in the depth camera's optical frame (m): its frame
        ``color_optical`` placed there instead of where the directives put it (a camera
        profile's extrinsics, :attr:`workcell.camera_profiles.CameraProfile.color_offset_m`).

    Raises
    ------
    ScenarioError
        When the file cannot be read or lacks one of the cell's parts.
    """
    keep = {name for arm in arms for name in arm_instance_names(arm)}
    keep |= {name for name, wanted in (("torso", torso), ("table", table)) if wanted}
    parser = parser or Parser(plant)
    models.add_package(parser)
    try:
        kept = _kept(_load(directives_url).directives, keep)
        if gripper_model is not None:
            kept = _with_gripper(kept, gripper_model)
        if color_offset is not None:
            kept = _with_color_offset(kept, color_offset)
        ProcessModelDirectives(ModelDirectives(directives=kept), plant, parser)
    except RuntimeError as err:
        problem = str(err).splitlines()[0]
        hint = (" (a model's file is a package://lfd_models/... or file:///absolute/path URI)"
                if "URI" in problem else "")
        raise ScenarioError(f"{resolve(directives_url)}: Drake cannot build the cell from these directives: "
                            f"{problem}{hint}") from err
    instance = plant.GetModelInstanceByName
    return CellInstances(torso=instance("torso") if torso else None, table=instance("table") if table else None,
                         arms={arm: tuple(instance(n) for n in arm_instance_names(arm)) for arm in arms})
