"""Whether the gripper's cups seal on the part at the planned grasp: the simulator's own
seal rule (:mod:`workcell.suction`) applied to the believed scene before anything moves.

A plan whose cups would land off the part's face (one of two cups over the edge of a
narrow part, the whole cup over a mesh part's notch) or a few millimetres above it
would pick nothing up; verification refuses it, naming the gripper and the part.
"""

from __future__ import annotations

from pydrake.math import RigidTransform

from verify.verification import Violation
from workcell.grippers import Gripper
from workcell.suction import HeldPart, seal_on

__all__ = ["seal_at_grasp"]


def seal_at_grasp(X_TP: RigidTransform, spec, size, gripper: Gripper, *, time_s: float,
                  part: str) -> Violation | None:
    """The violation of a grasp at which ``gripper``'s cups do not seal on the part, or
    None when they do.

    Parameters
    ----------
    X_TP : RigidTransform
        The part in the TCP frame at the grasp (as the plan believes it).
    spec : workcell.assembly.PartSpec
        The part's catalogue entry: a box seals on any face under every cup's centre, a
        mesh part on one of its grasp faces with every cup's disc on it.
    size : tuple of 3 floats
        The box the plan believes the part is (m; perception's measure of a box).
    time_s : float
        When the grasp is, from the subtask's start.
    part : str
        Its name, for the message.
    """
    params = gripper.suction_params()
    faces = HeldPart.of(spec, body_index=0).faces  # None for a box
    if seal_on(X_TP.inverse(), size=size, faces=faces, params=params) is not None:
        return None
    return Violation(kind="no seal", time_s=time_s,
                     message=f"the {gripper.name} gripper's cups would not seal on {part} at the grasp (each cup "
                             f"over its face, within {1000 * params.attach_distance:.0f} mm and "
                             f"{params.max_tilt_deg:.0f} deg of it)")
