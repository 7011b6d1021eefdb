"""The protocol every obstacle shape meets, and the geometry it puts on a body."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from pydrake.geometry import Shape

__all__ = ["ObstacleShape", "ObstacleGeometry"]


@dataclass(frozen=True)
class ObstacleGeometry:
    """The geometry a shape puts on the obstacle's body, in the body's frame (the centre
    of its bounding box, z up).

    Attributes
    ----------
    visual : pydrake.geometry.Shape
        What the cameras see and meshcat draws.
    collision : pydrake.geometry.Shape
        What the arms, grippers and parts collide with.
    supports : array, shape (n, 3)
        Centres of the tiny spheres that give point contact a support polygon on its
        faces (n may be 0).
    """

    visual: Shape
    collision: Shape
    supports: np.ndarray


class ObstacleShape(Protocol):
    """An obstacle's shape: its bounding box, its geometry in the simulated world and the
    scenario keys that give it."""

    @property
    def size(self) -> tuple[float, ...]:
        """(length x, width y, height z) of the bounding box in the obstacle's frame, m."""
        ...

    def geometry(self, name: str, *, support_radius: float) -> ObstacleGeometry:
        """The visual and collision geometry of the obstacle called ``name``, with support
        spheres of ``support_radius`` (m) inside its faces where it has flat ones."""
        ...

    def entry(self) -> dict[str, Any]:
        """The scenario keys that give this shape (``{"size": [...]}``, ``{"mesh": ...}``):
        read back by :func:`parse_shape` as the same shape."""
        ...
