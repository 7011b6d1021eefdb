"""A mesh obstacle: ``mesh:`` an OBJ or STL file, checked as a part's mesh is.

The file is named as the catalogue names a part's mesh: a package://lfd_models/ URL or a
name inside the scenario's folder. It is checked by :func:`workcell.meshes.load_part_mesh`
(a regular file, bounded, one closed outward-facing body in metres, 5 mm to 1 m a side)
and recentred on its bounding box, which is the obstacle's frame. In the simulated world
it is drawn (and seen by the cameras) as itself and collides as its convex hull, as a
mesh part does.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import Convex, InMemoryMesh, Mesh

from workcell.meshes import load_part_mesh, named_mesh_file, render_obj
from workcell.obstacle_shapes.shape import ObstacleGeometry

__all__ = ["MeshShape", "parse"]

_MESH_FILE = "obstacle's mesh (an OBJ or STL file)"


@dataclass(frozen=True)
class MeshShape:
    """An obstacle given by a checked mesh file.

    Attributes
    ----------
    reference : str
        The file as the scenario names it (what :meth:`entry` writes back).
    path : pathlib.Path
        The file.
    size : tuple of 3 floats
        The mesh's bounding box (x, y, z), m.
    hull : array, shape (n, 3)
        Vertices of its convex hull in the obstacle's frame (its collision shape).
    """

    reference: str
    path: Path
    size: tuple[float, ...]
    hull: np.ndarray = field(compare=False, repr=False)

    def geometry(self, name: str, *, support_radius: float) -> ObstacleGeometry:
        del support_radius  # welded to the world, its hull alone touches what comes near
        visual = InMemoryMesh()
        visual.mesh_file = MemoryFile(render_obj(self.path), ".obj", f"{name}.obj")
        return ObstacleGeometry(visual=Mesh(visual), collision=Convex(np.asarray(self.hull, float).T, name),  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
                                supports=np.zeros((0, 3)))

    def entry(self) -> dict[str, Any]:
        return {"mesh": self.reference}


def parse(where: str, value: Any, folder: Path) -> MeshShape:
    """The mesh obstacle that ``value`` names (see the module docstring), checked and
    measured; a :class:`~workcell._checks.ScenarioError` names the problem and the fix."""
    path = named_mesh_file(where, value, folder, what=_MESH_FILE, named_in="scenario",
                           missing="name an OBJ or STL file inside the scenario's folder or a package://lfd_models/ URL")
    stat = path.stat()
    size, hull = _measured(str(path), stat.st_mtime_ns, stat.st_size, where)
    return MeshShape(reference=value, path=path, size=size, hull=hull)


@functools.lru_cache(maxsize=64)
def _measured(path: str, mtime_ns: int, size: int, where: str) -> tuple[tuple[float, ...], np.ndarray]:
    """(bounding box, hull vertices shape (n, 3)) of the checked mesh, kept while the file
    stays the same (every scene of an evaluation reads its scenario)."""
    del mtime_ns, size  # the cache key: a changed file is measured anew
    mesh = load_part_mesh(path, where, thing="obstacle")
    x, y, z = (float(v) for v in mesh.extents)
    hull = np.array(mesh.convex_hull.vertices, float)
    hull.setflags(write=False)  # shared by every scenario that names the file
    return (x, y, z), hull
