"""Two 20 mm vacuum cups side by side, 28 mm apart along the TCP's x, on a bar under
the same tool body (``models/double_cup_gripper``): a part held on two cups does not
turn about the cup axis, and each cup needs only a narrow strip of face. Each cup holds
22 N at -0.7 bar (pi x 10 mm^2 x 70 kPa), 44 N together."""

from __future__ import annotations

import math

from workcell.grippers.gripper import Cup, Gripper

__all__ = ["DOUBLE_CUP"]

DOUBLE_CUP = Gripper(
    name="double_cup",
    model="package://lfd_models/double_cup_gripper/double_cup_gripper.urdf",
    cups=(Cup(-0.014, 0.0, 0.010), Cup(0.014, 0.0, 0.010)),
    holding_force=44.0,
    # The bar (60 x 24 mm) lies inside the 90 mm tool body's circle: the same box as the
    # single cup's, 12 cm up to the flange.
    envelope=(0.09, 0.09, 0.12),
    round_body=True,
    # Two cups in a row seal alike only turned by a half turn.
    spins=(0.0, math.pi, -math.pi),
    description="two 20 mm vacuum cups 28 mm apart",
)
