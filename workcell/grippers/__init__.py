"""The grippers lfd knows, by the name a scenario gives (``models.gripper``).

A new vacuum gripper is a module here that defines one :class:`Gripper` (its model file,
its cups, its holding force, its envelope, the spins that seal alike) and an entry in
:data:`GRIPPERS`.
"""

from __future__ import annotations

from workcell.grippers.double_cup import DOUBLE_CUP
from workcell.grippers.gripper import Cup, Gripper
from workcell.grippers.suction_cup import SUCTION_CUP

__all__ = ["Cup", "Gripper", "GRIPPERS", "DEFAULT_GRIPPER", "gripper_named", "SUCTION_CUP", "DOUBLE_CUP"]

GRIPPERS: dict[str, Gripper] = {g.name: g for g in (SUCTION_CUP, DOUBLE_CUP)}
DEFAULT_GRIPPER = SUCTION_CUP.name


def gripper_named(name: str) -> Gripper:
    """The catalogue's gripper of ``name``.

    Raises
    ------
    KeyError
        With the names there are, when there is none of ``name``.
    """
    try:
        return GRIPPERS[name]
    except KeyError:
        raise KeyError(f"no gripper {name!r}; lfd knows {', '.join(sorted(GRIPPERS))}") from None
