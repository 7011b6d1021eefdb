"""A run's own record in the robot database (table ``runs``): how far it got.

Every front end that runs the online phase with a collaborator keeps one: its stage
(``planning``, ``executing``, then how it ended), the order, the subtasks executed so
far, and the summary. A run found in an unfinished stage was interrupted (Ctrl-C, a
crash, a killed process, a closed browser): the next session reports how far it got
and marks it ``interrupted`` (:func:`close_unfinished`).
"""

from __future__ import annotations

from lfd.database import UNFINISHED_RUN_STAGES

__all__ = ["RunRecord", "close_unfinished", "RUN_FILES"]

RUN_FILES = ("run.json", "learning.html")  # what a run writes into its folder, beside the plan folder


class RunRecord:
    """The row of one run; every change is one transaction."""

    def __init__(self, db, run_id: int):
        self.db, self.id = db, run_id
        self._executed: list = []

    @staticmethod
    def start(db, scenario: str, out_dir: str, model_id) -> "RunRecord":
        return RunRecord(db, db.start_run(scenario, out_dir, model_id))

    @property
    def stage(self) -> str:
        return next(r["stage"] for r in self.db.runs() if r["id"] == self.id)

    def chose(self, sequence_id: int) -> None:
        self.db.update_run(self.id, sequence_id=sequence_id)

    def executing(self) -> None:
        self.db.update_run(self.id, stage="executing")

    def executed(self, key: str) -> None:
        self._executed.append(key)
        self.db.update_run(self.id, executed=self._executed)

    def finish(self, stage: str, summary: dict) -> None:
        self.db.update_run(self.id, stage=stage, summary=summary)

    def interrupted(self, by: str) -> str | None:
        """Mark the run interrupted (by ``by``) if it had not finished; the stage it was in."""
        stage = self.stage
        if stage not in UNFINISHED_RUN_STAGES:
            return None
        self.db.update_run(self.id, stage="interrupted", summary={"interrupted_by": by})
        return stage


def close_unfinished(db) -> list:
    """Mark every run that did not finish as interrupted; a line for each saying how far it got."""
    lines = []
    for earlier in db.runs():
        if earlier["stage"] in UNFINISHED_RUN_STAGES:
            done = ", ".join(earlier["executed"]) or "nothing"
            lines.append(f"run {earlier['id']} (started {earlier['created']}) did not finish: it stopped while "
                         f"{earlier['stage']} (executed: {done}); not rated. Marked interrupted; this run starts "
                         f"the scene afresh.")
            db.update_run(earlier["id"], stage="interrupted")
    return lines
