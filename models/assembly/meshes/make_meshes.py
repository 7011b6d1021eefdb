"""Write the catalogue's mesh parts (OBJ, metres) with trimesh.creation.

    python models/assembly/meshes/make_meshes.py

``cylinder.obj``: a round part, 0.07 m across and 0.05 m tall, standing on its flat end
(128 sides: its volume is 0.04 % under the round cylinder's).
``l_bracket.obj``: an L-shaped plate lying flat, 0.10 x 0.08 m, 0.03 m thick, arms 0.045 m
wide (a 40 mm suction cup fits on either arm with 2.5 mm to spare; on 35 mm arms it would
fit nowhere but in the inner corner), the notch at +x +y. Both are centred on their
bounding box, as the catalogue's part frames are.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
CYLINDER = {"radius": 0.035, "height": 0.05, "sections": 128}
L_BRACKET = {"length": 0.10, "width": 0.08, "thickness": 0.03, "arm": 0.045}


def cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(**CYLINDER)


def l_profile(length: float, width: float, arm: float) -> np.ndarray:
    """The L's six corners counter-clockwise from the outer corner, shape (6, 2): an arm
    of ``length`` along x and one of ``width`` along y, both ``arm`` wide."""
    return np.array([[0, 0], [length, 0], [length, arm], [arm, arm], [arm, width], [0, width]], float)


def l_bracket() -> trimesh.Trimesh:
    p = L_BRACKET
    corners = l_profile(p["length"], p["width"], p["arm"])
    # A fan from the outer corner, which sees every other corner of the L.
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    mesh = trimesh.creation.extrude_triangulation(corners, triangles, p["thickness"])
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def main() -> None:
    for name, mesh in (("cylinder", cylinder()), ("l_bracket", l_bracket())):
        assert mesh.is_watertight and mesh.volume > 0, name
        (HERE / f"{name}.obj").write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False,
                                                                           include_texture=False,
                                                                           header=f"{name}: written by make_meshes.py; metres"))


if __name__ == "__main__":
    main()
