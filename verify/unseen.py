"""What a tool hides from the camera.

The head camera sees a tool's top and the sides facing it. Behind the tool, below the
rays that pass over its top edges, lies space the camera cannot see: another tool may
stand there unseen (a 22 cm tool a hand's width behind a 33 cm one shows the camera
nothing), and a motion verified clear of what perception reported could still strike
it. The checker measures the moving arm against that space apart from everything it
keeps clear of (:class:`verify.collision.CellChecker`): what a motion enters is the
verdict's ``hidden_space``, which the collaborator, who sees the cell, must confirm
clear before the plan runs.

For a box seen from a point above it, the box and all it hides down to the table are
one convex solid: the points ``C + s (b - C)`` with ``b`` in the box, ``s >= 1`` (on the
ray from the camera ``C`` through the box, beyond it), above the table. A convex
combination of two such points is again one (``s`` and ``b`` combine with positive
weights), so the solid is the hull of the box's corners and of its top corners projected
from the camera onto the table (:func:`hidden_volume`).

What a part hides is not counted: parts are placed against each other by design, in
one another's shadows (a side part beside the base's far side), and a part is at most a
few centimetres high, so what it can hide is lower still.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from workcell.objects import PlacedBox, footprint_corners

__all__ = ["hidden_volume", "hidden_body_name", "hiding_obstacle", "MAX_SHADOW_M"]

# m: the farthest a hidden volume reaches beyond its tool. A tool almost as high as the
# camera would hide a region kilometres long; the cell's table is 1.5 m across.
MAX_SHADOW_M = 2.0
_HIDDEN_PREFIX = "hidden_by_"


def hidden_body_name(obstacle: str) -> str:
    """The checker's name of what ``obstacle`` hides from the camera."""
    return _HIDDEN_PREFIX + obstacle


def hiding_obstacle(body: str) -> str | None:
    """The obstacle whose hidden volume ``body`` (a checker body's name) is, else None."""
    return body[len(_HIDDEN_PREFIX):] if body.startswith(_HIDDEN_PREFIX) else None


def hidden_volume(obj: PlacedBox, camera_xyz) -> NDArray[np.float64]:
    """The corners of the solid that ``obj`` (a box on the table) and what it hides from
    a camera at ``camera_xyz`` (world, m) fill, shape (12, 3), world frame: the box's
    eight corners and its top corners projected from the camera onto the plane of its
    bottom face. Their convex hull is the solid (see the module docstring)."""
    position, size = np.asarray(obj.position, dtype=float), np.asarray(obj.size, dtype=float)
    camera = np.asarray(camera_xyz, dtype=float)
    bottom_z, top_z = position[2] - size[2] / 2, position[2] + size[2] / 2
    xy = footprint_corners(position[:2], float(np.degrees(obj.yaw)), size)
    bottom = np.column_stack([xy, np.full(4, bottom_z)])
    top = np.column_stack([xy, np.full(4, top_z)])
    rise = camera[2] - top_z
    reach = (camera[2] - bottom_z) / rise if rise > 0 else np.inf
    # The projection's scale along each ray, capped at MAX_SHADOW_M beyond the box.
    along = np.linalg.norm(top - camera, axis=1)
    scale = np.minimum(reach, 1.0 + MAX_SHADOW_M / along)
    projected = camera + (top - camera) * scale[:, None]
    projected[:, 2] = np.maximum(projected[:, 2], bottom_z)
    return np.vstack([bottom, top, projected])
