"""A box obstacle: ``size: [x, y, z]`` in metres, each side 5 mm to 1.5 m."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Box

from workcell._checks import bounded, vector
from workcell.assembly import MIN_PART_SIDE
from workcell.obstacle_shapes.shape import ObstacleGeometry

__all__ = ["BoxShape", "parse", "MAX_SIDE"]

MAX_SIDE = 1.5  # m: longer than the table (1.4 m); the table check does the rest


@dataclass(frozen=True)
class BoxShape:
    """A box of ``size`` (length x, width y, height z; m): its own bounding box."""

    size: tuple[float, ...]

    def geometry(self, name: str, *, support_radius: float) -> ObstacleGeometry:
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return ObstacleGeometry(visual=Box(*self.size), collision=Box(*self.size),
                                supports=corners * (np.asarray(self.size) / 2 - support_radius))

    def entry(self) -> dict[str, Any]:
        return {"size": list(self.size)}


def parse(where: str, value: Any, folder: Path) -> BoxShape:
    """A box of three finite sides, each :data:`~workcell.assembly.MIN_PART_SIDE` to
    :data:`MAX_SIDE` (m); ``folder`` is unused (a box names no file)."""
    del folder
    vector(where, value, 3)  # three finite numbers
    return BoxShape(tuple(bounded(f"{where}[{k}]", v, low=MIN_PART_SIDE, high=MAX_SIDE, unit="m",
                                  what=" for an obstacle's side on this table (sizes are in metres)")
                          for k, v in enumerate(value)))
