"""Whether a camera placed in the cell sees its table: checked before perception runs on
a picture whose pose came from a file (a bag's ``/tf_static``, a calibration), so that a
wrong pose is named as such rather than as an empty table.

The table top (:class:`workcell.scenario.TableTop`) is sampled on a grid with its
corners; the camera sees the table when one of these points lies in front of it and
inside its image. A camera at or below the table top, or one looking away from the
table, is named so.
"""

from __future__ import annotations

import numpy as np

from workcell.camera import CameraModel
from workcell.scenario import TableTop

__all__ = ["table_view_problem", "TABLE_SAMPLES"]

TABLE_SAMPLES = 9  # points a side of the table top's grid, corners included


def table_view_problem(camera: CameraModel, *, width: int, height: int, table: TableTop) -> str | None:
    """Why ``camera`` (its image ``width`` x ``height`` pixels) does not see ``table``,
    or None when it does."""
    X_WC = np.asarray(camera.X_WC, dtype=float)
    position, view = X_WC[:3, 3], X_WC[:3, 2]
    if position[2] <= table.top_z:
        return (f"it puts the camera at z = {position[2]:.3f} m, at or below the table top (z = {table.top_z:.3f} m): "
                f"a camera sees the table from above")
    centre = np.array([*table.center_xy, table.top_z])
    if float(view @ (centre - position)) <= 0:
        return (f"it points the camera's view (z axis: {', '.join(f'{v:.2f}' for v in view)}) away from the table, "
                f"whose centre is behind it")
    s = np.linspace(-0.5, 0.5, TABLE_SAMPLES)
    gx, gy = np.meshgrid(s * table.size_xy[0] + table.center_xy[0], s * table.size_xy[1] + table.center_xy[1])
    points = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, table.top_z)], axis=1)
    p_C = (points - position) @ X_WC[:3, :3]
    ahead = p_C[:, 2] > 0
    u = camera.fx * p_C[ahead, 0] / p_C[ahead, 2] + camera.cx
    v = camera.fy * p_C[ahead, 1] / p_C[ahead, 2] + camera.cy
    if not np.any((u >= 0) & (u < width) & (v >= 0) & (v < height)):
        return "no point of the table top (its corners and a grid between them) falls in the camera's image"
    return None
