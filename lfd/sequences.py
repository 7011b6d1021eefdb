"""The sequence library (paper section 3.2): the learned order, the collaborator's orders,
and the feedback on them.

Before a run the collaborator sees the orders on offer and confirms one or suggests
another order of the same subtasks. A suggestion is checked: every subtask exactly
once, and no subtask before one it depends on (it would place a part on or next to a
part not yet placed, a dependency the demos show). After the run the collaborator rates
the order, positive or negative; an order's standing is its latest feedback.

Offered next time: every order whose latest feedback is positive, the most recently
rated first, then the learned order if it was never rated. An order rated negative
(learned or suggested) is not offered again until it is rated positive.
"""

from __future__ import annotations

from lfd.database import RobotDatabase, SequenceInfo
from lfd.task import Task
from workcell.errors import UserError, cut

__all__ = ["SequenceError", "SequenceLibrary", "check_order", "parse_order"]


MAX_COMMENT = 500  # characters of a comment on an order


def check_comment(comment: str) -> str:
    """A comment on an order as it may be stored: at most MAX_COMMENT printable characters.

    Raises
    ------
    SequenceError
        When it is longer or holds control characters (a terminal would act on them).
    """
    if not isinstance(comment, str) or len(comment) > MAX_COMMENT or not comment.isprintable():
        raise SequenceError(f"a comment is at most {MAX_COMMENT} printable characters (no control characters, "
                            f"no line breaks), got {cut(comment)}: write it as one shorter line")
    return comment


class SequenceError(UserError):
    """An order the collaborator suggested that cannot be done; the message says why."""


def parse_order(task: Task, items) -> list[str]:
    """Subtask keys from what a person types: keys (``right_1``), pick IDs
    (``right_pick_1``) or pick part names (``black_part``), as a list or one
    comma-separated string."""
    if isinstance(items, str):
        items = [item.strip() for item in items.split(",") if item.strip()]
    names = {}
    for s in task.subtasks:
        names[s.key] = names[s.pick_id] = s.key
        names.setdefault(s.pick, s.key)
    keys = []
    for item in items:
        if item not in names:
            known = ", ".join(f"{s.key} ({s.pick})" for s in task.subtasks)
            raise SequenceError(f"{cut(item)} is not a subtask of the learned task; its subtasks are {known}")
        keys.append(names[item])
    return keys


def check_order(task: Task, order: list[str]) -> list[str]:
    """``order`` if the robot can do the task in it, else :class:`SequenceError`."""
    keys = [s.key for s in task.subtasks]
    seen = set()
    for key in order:
        if key not in keys:
            raise SequenceError(f"{key!r} is not a subtask of the learned task ({', '.join(keys)})")
        if key in seen:
            raise SequenceError(f"{key} ({task.subtask(key).pick}) appears twice; each subtask is done once")
        seen.add(key)
    missing = [k for k in keys if k not in seen]
    if missing:
        raise SequenceError("the order leaves out " + ", ".join(f"{k} ({task.subtask(k).pick})" for k in missing)
                            + "; an order must hold every subtask once")
    position = {key: i for i, key in enumerate(order)}
    for key in order:
        subtask = task.subtask(key)
        for before in subtask.depends_on:
            if position[before] > position[key]:
                raise SequenceError(
                    f"{key} places {subtask.pick} {subtask.relation} {subtask.place}, which {before} "
                    f"places: in the demos {before} comes first, so {key} cannot come before it")
    return list(order)


def _latest(info: SequenceInfo):
    return info.feedback[-1] if info.feedback else None


class SequenceLibrary:
    """The orders of one learned task stored in a robot database."""

    def __init__(self, database: RobotDatabase, task: Task):
        self.database = database
        self.task = task
        self._task_key = task.signature()

    def learned(self) -> SequenceInfo:
        """The demonstrated order (stored on first use; on a database opened read-only,
        an unstored one has no id)."""
        if self.database.read_only:
            stored = [s for s in self.database.sequences(self._task_key) if s.order == self.task.order]
            return stored[0] if stored else SequenceInfo(None, "learned", "-", list(self.task.order), [])
        sequence_id = self.database.add_sequence(self._task_key, self.task.order, "learned")
        return self._by_id(sequence_id)

    def suggest(self, items) -> SequenceInfo:
        """Check and store the collaborator's order (see :func:`parse_order`)."""
        order = check_order(self.task, parse_order(self.task, items))
        self.learned()
        source = "learned" if order == self.task.order else "suggested"
        return self._by_id(self.database.add_sequence(self._task_key, order, source))

    def feedback(self, sequence_id: int, positive: bool, comment: str = "") -> SequenceInfo:
        self._by_id(sequence_id)  # it must be an order of this task
        check_comment(comment)
        self.database.add_feedback(sequence_id, positive, comment)
        return self._by_id(sequence_id)

    def all(self) -> list[SequenceInfo]:
        learned = self.learned()
        stored = self.database.sequences(self._task_key)
        return stored if learned.id is not None else [learned] + stored

    def offered(self) -> list[SequenceInfo]:
        """Orders on offer, in the order to show them (see the module docstring)."""
        stored = self.all()
        positive = [s for s in stored if _latest(s) is not None and _latest(s).positive]
        positive.sort(key=lambda s: _latest(s).id, reverse=True)
        unrated = [s for s in stored if s.source == "learned" and not s.feedback]
        return positive + unrated

    def _by_id(self, sequence_id: int) -> SequenceInfo:
        for info in self.database.sequences(self._task_key):
            if info.id == sequence_id:
                return info
        raise SequenceError(f"sequence {sequence_id} is not an order of the learned task "
                            f"(`lfd sequence list --all` shows them)")
