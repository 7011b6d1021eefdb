"""The cell's standard gripper: one round 40 mm vacuum cup on a short tool body
(``models/suction_gripper``), 88 N at -0.7 bar."""

from __future__ import annotations

import math

from workcell.grippers.gripper import Cup, Gripper
from workcell.suction import CUP_RADIUS

__all__ = ["SUCTION_CUP"]

SUCTION_CUP = Gripper(
    name="suction_cup",
    model="package://lfd_models/suction_gripper/suction_gripper.urdf",
    cups=(Cup(0.0, 0.0, CUP_RADIUS),),
    holding_force=88.0,
    # The 40 mm cup and the 90 mm body (its collision cylinder) as a box 12 cm up to the flange.
    envelope=(0.09, 0.09, 0.12),
    round_body=True,
    # A round cup seals alike at any turn: quarter and half turns are tried.
    spins=(0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi),
    description="one round 40 mm vacuum cup",
)
