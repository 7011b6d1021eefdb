"""A subtask done in two motions (ours, not the paper's): the part set down on a clear
spot of the table and picked up again there, so that the arm can change branch, or the
other arm take over, between the grasp and the release (the spots:
:func:`verify.set_down.set_down_spots`).

Both motions come from the learned model of the subtask (or the one the other arm
borrows, :func:`lfd.other_arm.borrowed_model`) and are adapted like every other:

- setting it down (:func:`set_down_model`, :func:`set_down_support`): the model's place
  Gaussians carried to the spot. The spot is given as the placement in the place
  object's frame, so that the release composes the grasp of now with it as it composes
  the demonstrated placement; the place object is lowered by its support's height over
  the table, so that the part is let go at the demos' height over its support, now the
  table;
- picking it up again: the model as it is, its pick Gaussians carried to the part where
  it was set down.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from lfd.learning import SubtaskModel
from workcell.objects import symmetric_yaw_difference

__all__ = ["SET_DOWN_SUFFIX", "set_down_key", "subtask_of", "set_down_model", "set_down_support", "set_down_part"]

SET_DOWN_SUFFIX = "_set_down"


def set_down_key(key: str) -> str:
    """The key of the motion that sets subtask ``key``'s part down for a regrasp."""
    return key + SET_DOWN_SUFFIX


def subtask_of(key: str) -> str:
    """The subtask a motion ``key`` belongs to: its own, or the one it sets the part down for."""
    return key.removesuffix(SET_DOWN_SUFFIX)


def set_down_model(model: SubtaskModel, *, place_now, spot_xy, part_yaw: float, table_z: float,
                   part_height: float) -> SubtaskModel:
    """``model`` with its placement replaced by the spot's: the part's centre at
    ``spot_xy`` (2,), world m, turned ``part_yaw`` (rad), resting on the table (top at
    ``table_z``), as a placement in the frame of the place object ``place_now`` (as
    adaptation turns the demos' place object to it: the smallest turn)."""
    demo_place = model.place_object
    assert demo_place is not None  # a learned model has its objects
    place_yaw = demo_place.yaw + symmetric_yaw_difference(place_now.yaw, demo_place.yaw, demo_place.size,
                                                          demo_place.yaw_symmetry)
    c, s = math.cos(place_yaw), math.sin(place_yaw)
    d = np.asarray(spot_xy, float) - np.asarray(place_now.position[:2], float)
    x, y = c * d[0] + s * d[1], -s * d[0] + c * d[1]
    z = table_z + part_height / 2 - float(place_now.position[2])
    yaw = math.remainder(part_yaw - place_yaw, 2 * math.pi)
    return replace(model, placement=(float(x), float(y), float(z), float(yaw)))


def set_down_support(place_now, relation: str, table_z: float):
    """The place object as the set-down motion is adapted to: ``place_now`` lowered by
    the height of what the demos' part stood on (its top for ``on``; the table for
    ``beside``: not at all) over the table's top ``table_z``."""
    support_top = float(place_now.position[2]) + float(place_now.size[2]) / 2 if relation == "on" else table_z
    x, y, z = (float(v) for v in place_now.position)
    return _moved(place_now, (x, y, z - (support_top - table_z)))


def set_down_part(part, spot_xy, table_z: float):
    """``part`` (a perceived object, or a SceneObject) as it lies once set down on the
    table (top at ``table_z``) at ``spot_xy`` (2,), its yaw kept."""
    return _moved(part, (float(spot_xy[0]), float(spot_xy[1]), table_z + float(part.size[2]) / 2))


def _moved(obj, position: tuple[float, float, float]):
    """``obj`` at ``position``, in the kind of position it has (a tuple, or an array)."""
    return replace(obj, position=position if isinstance(obj.position, tuple) else np.array(position))
