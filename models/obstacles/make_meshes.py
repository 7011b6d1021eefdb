"""Write the mesh obstacles (OBJ, metres) with trimesh.creation.

    python models/obstacles/make_meshes.py

``drill.obj``: a cordless drill standing on its battery, 0.20 m long, 0.06 m wide and
0.16 m tall: the motor housing on top runs the whole length, so that seen from above the
drill is its bounding box; under it the grip and the battery, one column 0.07 m long. It
is its side profile (a T) extruded across its width: one closed body. No face but the
housing's top looks up: a ledge at the column's foot, seen from the head camera under
the housing, would be found as an object of its own. Centred on its bounding box, as a
mesh obstacle's frame is.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
import trimesh
from shapely.geometry import Polygon

HERE = Path(__file__).resolve().parent
DRILL_WIDTH = 0.06  # m, across (y)
# The side profile (x along the drill, z up), counter-clockwise from the column's bottom
# corner at the back: grip and battery 0.07 x 0.10 m, housing 0.20 x 0.06 m.
DRILL_PROFILE = [(0.03, 0.0), (0.10, 0.0), (0.10, 0.10), (0.20, 0.10), (0.20, 0.16), (0.0, 0.16), (0.0, 0.10),
                 (0.03, 0.10)]


def _triangles(corners: np.ndarray) -> np.ndarray:
    """A triangulation of the simple polygon ``corners`` (shape (n, 2)) on its own corners,
    shape (n - 2, 3): shapely's constrained Delaunay (trimesh's needs an extra package)."""
    index = {tuple(c): i for i, c in enumerate(corners.tolist())}
    pieces = shapely.constrained_delaunay_triangles(Polygon(corners)).geoms
    return np.array([[index[tuple(c)] for c in np.asarray(t.exterior.coords)[:3].tolist()] for t in pieces])


def drill() -> trimesh.Trimesh:
    corners = np.array(DRILL_PROFILE)
    mesh = trimesh.creation.extrude_triangulation(corners, _triangles(corners), DRILL_WIDTH)
    mesh.fix_normals()
    # The profile's plane (x, z) upright: a quarter turn about x takes the extrusion's z to -y.
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


if __name__ == "__main__":
    drill().export(HERE / "drill.obj")
