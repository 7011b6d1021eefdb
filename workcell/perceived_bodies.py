"""Which simulator body each perceived part is.

Perception names every object it finds by the catalogue part it takes it for
(:mod:`lfd.identification`), from the pictures alone. Of identical parts (the same size
and colour: the gripper's two side parts, or any product with two copies of one part) it
may take either for the other, and the robot then carries the body it saw where the part
it took it for belongs. The simulator knows where its bodies really are: each perceived
part is the body whose starting pose is nearest where it was perceived, so that
execution fastens, measures and records that body at the goal of the part it was
perceived as (:func:`workcell.station.build_station`'s ``bodies``).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from workcell.errors import UserError
from workcell.scenario import Scenario
from workcell.station import part_start_pose

__all__ = ["bodies_perceived", "BodyMatchError", "BODY_MATCH_TOLERANCE_M"]

# A part is perceived within a few millimetres of where it lies (a partly hidden one
# within about a centimetre); identical parts lie at least their own size apart.
BODY_MATCH_TOLERANCE_M = 0.03


class BodyMatchError(UserError):
    """A perceived part that is no one body of the simulator's (none near, or one that
    another perceived part is too)."""


def bodies_perceived(scenario: Scenario, positions: Mapping[str, npt.NDArray[np.float64]]) -> dict[str, str]:
    """Perceived part -> the body of ``scenario``'s simulator it was perceived as: the
    body whose centre starts nearest the part's perceived centre.

    Parameters
    ----------
    scenario : workcell.scenario.Scenario
        The simulated scene (its parts' starting poses are the truth).
    positions : dict of part name -> array, shape (3,)
        Where perception put each part's centre (m, world frame).

    Raises
    ------
    BodyMatchError
        When a perceived part lies farther than :data:`BODY_MATCH_TOLERANCE_M` from every
        body, or two perceived parts are nearest one body.
    """
    centres = {body: part_start_pose(scenario, body).translation() for body in scenario.parts}
    if not centres:
        return {}
    bodies: dict[str, str] = {}
    for part, position in positions.items():
        distance, body = min((float(np.linalg.norm(np.asarray(position, float) - centre)), body)
                             for body, centre in centres.items())
        if distance > BODY_MATCH_TOLERANCE_M:
            raise BodyMatchError(
                f"the part perceived as {part} lies {100 * distance:.1f} cm from the nearest part in the simulator "
                f"({body}; within {100 * BODY_MATCH_TOLERANCE_M:g} cm a perceived part is booked as the body it was "
                f"seen as): take the picture again (lfd perceive --png shows what the camera found)")
        twice = next((other for other, seen in bodies.items() if seen == body), None)
        if twice is not None:
            raise BodyMatchError(
                f"the parts perceived as {twice} and {part} are both nearest the body {body} in the simulator: one "
                f"part seen twice, or two seen where one lies; take the picture again (lfd perceive --png shows "
                f"what the camera found)")
        bodies[part] = body
    return bodies
