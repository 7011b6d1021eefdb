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
"""

from __future__ import annotations

from dataclasses import dataclass

import models
from models import resolve
from workcell._checks import ScenarioError, existing_file
from workcell.assembly import ARMS
from workcell.yaml_files import FileCache, read_yaml

__all__ = ["DEFAULT_DIRECTIVES", "CellInstances", "add_cell", "arm_instance_names", "check_directives"]

DEFAULT_DIRECTIVES = "package://lfd_models/cell/dual_ur10.dmd.yaml"
CAMERA_FRAMES = ("camera_optical", "color_optical")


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


_DIRECTIVES = FileCache()


def _load(url: str):
    """The directives of ``url`` (a package:// URL or a file path), checked for our
    instances; read again only when the file has changed."""
    return _DIRECTIVES.get(existing_file("models.directives", url), _read_directives)


def _read_directives(path):
    from pydrake.multibody.parsing import LoadModelDirectives

    read_yaml(path, "model-directives file", drake_tags=True)  # bounded, UTF-8, valid YAML, before Drake reads it
    try:
        directives = LoadModelDirectives(str(path))
    except RuntimeError as err:
        raise ScenarioError(f"{path}: not a Drake model-directives file: {str(err).splitlines()[0]}") from err
    names = {d.add_model.name for d in directives.directives if d.add_model is not None}
    frames = {d.add_frame.name for d in directives.directives if d.add_frame is not None}
    needed = ["torso", "table", *(name for arm in ARMS for name in arm_instance_names(arm))]
    missing = [n for n in needed if n not in names] + [f"frame {f}" for f in CAMERA_FRAMES if f not in frames]
    if missing:
        raise ScenarioError(f"{path}: the cell's directives add no {', '.join(missing)} (lfd needs the model "
                            f"instances {', '.join(needed)} and the frames {', '.join(CAMERA_FRAMES)})")
    return directives


def check_directives(url: str) -> None:
    """Refuse a directives file that cannot be read or lacks one of the cell's parts."""
    _load(url)


def _owner(name: str, frame_owner: dict) -> str:
    """The model instance a scoped name (``left_arm::tool0``) or an added frame belongs to."""
    if "::" in name:
        return name.split("::")[0]
    return frame_owner.get(name, name)


def _kept(directives, keep: set) -> list:
    """The directives that touch only the model instances in ``keep`` (and the world)."""
    frame_owner = {}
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


def add_cell(plant, directives_url: str = DEFAULT_DIRECTIVES, arms=ARMS, table: bool = True,
             torso: bool = True, parser=None) -> CellInstances:
    """Add the cell of ``directives_url`` to ``plant`` (before ``Finalize``).

    Parameters
    ----------
    arms : iterable of str
        The arms to add, each with its gripper (they need the torso they stand on).
    table, torso : bool
        Whether to add the table and the torso.
    parser : pydrake Parser, optional
        The parser to use (a RobotDiagramBuilder's); by default a new one for ``plant``.

    Raises
    ------
    ScenarioError
        When the file cannot be read or lacks one of the cell's parts.
    """
    from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives

    keep = {name for arm in arms for name in arm_instance_names(arm)}
    keep |= {name for name, wanted in (("torso", torso), ("table", table)) if wanted}
    parser = parser or Parser(plant)
    models.add_package(parser)
    try:
        ProcessModelDirectives(ModelDirectives(directives=_kept(_load(directives_url), keep)), plant, parser)
    except RuntimeError as err:
        problem = str(err).splitlines()[0]
        hint = (" (a model's file is a package://lfd_models/... or file:///absolute/path URI)"
                if "URI" in problem else "")
        raise ScenarioError(f"{resolve(directives_url)}: Drake cannot build the cell from these directives: "
                            f"{problem}{hint}") from err
    instance = plant.GetModelInstanceByName
    return CellInstances(torso=instance("torso") if torso else None, table=instance("table") if table else None,
                         arms={arm: tuple(instance(n) for n in arm_instance_names(arm)) for arm in arms})
