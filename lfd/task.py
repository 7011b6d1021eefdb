"""The learned task (high-level learning): the ordered subtasks the demos agree on.

Every demo is segmented (:mod:`lfd.segmentation`) and its objects labelled
(:mod:`lfd.labeling`); a demo's sequence is its list of (arm, pick object, place object).
The learned task is the sequence most demos share; demos whose sequence differs, or that
cannot be segmented or labelled, are reported with the reason and left out, never merged.
The task also records the dependencies the demos show: a subtask whose place object is
the part an earlier subtask placed must come after it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from lfd.labeling import LabelingError, label_objects
from lfd.segmentation import SegmentationError, SegmentationParameters, segment
from workcell.assembly import ARMS
from workcell.errors import UserError

__all__ = ["TaskSubtask", "DemoSegments", "Task", "TaskError", "learn_task"]


class TaskError(UserError):
    """No task can be learned from the demos; the message says why."""


@dataclass(frozen=True)
class TaskSubtask:
    """One subtask of the learned task.

    Attributes
    ----------
    key : str
        ``left_1``: the arm and its subtask number, as in the demos.
    pick, place : str
        Object names; ``pick_id``/``place_id`` are their IDs in this subtask.
    relation : str
        ``"on"`` or ``"beside"`` (how the pick object ends up at the place object).
    depends_on : tuple of str
        Keys of the subtasks that must be done first (they place this one's place object).
    """

    key: str
    arm: str
    index: int
    pick: str
    place: str
    relation: str
    depends_on: tuple = ()

    @property
    def pick_id(self) -> str:
        return f"{self.arm}_pick_{self.index}"

    @property
    def place_id(self) -> str:
        return f"{self.arm}_place_{self.index}"

    def to_dict(self) -> dict:
        return {"key": self.key, "arm": self.arm, "index": self.index, "pick": self.pick,
                "pick_id": self.pick_id, "place": self.place, "place_id": self.place_id,
                "relation": self.relation, "depends_on": list(self.depends_on)}


@dataclass
class DemoSegments:
    """One demo's segmentation and labels."""

    demo_id: int
    teacher: str
    times: np.ndarray  # shape (n_samples,)
    tcp: dict  # arm -> array, shape (n_samples, 7)
    labels: list  # SubtaskLabels in the demo's order
    notes: list

    @property
    def signature(self) -> tuple:
        return tuple((label.subtask.key, label.pick, label.place) for label in self.labels)

    def to_dict(self) -> dict:
        return {"demo_id": self.demo_id, "teacher": self.teacher, "notes": list(self.notes),
                "subtasks": [dict(label.subtask.to_dict(self.times), pick=label.pick,
                                  place=label.place, relation=label.relation)
                             for label in self.labels]}


@dataclass
class Task:
    """The learned task.

    Attributes
    ----------
    subtasks : list of TaskSubtask
        In the demonstrated order.
    demos : list of DemoSegments
        The demos that agree with it.
    disagreeing : dict of demo id -> str
        Demos left out, and why.
    """

    subtasks: list
    demos: list
    disagreeing: dict = field(default_factory=dict)

    @property
    def order(self) -> list[str]:
        return [s.key for s in self.subtasks]

    def subtask(self, key: str) -> TaskSubtask:
        for s in self.subtasks:
            if s.key == key:
                return s
        raise KeyError(key)

    def object_ids(self) -> dict:
        """Object name -> IDs, from the learned subtasks."""
        ids: dict = {}
        for s in self.subtasks:
            ids.setdefault(s.pick, []).append(s.pick_id)
            ids.setdefault(s.place, []).append(s.place_id)
        return ids

    def signature(self) -> list:
        """What identifies the task for stored sequences: (key, pick, place) by key."""
        return sorted([s.key, s.pick, s.place] for s in self.subtasks)

    @staticmethod
    def from_dict(data: dict) -> "Task":
        """The task as stored (subtasks and who was left out; no per-demo segmentation)."""
        subtasks = [TaskSubtask(key=s["key"], arm=s["arm"], index=int(s["index"]), pick=s["pick"],
                                place=s["place"], relation=s["relation"], depends_on=tuple(s["depends_on"]))
                    for s in data["subtasks"]]
        return Task(subtasks=subtasks, demos=[], disagreeing={int(k): v for k, v in data["disagreeing"].items()})

    def to_dict(self) -> dict:
        return {"subtasks": [s.to_dict() for s in self.subtasks],
                "object_ids": self.object_ids(),
                "demos": [d.to_dict() for d in self.demos],
                "disagreeing": {str(k): v for k, v in self.disagreeing.items()}}


def _segments(demo_id: int, demo, parameters) -> DemoSegments:
    where = f"demo {demo_id} ({demo.teacher})"
    segmentation = segment(demo, parameters, name=where)
    labels = label_objects(demo, segmentation, name=where)
    return DemoSegments(demo_id=demo_id, teacher=demo.teacher, times=demo.times,
                        tcp={arm: demo.tcp(arm) for arm in ARMS}, labels=labels,
                        notes=segmentation.notes)


def _describe(signature: tuple) -> str:
    return ", ".join(f"{key}: {pick} -> {place}" for key, pick, place in signature)


def learn_task(demos: dict, parameters: SegmentationParameters | None = None) -> Task:
    """The task the demos agree on.

    Parameters
    ----------
    demos : dict of int -> Demo
        Demos by id.

    Raises
    ------
    TaskError
        No demos, or none that can be segmented and labelled.
    """
    if not demos:
        raise TaskError("no demos: record some with `lfd demo record` or import them with `lfd demo import`")
    segmented, disagreeing = [], {}
    for demo_id, demo in demos.items():
        try:
            segmented.append(_segments(demo_id, demo, parameters))
        except (SegmentationError, LabelingError) as err:
            disagreeing[demo_id] = str(err)
    if not segmented:
        reasons = "; ".join(disagreeing.values())
        raise TaskError(f"none of the {len(demos)} demos can be segmented and labelled: {reasons}")
    counts = Counter(d.signature for d in segmented)
    # The most common sequence; on a tie the one of the earliest demo.
    best = max(counts, key=lambda s: (counts[s], -min(d.demo_id for d in segmented if d.signature == s)))
    agreeing = [d for d in segmented if d.signature == best]
    for d in segmented:
        if d.signature != best:
            disagreeing[d.demo_id] = (f"its sequence ({_describe(d.signature)}) differs from the one "
                                      f"{len(agreeing)} of {len(segmented)} demos share ({_describe(best)})")
    reference = agreeing[0].labels
    relations = {label.subtask.key: Counter(lab.relation for d in agreeing for lab in d.labels
                                            if lab.subtask.key == label.subtask.key)
                 for label in reference}
    subtasks = []
    for k, label in enumerate(reference):
        depends = tuple(earlier.subtask.key for earlier in reference[:k] if earlier.pick == label.place)
        subtasks.append(TaskSubtask(
            key=label.subtask.key, arm=label.subtask.arm, index=label.subtask.index,
            pick=label.pick, place=label.place,
            relation=relations[label.subtask.key].most_common(1)[0][0], depends_on=depends))
    return Task(subtasks=subtasks, demos=agreeing, disagreeing=dict(sorted(disagreeing.items())))

