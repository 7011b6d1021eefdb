"""What lfd knows of a vacuum gripper: its model, its cups, what it holds and its envelope.

A gripper is a model file (URDF or SDFormat: a body ``gripper_body`` welded to the arm's
``tool0``, and a frame ``tcp`` at the centre of the cup face, z out of the cups) and the
facts the rest of lfd reads off a :class:`Gripper`:

- the simulator's seal rule (:mod:`workcell.suction`): every cup lies on the face it
  seals on, and all together hold ``holding_force``;
- the scenario's check that every part has a face the gripper seals on (:meth:`fits_on`);
- adaptation's clearance envelope around the gripper (``envelope``, a box, or the
  upright cylinder in it for a round body: ``round_body``; :mod:`lfd.clearance`);
- the planner's spins about the cup axis that carry a held part as before (``spins``,
  :mod:`verify.trajectory`): any turn for a round cup, half turns for two cups in a row.

A new gripper is a module in this package defining one :class:`Gripper` and an entry in
:data:`workcell.grippers.GRIPPERS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from workcell.suction import SuctionParams, disc_inside

__all__ = ["Cup", "Gripper"]


@dataclass(frozen=True)
class Cup:
    """One suction cup: its centre in the TCP frame's xy plane (m) and its radius (m)."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True, kw_only=True)
class Gripper:
    """A vacuum gripper of one or more cups in the plane of the TCP.

    Attributes
    ----------
    name : str
        Its catalogue name (the scenario's ``models.gripper``).
    model : str
        Its model file, a package://lfd_models/ URL.
    cups : tuple of Cup
        In the TCP frame, all in the cup-face plane z = 0.
    holding_force : float
        N; the pull that tears a held part off all cups together.
    envelope : tuple of 3 floats
        (length along the TCP's x, width along its y, height up to the flange), m: the
        box above the TCP that adaptation keeps clear of obstacles.
    round_body : bool
        The gripper's body lies in the cylinder of diameter ``envelope[0]`` about the cup
        axis inside that box: adaptation keeps the cylinder clear, not the box's corners.
    spins : tuple of float
        Turns about the cup axis (rad) that seal the same way: the planner tries them in
        turn when the wrist cannot follow a path (the first must be 0).
    description : str
        One line for a person.
    """

    name: str
    model: str
    cups: tuple[Cup, ...]
    holding_force: float
    envelope: tuple[float, float, float]
    round_body: bool = False
    spins: tuple[float, ...]
    description: str

    def suction_params(self, base: SuctionParams | None = None) -> SuctionParams:
        """The simulator's suction constants for this gripper: ``base``'s (default
        :class:`SuctionParams`) with these cups and this holding force."""
        return replace(base or SuctionParams(), max_force=self.holding_force,
                       cups=tuple((c.x, c.y, c.radius) for c in self.cups))

    def footprint(self, yaw: float = 0.0) -> npt.NDArray[np.float64]:
        """The cups turned by ``yaw`` (rad) about the TCP's z: array shape (n_cups, 3) of
        (x, y, radius)."""
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([(c * cup.x - s * cup.y, s * cup.x + c * cup.y, cup.radius) for cup in self.cups])

    def span(self) -> tuple[float, float]:
        """(length, width) of the rectangle that holds every cup, m."""
        cups = self.footprint()
        return (float(np.ptp(cups[:, 0]) + 2 * cups[:, 2].max()), float(np.ptp(cups[:, 1]) + 2 * cups[:, 2].max()))

    def fits_on(self, outline: npt.NDArray[np.float64], centre: npt.NDArray[np.float64], yaw: float = 0.0) -> bool:
        """Whether every cup, with the TCP at ``centre`` (array shape (2,)) turned by
        ``yaw``, lies inside the polygon ``outline`` (array shape (m, 2), same frame)."""
        return all(disc_inside(np.asarray(centre, float) + cup[:2], float(cup[2]), np.asarray(outline, float))
                   for cup in self.footprint(yaw))
