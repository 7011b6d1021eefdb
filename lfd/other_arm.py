"""A subtask done by the other arm (ours, not the paper's): where the arm the demos used
cannot reach a grasp or a release without its links meeting a tool, on any of its
branches, the dual-arm cell's other arm may, from its own side of the tool.

The other arm has no demonstration of the subtask. It borrows the path of one of its
own learned subtasks (:func:`borrowed_model`): the one most like it (same relation to
the same place object, then the nearest pick part in size). Adaptation carries that
model's pick Gaussians to this subtask's part and its place Gaussians to where this
subtask's demos put the part (its demonstrated placement, not the borrowed one's), so
the part ends where the demos show it, approached as the other arm approaches its own
parts. The result is adapted, planned and verified like every other subtask.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lfd.learning import LearnedModel, SubtaskModel
from workcell.assembly import ARMS

__all__ = ["other_arm", "borrowed_model"]


def other_arm(arm: str) -> str:
    """The arm of the two that is not ``arm``."""
    (other,) = (a for a in ARMS if a != arm)
    return other


def borrowed_model(model: LearnedModel, key: str, arm: str) -> SubtaskModel | None:
    """Subtask ``key``'s model for ``arm`` (not the arm its demos used): the learned model
    of ``arm``'s subtask most like it, with ``key``'s name and demonstrated placement;
    None when ``arm`` has no learned subtask, or none with the same place object.

    Most like it: the same relation (``on`` or ``beside``) first, then the pick part
    whose size (l, w, h) differs least from ``key``'s."""
    subtask = model.task.subtask(key)
    own_part = model[key].pick_object
    assert own_part is not None  # a learned model has its objects
    candidates = [s for s in model.task.subtasks if s.arm == arm and s.place == subtask.place]
    if not candidates:
        return None

    def unlike(s) -> tuple:
        part = model[s.key].pick_object
        assert part is not None
        return s.relation != subtask.relation, float(np.abs(np.subtract(part.size, own_part.size)).sum())

    template = model[min(candidates, key=unlike).key]
    assert template.pick_object is not None and template.place_object is not None
    # Adaptation carries the grasp and the release up and down by the change of the pick
    # and the place object's centre. The borrowed objects' centres are moved so that the
    # grasp keeps its height over this part's top face, and the release sets this part
    # down at its own demonstrated height on the place object.
    x, y, z = template.pick_object.position
    lower = 0.5 * (template.pick_object.size[2] - own_part.size[2])
    pick_object = replace(template.pick_object, position=(x, y, z + lower), size=own_part.size,
                          yaw_symmetry=own_part.yaw_symmetry)
    placement = model[key].placement
    higher = (placement[2] - template.placement[2] if placement and template.placement else 0.0) - lower
    x, y, z = template.place_object.position
    place_object = replace(template.place_object, position=(x, y, z - higher))
    return replace(template, key=key, placement=placement, pick_object=pick_object, place_object=place_object,
                   diagnostics={})
