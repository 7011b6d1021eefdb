"""What an obstacle is shaped as: the protocol every shape meets, and the catalogue of
shapes by the scenario key that gives one.

An obstacle entry of a scenario names its shape by one key: ``size`` (a box,
:mod:`.box`) or ``mesh`` (an OBJ or STL file, :mod:`.mesh`). A new shape is one module
with a ``parse`` function and a class that meets :class:`ObstacleShape`, and one entry in
:data:`SHAPES`.

Whatever its shape, lfd believes an obstacle to be its upright bounding box
(``size``): that is what perception measures of it (a :class:`~workcell.objects.SceneObject`),
what adaptation lifts over and what verification checks against, and it is
conservative. The shape itself is what the simulated world holds: what the camera sees
and what the arms may touch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from workcell._checks import ScenarioError
from workcell.obstacle_shapes import box, mesh
from workcell.obstacle_shapes.box import BoxShape
from workcell.obstacle_shapes.mesh import MeshShape
from workcell.obstacle_shapes.shape import ObstacleGeometry, ObstacleShape

__all__ = ["ObstacleShape", "ObstacleGeometry", "BoxShape", "MeshShape", "SHAPES", "parse_shape"]


# The scenario key -> the function that reads its value: (where, value, the scenario's
# folder) -> the shape.
SHAPES: dict[str, Callable[[str, Any, Path], ObstacleShape]] = {
    "size": box.parse,
    "mesh": mesh.parse,
}


def parse_shape(where: str, item: dict, folder: Path) -> ObstacleShape:
    """The shape of the obstacle entry ``item``: exactly one of the keys of :data:`SHAPES`.

    Parameters
    ----------
    where : str
        The entry's place in the scenario, to start each message.
    item : dict
        The entry (its keys checked already).
    folder : pathlib.Path
        The scenario's folder: a file the shape names is inside it.
    """
    given = [key for key in SHAPES if key in item]
    if len(given) != 1:
        raise ScenarioError(f"{where}: give either size (a box, [x, y, z] in metres) or mesh (an OBJ or STL "
                            f"file), {'not both' if given else 'one of them'}")
    key = given[0]
    return SHAPES[key](f"{where}.{key}", item[key], folder)
