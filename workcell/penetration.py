"""Recorded joint paths against the cell's collision geometry: where the robot would pass
into itself, the torso, the table or the other arm.

A demo made by another tool (or for another cell) can hold a motion no real robot made:
an elbow 56 mm inside the torso. :func:`deepest_penetration` finds it on Drake's plant
and scene graph of the cell's directives (:func:`workcell.cell.add_cell`: torso, table,
both arms and grippers; no parts, which the cup touches by design), with the model's
collision filters (links joined by a joint, the pairs the directives filter), by
``ComputeSignedDistancePairwiseClosestPoints``.

The path is checked at :data:`CHECK_RATE_HZ` and at every suction switch, and wherever
the joints move more: consecutive checked configurations are at most :data:`STEP_M`
apart in the motion of any point of the robot (bounded by the joints' changes times
each joint's :data:`REACH_M`, both arms' summed for a pair between the arms), interpolating between
two samples when one step moves more. Signed distance changes no faster than that
motion, so a penetration of depth d is seen at least d - STEP_M / 2 deep: with
STEP_M = 20 mm every penetration deeper than the tolerance plus 10 mm is found.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
from pydrake.planning import RobotDiagram, RobotDiagramBuilder

from workcell.assembly import ARMS
from workcell.cell import add_cell

if TYPE_CHECKING:
    from pydrake.geometry import QueryObject

__all__ = ["Contact", "CellGeometry", "cell_geometry", "deepest_penetration", "checked_configurations",
           "CHECK_RATE_HZ", "STEP_M", "REACH_M", "PENETRATION_TOLERANCE_M"]

CHECK_RATE_HZ = 25.0
STEP_M = 0.02  # the most any robot point moves between two checked configurations
# m, per joint (shoulder pan ... wrist 3): farther than any point of the robot outboard of
# the joint (links, gripper, their collision radii) lies from its axis. The UR10's DH
# lengths: 0.612 + 0.5723 + 0.1157 + 0.0922 m, the gripper 0.1 m beyond tool0.
REACH_M = np.array([1.8, 1.8, 1.1, 0.4, 0.3, 0.15])
PENETRATION_TOLERANCE_M = 0.003  # what a recorded path may pass into geometry (the models' primitives are rounded)
_MEASURED_M = 0.05  # pairs nearer than this are measured (the clearance reported); farther ones are not


@dataclass(frozen=True)
class Contact:
    """The closest pair of one configuration, or of a whole path.

    Attributes
    ----------
    distance : float
        m; negative: the bodies overlap by that much (a penetration).
    body_a, body_b : str
        The bodies, in a user's words ("left_arm forearm_link", "torso", "table").
    row : int
        The sample at or just before the configuration.
    time : float
        s, the configuration's time (between two samples when interpolated).
    """

    distance: float
    body_a: str
    body_b: str
    row: int = 0
    time: float = 0.0


class CellGeometry:
    """The cell's plant and scene graph (torso, table, both arms and grippers) of one
    directives file, and its signed-distance query."""

    def __init__(self, directives_url: str):
        builder = RobotDiagramBuilder(0.0)
        cell = add_cell(builder.plant(), directives_url=directives_url)
        builder.plant().Finalize()
        self.diagram = cast(RobotDiagram, builder.Build())  # pydrake's stub: Build returns object
        self.plant, self.scene_graph = self.diagram.plant(), self.diagram.scene_graph()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph_context = self.scene_graph.GetMyContextFromRoot(self.context)
        self.positions = {arm: np.array([self.plant.get_joint(j).position_start()
                                         for j in self.plant.GetJointIndices(cell.arms[arm][0])
                                         if self.plant.get_joint(j).num_positions() == 1])
                          for arm in ARMS}
        inspector = self.scene_graph.model_inspector()
        self._names = {}
        for geometry in inspector.GetAllGeometryIds():
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
            instance = self.plant.GetModelInstanceName(body.model_instance())
            self._names[geometry] = instance if body.name() == instance else f"{instance} {body.name()}"

    def closest(self, q_left: np.ndarray, q_right: np.ndarray) -> Contact | None:
        """The closest pair of robot and cell bodies within :data:`_MEASURED_M` at these
        joint positions (shape (6,) each), or None."""
        q = np.zeros(self.plant.num_positions())
        q[self.positions["left"]], q[self.positions["right"]] = q_left, q_right
        self.plant.SetPositions(self.plant_context, q)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64[m, 1]] fits no array
        query = cast("QueryObject", self.scene_graph.get_query_output_port().Eval(self.scene_graph_context))
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(_MEASURED_M)
        if not pairs:
            return None
        nearest = min(pairs, key=lambda pair: pair.distance)
        return Contact(float(nearest.distance), self._names[nearest.id_A], self._names[nearest.id_B])


_GEOMETRIES: dict = {}


def cell_geometry(directives_url: str) -> CellGeometry:
    """The :class:`CellGeometry` of ``directives_url``, built once per process."""
    if directives_url not in _GEOMETRIES:
        _GEOMETRIES[directives_url] = CellGeometry(directives_url)
    return _GEOMETRIES[directives_url]


def checked_configurations(times: np.ndarray, joints: np.ndarray, switches: np.ndarray) -> list:
    """(row, fraction) of each configuration to check, in order: ``joints`` (n, 12, both
    arms) at :data:`CHECK_RATE_HZ`, at each row in ``switches`` and the one before it,
    the last row, and between them wherever the robot's travel since the last one
    reaches :data:`STEP_M` (``fraction`` in [0, 1) interpolates towards the next row)."""
    n = len(joints)
    travel = np.abs(np.diff(joints, axis=0)) @ np.tile(REACH_M, joints.shape[1] // 6)  # (n - 1,) bound on any point's motion
    covered = np.r_[0.0, np.cumsum(travel)]
    take = np.zeros(n, dtype=bool)
    interval = float(np.median(np.diff(times))) if n > 1 else 1.0
    take[::max(1, int(round(1.0 / (CHECK_RATE_HZ * interval))))] = True
    take[-1] = True
    switches = np.asarray(switches, dtype=int)
    take[switches] = True
    take[np.clip(switches - 1, 0, n - 1)] = True
    marks = np.arange(STEP_M, covered[-1], STEP_M)
    rows = np.clip(np.searchsorted(covered, marks, side="right") - 1, 0, max(n - 2, 0))
    fractions = np.where(travel[rows] > 0, (marks - covered[rows]) / np.maximum(travel[rows], 1e-300), 0.0) \
        if n > 1 else np.zeros(0)
    found = {(int(row), 0.0) for row in np.flatnonzero(take)}
    found |= {(int(row), float(min(fraction, 1.0 - 1e-12))) for row, fraction in zip(rows, fractions)}
    return sorted(found)


def deepest_penetration(times: np.ndarray, joints: dict, suction: dict, directives_url: str) -> tuple:
    """The deepest penetration along a recorded path, and its smallest clearance.

    Parameters
    ----------
    times : array, shape (n,)
    joints : dict of arm -> array, shape (n, 6)
    suction : dict of arm -> array of bool, shape (n,)
        Where it switches, the path is checked too.
    directives_url : str
        The cell's directives.

    Returns
    -------
    deepest : Contact or None
        The configuration whose closest pair overlaps most (distance < 0), or None.
    nearest : Contact or None
        The configuration whose closest pair is nearest (it may be ``deepest``); None
        when nothing comes within 5 cm.
    """
    geometry = cell_geometry(directives_url)
    both = np.hstack([joints[arm] for arm in ARMS])
    switches = np.unique(np.concatenate([np.flatnonzero(np.diff(np.asarray(suction[arm], dtype=int))) + 1
                                         for arm in ARMS]))
    nearest = None
    for row, fraction in checked_configurations(times, both, switches):
        q = both[row] if fraction == 0.0 else (1 - fraction) * both[row] + fraction * both[row + 1]
        contact = geometry.closest(q[:6], q[6:])
        if contact is not None and (nearest is None or contact.distance < nearest.distance):
            t = times[row] if fraction == 0.0 else (1 - fraction) * times[row] + fraction * times[row + 1]
            nearest = Contact(contact.distance, contact.body_a, contact.body_b, row, float(t))
    deepest = nearest if nearest is not None and nearest.distance < 0 else None
    return deepest, nearest
